"""The MuJoCo export (rabbit.mujoco.mjcf) is the same robot as rabbit.Model, checked before control.

* welded stance foot: MuJoCo's mass matrix (mj_fullM), gravity (qfrc_bias at rest) and
  forward dynamics, mapped to absolute angles, equal rabbit's to 1e-9 relative (they agree
  to rounding, ~1e-15);
* zero-torque motion of the welded robot conserves energy (RK4, 0.1 ms);
* the floating robot dropped on a gait's pre-impact state: MuJoCo's soft contact resolves
  the strike and its post-impact velocities are compared with the rigid impact map;
* the MJCF of every model file loads; the CLI writes a file and rejects bad input in one
  line.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from cli_support import run_module
from conftest import requires_gcc

mujoco = pytest.importorskip("mujoco")

from rabbit import Model  # noqa: E402
from rabbit.gait import Gait, load_gait  # noqa: E402
from rabbit.mujoco.check import (  # noqa: E402
    dynamics_errors,
    energy_drift,
    mass_matrix,
    random_states,
)
from rabbit.mujoco.check_contact import impact_check, pre_impact_state, stance_check  # noqa: E402
from rabbit.mujoco.mjcf import build, to_mjcf  # noqa: E402
from rabbit.mujoco.state import (  # noqa: E402
    T_CHAIN_INV,
    ctrl_from_u,
    mujoco_state,
    rabbit_state,
    u_from_ctrl,
)
from rabbit_codegen.params import load_model  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
MODEL_FILES = sorted((REPO / "rabbit" / "models").glob("*.toml"))
MODELS = [p.stem for p in MODEL_FILES]


@pytest.mark.parametrize("model", MODELS)
def test_welded_dynamics_match_rabbit(model):
    err = dynamics_errors(model, n=12, seed=3)
    print(f"{model}: max relative error {err}")
    assert err["mass_matrix"] <= 1e-9
    assert err["gravity"] <= 1e-9
    assert err["forward_dynamics"] <= 1e-9


def test_rotor_inertia_is_hinge_armature():
    """With include_rotor_inertia the hinge armature adds J_r N^2 B B^T, B = (dphi/dq)^T."""
    rm = Model.load("rabbit")
    p = dataclasses.replace(rm.params, include_rotor_inertia=True)
    assert p.reflected_inertia > 0
    m, d = build(p, weld_stance=True)
    B = rm.input_matrix
    for q, _, _ in zip(*random_states(5, seed=7)):
        expected = rm.mass_matrix(q) + p.reflected_inertia * B @ B.T
        got = mass_matrix(m, d, q)
        assert np.abs(got - expected).max() <= 1e-9 * np.abs(expected).max()


@pytest.mark.parametrize("stance", ["a", "b"])
def test_state_maps_and_feet(stance):
    """qpos/qvel <-> (q, dq) round trip; MuJoCo's feet sit where rabbit's kinematics put them."""
    rm = Model.load("rabbit")
    m, d = build(rm.params)
    rng = np.random.default_rng(1)
    q = np.pi / 2 + rng.uniform(-0.6, 0.6, 5)
    dq = rng.uniform(-2, 2, 5)
    foot = np.array([0.3, 0.0])
    d.qpos[:], d.qvel[:] = mujoco_state(q, dq, rm.params, stance=stance, foot=foot)
    mujoco.mj_forward(m, d)
    q2, dq2 = rabbit_state(d.qpos, d.qvel, stance=stance)
    np.testing.assert_allclose(q2, q, atol=1e-13)
    np.testing.assert_allclose(dq2, dq, atol=1e-13)
    stance_geom, swing_geom = ("foot_a", "foot_b") if stance == "a" else ("foot_b", "foot_a")
    xz = [0, 2]
    np.testing.assert_allclose(d.geom_xpos[m.geom(stance_geom).id][xz], foot, atol=1e-13)
    sw, dsw = rm.swing_foot(q, dq)
    np.testing.assert_allclose(d.geom_xpos[m.geom(swing_geom).id][xz], foot + sw, atol=1e-13)
    vel = np.zeros(6)
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_GEOM, m.geom(stance_geom).id, vel, 0)
    np.testing.assert_allclose(vel[[3, 5]], 0.0, atol=1e-12)  # the stance foot is at rest
    mujoco.mj_objectVelocity(m, d, mujoco.mjtObj.mjOBJ_GEOM, m.geom(swing_geom).id, vel, 0)
    np.testing.assert_allclose(vel[[3, 5]], dsw, atol=1e-12)
    assert np.array_equal(u_from_ctrl(ctrl_from_u([1, 2, 3, 4], stance), stance), [1, 2, 3, 4])


def test_motor_signs_match_input_matrix():
    """ctrl_from_u(u) on the welded model gives the generalized force B u."""
    rm = Model.load("rabbit")
    m, d = build(rm.params, weld_stance=True)
    u = np.array([10.0, -20.0, 30.0, -40.0])
    d.ctrl[:] = ctrl_from_u(u)
    mujoco.mj_forward(m, d)
    # generalized force on theta is T^T (B u) in rabbit's coordinates
    np.testing.assert_allclose(T_CHAIN_INV.T @ d.qfrc_actuator, rm.input_matrix @ u, atol=1e-12)


@requires_gcc
def test_pre_impact_state_is_on_the_orbit():
    """The rigid impact of the pre-impact state used below lands on the orbit's post-impact
    state (so the MuJoCo drop starts where a walking robot would strike)."""
    from rabbit.sim.orbit_start import post_impact_orbit_state

    rm = Model.load("rabbit")
    for make in GAITS.values():
        g = make()
        q_m, dq_m = pre_impact_state(g)
        q_p, dq_p = post_impact_orbit_state(rm.library, g.beta)
        imp = rm.impact_map(q_m, dq_m)
        np.testing.assert_allclose(np.ravel(imp.q_plus), q_p, atol=1e-12)
        np.testing.assert_allclose(np.ravel(imp.dq_plus), dq_p, rtol=1e-6, atol=1e-9)
        foot, _ = rm.swing_foot(q_m, dq_m)
        assert abs(foot[1]) < 1e-9 and foot[0] > 0


def test_energy_is_conserved_with_zero_torque():
    out = energy_drift("rabbit", duration=0.5, timestep=1e-4)
    print(f"energy: {out}")
    assert out["E0_vs_rabbit"] <= 1e-9 * out["E0"]
    # RK4 at 0.1 ms has a local error ~h^5: the drift over 0.5 s is ~1e-11 J of 300 J
    assert out["relative_drift"] <= 1e-8
    assert out["rabbit_energy_end_drift"] <= 1e-8 * out["E_scale"]


GAITS = {
    "family@1.0": lambda: load_gait("family").gait([1.0, 0.0, 0.0]),
    "paper": lambda: Gait.load("paper"),
    "low-torque": lambda: Gait.load("low-torque"),
}


@pytest.mark.parametrize("torque", ["orbit", "zero"])
@pytest.mark.parametrize("gait", list(GAITS))
def test_impact_against_rigid_map(gait, torque):
    """MuJoCo's soft strike against the rigid impact map (legs relabeled).

    The comparison is made 2 ms after the strike begins; the reference is the rigid impact
    map followed by the rigid single support over the same window with the same torques,
    because over 2 ms the smooth motion itself changes dq by up to ~7 % of max |dq| (also
    printed: "vs bare rigid map"). Bound: with timeconst = 2 timestep and an overdamped
    solref the strike is over in one 0.1 ms step without rebound, and the 1 um contact
    margin makes it start at t = 0; what is left is the soft constraint's leak within that
    step. Measured <= 0.05 % of max |dq| on these gaits (0.17 % with a critically damped
    solref; 37 % on `paper`, a rebound, without the margin; 370 % with MuJoCo's default
    contact softness); the bound 0.5 % is ten times the measured, while a wrong
    relabeling or sign would give tens of percent.
    """
    r = impact_check(GAITS[gait](), torque=torque)
    diff = r.differences()
    print(
        f"\n{gait} ({torque} torque): |dq_mj - dq_rigid+flow| / max|dq| per link "
        f"{np.round(diff['per_link_vs_rigid_then_flow'], 5)} (max "
        f"{diff['max_vs_rigid_then_flow']:.2%}); vs bare rigid map {diff['max_vs_rigid']:.2%}; "
        f"impulse {np.round(r.impulse_mujoco, 3)} vs {np.round(r.impulse_rigid, 3)} N s; "
        f"strike {r.strike_duration * 1e3:.2f} ms; old stance lift-off "
        f"{r.liftoff_velocity_y:.3f} vs {r.liftoff_velocity_y_rigid:.3f} m/s"
    )
    assert diff["max_vs_rigid_then_flow"] <= 5e-3
    assert diff["max_vs_rigid"] <= 0.15
    # summed until the foot's speed is below 1 % of its strike speed; the last 1-2 % of the
    # impulse comes later
    np.testing.assert_allclose(r.impulse_mujoco, r.impulse_rigid, rtol=0.03)
    assert r.strike_duration <= 1e-3
    assert r.max_rise <= 1e-5  # no bounce of the new stance foot
    assert r.max_slip <= 1e-5
    assert r.liftoff_velocity_y > 0  # the old stance foot leaves the ground


@requires_gcc
@pytest.mark.parametrize("gait", ["family@1.0", "low-torque"])
def test_single_support_on_contact_matches_pinned_foot(gait):
    """0.1 s of single support held by contact vs the pinned-foot model, same feedforward.

    Measured: |dq| difference <= 0.003 rad/s, |q| <= 4e-4 rad, stance foot travel <= 27 um
    (the 0.1 mm foot sphere rolling with the tibia). `paper` is left out: its post-impact
    torque (564 N m) exceeds the 150 N m limit, and open loop its swing foot scuffs.
    """
    out = stance_check(GAITS[gait](), duration=0.1)
    print(f"{gait}: {out}")
    assert out["max_dq_difference"] <= 0.02
    assert out["max_q_difference"] <= 2e-3
    assert out["max_stance_foot_displacement"] <= 1e-4
    assert out["min_normal_force"] > 0
    assert out["max_swing_foot_force"] == 0.0


@pytest.mark.parametrize("weld", [False, True])
@pytest.mark.parametrize("path", MODEL_FILES, ids=MODELS)
def test_mjcf_loads_for_every_model_file(path, weld):
    p = load_model(path)
    m = mujoco.MjModel.from_xml_string(
        to_mjcf(p, friction=0.9, torque_limit=120.0, weld_stance=weld)
    )
    assert m.nq == m.nv == (5 if weld else 7)
    assert m.nu == 4
    assert m.body_mass.sum() == pytest.approx(p.total_mass, rel=1e-15)
    np.testing.assert_allclose(m.opt.gravity, [0, 0, -p.gravity])
    np.testing.assert_allclose(m.actuator_ctrlrange, [[-120.0, 120.0]] * 4)
    assert all(m.actuator_ctrllimited)
    assert m.geom("foot_a").friction[0] == 0.9
    assert m.geom("foot_a").solref[0] >= 2 * m.opt.timestep
    assert m.opt.timestep <= 5e-4
    d = mujoco.MjData(m)
    mujoco.mj_step(m, d)


def _cli(*args, cwd):
    return run_module("rabbit.mujoco.mjcf", *args, cwd=cwd, timeout=120)


def test_cli_writes_a_file(tmp_path):
    out = tmp_path / "rabbit.xml"
    r = _cli(str(out), "--model", "rabbit-uniform", "--friction", "0.5", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    m = mujoco.MjModel.from_xml_path(str(out))
    assert m.geom("foot_b").friction[0] == 0.5
    assert "rabbit-uniform" in out.read_text()


@pytest.mark.parametrize(
    "args, fragment",
    [
        (["x.xml", "--model", "nosuch"], "unknown model 'nosuch'"),
        (["x.xml", "--model", "missing/file.toml"], "no such file"),
        (["x.xml", "--friction", "-1"], "friction"),
        (["x.xml", "--torque-limit", "0"], "torque limit"),
        (["nodir/x.xml"], "does not exist"),
        (["x.xml", "--friction", "abc"], "invalid float value"),
    ],
)
def test_cli_bad_input_is_one_line(tmp_path, args, fragment):
    r = _cli(*args, cwd=tmp_path)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), r.stderr
    assert fragment in lines[0]
    assert not (tmp_path / "x.xml").exists()
