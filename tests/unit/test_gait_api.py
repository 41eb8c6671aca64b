"""rabbit.Gait and `python -m rabbit.gait`: loading, validity verdicts, reports and the CLI.

Invalid gaits are built on purpose, each for one physical reason, and the margin that
should flag it is recomputed independently (numpy on the SPEC's formulas, hzd_support):
no periodic orbit (the hip far behind the new stance foot: W(theta-) < 0), delta^2 >= 1
(a swing-femur rate at impact that makes xi2+ = 1.2 xi2-), a beta that is not impact
invariant (beta_1 moved), a pre-impact pose off the ground, a joint-space interpolation
(the swing foot goes through the ground), a torso leaning far back (the robot falls back).
For each: margins().valid is False with that reason, Gait.speed() raises InvalidGaitError,
and every number the API returns is finite.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from cli_support import run_module
from conftest import REPO_ROOT
from hzd_support import (
    IOLinearizingWalker,
    free_data,
    impact_delta,
    manifold,
    pose_from_points,
    shifted_interior,
    swing_foot_height,
    zero_dynamics_work,
)

from rabbit.gait import GAITS_DIR, Gait, InvalidGaitError, Limits, UnknownGaitError
from rabbit.gait.__main__ import main as gait_cli
from rabbit_codegen.quadrature import lobatto_nodes
from rabbit_codegen.zero_dynamics import (
    GUARD_TOL,
    INVARIANCE_TOL,
    MARGIN_NAMES,
    MARGIN_NODES,
    REASONS,
)

GAITS = ("paper", "low-torque")
REPORT_KEYS = (
    "alpha",
    "theta_plus",
    "theta_minus",
    "step_length",
    "step_time",
    "speed",
    "delta2",
    "margins",
)  # SPEC section 10


@pytest.fixture(scope="module", params=GAITS)
def gait(request, model) -> Gait:
    return Gait.load(request.param)


# ---------------------------------------------------------------- loading and construction


def test_committed_gaits_load_and_are_valid(gait):
    data = json.loads((GAITS_DIR / f"{gait.name}.json").read_text())
    np.testing.assert_array_equal(gait.beta, np.array(data["beta"]))
    assert gait.beta.shape == (4, gait.M + 1)
    assert gait.M == {"paper": 3, "low-torque": 5}[gait.name]
    assert gait.theta_plus == gait.beta[3, -1] and gait.theta_minus == gait.beta[3, 0]
    m = gait.margins()
    assert m.valid, m.explain()
    assert list(m.values) == list(MARGIN_NAMES)
    assert gait.speed() > 0


def test_load_by_path_and_unknown_name(tmp_path):
    g = Gait.load(str(GAITS_DIR / "paper.json"))
    np.testing.assert_array_equal(g.beta, Gait.load("paper").beta)
    with pytest.raises(UnknownGaitError, match="unknown gait 'no-such-gait'.*low-torque.*paper"):
        Gait.load("no-such-gait")
    with pytest.raises(UnknownGaitError):
        Gait.load(str(tmp_path / "missing.json"))


def test_malformed_beta_is_refused(gait):
    with pytest.raises(ValueError, match="4 x"):
        Gait(np.zeros((3, 4)))
    with pytest.raises(ValueError, match="NaN"):
        Gait(np.where(np.eye(4, gait.M + 1) > 0, np.nan, gait.beta))
    with pytest.raises(ValueError, match="M = 4.*3, 5"):
        Gait(np.tile(gait.beta[:, :1], (1, 5)) + np.linspace(0, 0.1, 5), library=gait.library)
    degenerate = gait.beta.copy()
    degenerate[3, 0] = degenerate[3, -1]  # theta- = theta+: sigma undefined
    with pytest.raises(ValueError, match="theta- .* theta\\+"):
        Gait(degenerate, library=gait.library)
    q_minus, interior = free_data(gait.beta)
    q_minus[0] = q_minus[4]
    with pytest.raises(ValueError, match="theta- .* theta\\+"):
        Gait.from_free_data(q_minus, interior, library=gait.library)


# ---------------------------------------------------------------- report


def test_report_matches_hzd_and_margins(gait):
    rep = gait.report()
    for key in REPORT_KEYS:
        assert key in rep, key
    hzd = gait.hzd()
    np.testing.assert_array_equal(np.array(rep["beta"]), gait.beta)
    assert rep["alpha"] == rep["beta"]  # the older key, kept as an alias
    for key in ("step_length", "step_time", "speed", "delta2"):
        assert rep[key] == hzd[key]
    assert rep["theta_plus"] == gait.theta_plus and rep["theta_minus"] == gait.theta_minus
    assert rep["margins"] == gait.margins().values
    assert rep["valid"] is True and rep["reasons"] == []
    json.dumps(rep, allow_nan=False)


def test_orbit_profile_is_the_hzd_orbit(gait, model):
    """theta_dot, foot height, torques and ground force on the nodes, recomputed in numpy."""
    orbit = gait.orbit()
    hzd = gait.hzd()
    sigma = orbit["sigma"]
    np.testing.assert_allclose(sigma, lobatto_nodes(MARGIN_NODES), atol=1e-15)
    np.testing.assert_allclose(
        orbit["theta"], gait.theta_plus + sigma * (gait.theta_minus - gait.theta_plus), atol=1e-14
    )
    W, inertia = zero_dynamics_work(model, gait.beta)
    zeta_plus = hzd["delta2"] * hzd["zeta_minus"]
    for j in range(0, MARGIN_NODES + 1, 8):
        theta = orbit["theta"][j]
        theta_dot = np.sqrt(2 * (zeta_plus + W(theta))) / inertia(theta)
        assert orbit["theta_dot"][j] == pytest.approx(theta_dot, rel=1e-8)
        q, dphi = manifold(theta, gait.beta)
        assert orbit["foot_y"][j] == pytest.approx(swing_foot_height(model.params, q), abs=1e-13)
        # the torque that keeps y = 0 (LgLf y u = -Lf2 y) and the model's stance force
        dq = dphi * orbit["theta_dot"][j]
        u = IOLinearizingWalker(model, gait.beta).control(q, dq)
        np.testing.assert_allclose(orbit["torque"][:, j], u, rtol=1e-8, atol=1e-8 * abs(u).max())
        ddq = model.forward_dynamics(q, dq, u)
        np.testing.assert_allclose(
            [orbit["fx"][j], orbit["fy"][j]], model.stance_force(q, dq, ddq), rtol=1e-8, atol=1e-8
        )
    m = gait.margins().values
    assert m["peak_torque"] == pytest.approx(np.abs(orbit["torque"]).max(), rel=1e-12)
    assert m["min_normal_force"] == pytest.approx(orbit["fy"].min(), rel=1e-12)
    assert m["min_theta_dot"] == pytest.approx(orbit["theta_dot"].min(), rel=1e-12)
    assert m["max_friction_ratio"] == pytest.approx(
        np.max(np.abs(orbit["fx"]) / orbit["fy"]), rel=1e-12
    )
    assert hzd["delta2"] == pytest.approx(impact_delta(model, gait.beta) ** 2, rel=1e-12)


# ---------------------------------------------------------------- limits and the verdict


def test_limits_move_the_verdict(gait):
    v = gait.margins().values
    ratio = max(v["max_friction_ratio"], v["impulse_friction_ratio"])
    assert gait.margins(Limits(mu=ratio + 0.01)).valid
    tight = gait.margins(Limits(mu=ratio - 0.01))
    assert not tight.valid and tight.reasons == ["friction"]
    force = gait.margins(Limits(min_normal_force=v["min_normal_force"] + 1.0))
    assert not force.valid and force.reasons == ["normal_force"]
    clearance = gait.margins(Limits(min_clearance_mid=v["min_clearance_mid"] + 1e-3))
    assert not clearance.valid and clearance.reasons == ["foot_scuffs"]
    torque = gait.margins(Limits(torque_limit=v["peak_torque"] - 1.0))
    assert torque.valid and torque.warnings == ["torque_above_limit"]
    assert "torque_above_limit" in torque.explain()
    relaxed = gait.margins(Limits(torque_limit=v["peak_torque"] + 1.0))
    assert relaxed.valid and relaxed.warnings == []


# ---------------------------------------------------------------- invalid gaits


def no_fixed_point(gait, model):
    """Hip 4 cm ahead of the rear foot, step 0.4 m: after the impact the hip is far behind."""
    q_nom = free_data(gait.beta)[0]
    q = pose_from_points(model.params, (0.04, 0.6), 0.4, q_nom[2])
    return Gait.from_free_data(q, shifted_interior(gait.beta, q), library=gait.library)


def delta_above_one(gait, model, delta: float = 1.2):
    """The swing-femur rate at impact (entry q4 of beta_{M-1}) set so that xi2+ = delta xi2-.

    Both xi2- = 1^T D dq- and xi2+ are affine in that rate (dq- = Phi'(theta-), the impact is
    linear in dq-), so two evaluations give it; beta_0, beta_1 follow by invariance.
    """
    q_nom, interior = free_data(gait.beta)
    span = q_nom[0] - q_nom[4]

    def momenta(rate):
        it = interior.copy()
        it[2, -1] = q_nom[3] - rate * span / gait.M  # dq4-/dtheta = M (beta_M - beta_M-1)/span
        g = Gait.from_free_data(q_nom, it, library=gait.library)
        q, dphi = manifold(g.theta_minus, g.beta)
        imp = model.impact_map(q, dphi)
        return model.angular_momentum(q, dphi), model.angular_momentum(imp.q_plus, imp.dq_plus), g

    b0, a0, _ = momenta(0.0)
    b1, a1, _ = momenta(1.0)
    rate = (a0 - delta * b0) / (delta * (b1 - b0) - (a1 - a0))
    xi_minus, xi_plus, g = momenta(rate)
    assert xi_minus > 0 and xi_plus == pytest.approx(delta * xi_minus, rel=1e-10)
    return g


def not_invariant(gait, model):
    beta = gait.beta.copy()
    beta[:, 1] += 0.01
    return Gait(beta, library=gait.library)


def off_the_guard(gait, model):
    """The swing tibia at impact turned by 0.05 rad: the foot is not on the ground."""
    q, interior = free_data(gait.beta)
    q[4] += 0.05
    return Gait.from_free_data(q, interior, library=gait.library)


def joint_space_interpolation(gait, model):
    """Interior columns on the straight line from beta_0 to beta_M: the foot dips underground."""
    q, _ = free_data(gait.beta)
    M = gait.M
    line = np.column_stack(
        [gait.beta[:, 0] + k / M * (gait.beta[:, M] - gait.beta[:, 0]) for k in range(2, M)]
    )
    return Gait.from_free_data(q, line, library=gait.library)


def leaning_back(gait, model):
    """Torso 0.6 rad further back at impact (characterization map): the robot falls back."""
    return gait.from_characterization(gait.nominal_characterization() + np.array([-0.6, 0.0]))


def check_no_fixed_point(g, m, model):
    W, _ = zero_dynamics_work(model, g.beta)
    assert W(g.theta_minus) < 0
    assert g.hzd()["W_minus"] == pytest.approx(W(g.theta_minus), rel=1e-9)


def check_delta(g, m, model):
    assert m.values["delta2"] == pytest.approx(1.44, rel=1e-10)
    assert impact_delta(model, g.beta) ** 2 == pytest.approx(1.44, rel=1e-10)


def check_invariance(g, m, model):
    assert m.values["invariance_error"] > 1e-4


def check_guard(g, m, model):
    q_minus = free_data(g.beta)[0]
    height = swing_foot_height(model.params, q_minus)
    assert abs(height) > 1e-3
    assert m.values["impact_height"] == pytest.approx(abs(height), rel=1e-10)


def check_clearance(g, m, model):
    heights = [
        swing_foot_height(model.params, manifold(theta, g.beta)[0]) for theta in g.orbit()["theta"]
    ]
    assert m.values["min_clearance"] < 0
    assert m.values["min_clearance"] == pytest.approx(min(heights[1:-1]), rel=1e-10)


def check_falls_back(g, m, model):
    W, _ = zero_dynamics_work(model, g.beta)
    zeta_plus = g.hzd()["delta2"] * g.hzd()["zeta_minus"]
    zeta = [zeta_plus + W(theta) for theta in g.orbit()["theta"]]
    assert min(zeta) <= 0
    assert m.values["min_zeta"] == pytest.approx(min(zeta), rel=1e-6)


INVALID = {
    "no_fixed_point": (no_fixed_point, check_no_fixed_point),
    "delta2_ge_1": (delta_above_one, check_delta),
    "not_invariant": (not_invariant, check_invariance),
    "not_transversal": (off_the_guard, check_guard),
    "foot_scuffs": (joint_space_interpolation, check_clearance),
    "theta_dot_zero": (leaning_back, check_falls_back),
}


def all_numbers(g: Gait):
    yield from g.margins().values.values()
    yield from g.hzd().values()
    yield g.speed(check=False)
    yield from g.speed_jacobian().ravel()
    for v in g.orbit().values():
        yield from np.ravel(v)
    F, J, beta = g.speed_characterization(g.nominal_characterization())
    yield F
    yield from J
    yield from beta.ravel()


@pytest.mark.parametrize("reason", list(INVALID))
def test_invalid_gait_is_flagged_and_never_nan(reason, gait, model):
    build, check = INVALID[reason]
    g = build(gait, model)
    m = g.margins()
    assert not m.valid
    assert reason in m.reasons, m.explain()
    assert dict(REASONS)[reason] in m.explain()
    check(g, m, model)
    with pytest.raises(InvalidGaitError, match=reason):
        g.speed()
    numbers = np.array(list(all_numbers(g)), dtype=float)
    assert np.isfinite(numbers).all(), f"{reason}: {np.count_nonzero(~np.isfinite(numbers))} NaN"
    rep = g.report()
    assert rep["valid"] is False and reason in rep["reasons"]
    json.dumps(rep, allow_nan=False)


def test_verdict_bits_agree_with_margin_values(gait):
    """Over random deformations, every reason is set exactly when its margin says so."""
    rng = np.random.default_rng(5)
    lim = Limits()
    nominal = gait.nominal_characterization()
    seen = set()
    for _ in range(60):
        g = gait.from_characterization(nominal + rng.uniform([-0.6, -0.2], [0.4, 0.1]))
        v, m, W = g.margins(lim).values, g.margins(lim), g.hzd()["W_minus"]
        flags = set(m.reasons) | set(m.warnings)
        seen |= flags
        expected = {
            "no_fixed_point": W <= 0,
            "delta2_ge_1": v["delta2"] >= 1,
            "foot_scuffs": v["min_clearance"] < 0 or v["min_clearance_mid"] < lim.min_clearance_mid,
            "normal_force": v["min_normal_force"] < lim.min_normal_force
            or v["impulse_normal"] <= 0,
            "friction": v["max_friction_ratio"] > lim.mu or v["impulse_friction_ratio"] > lim.mu,
            "no_liftoff": v["liftoff_vy"] < 0,
            "not_transversal": v["impact_foot_vy"] >= 0
            or v["step_length"] <= 0
            or v["impact_height"] > GUARD_TOL,
            "not_invariant": v["invariance_error"] > INVARIANCE_TOL,
            "torque_above_limit": v["peak_torque"] > lim.torque_limit,
        }
        for name, on in expected.items():
            assert (name in flags) == on, (name, v)
        if v["min_zeta"] <= 0:
            assert "theta_dot_zero" in flags
        assert m.valid == (not m.reasons)
    assert len(seen) >= 4, seen  # the sample does reach several kinds of failure


# ---------------------------------------------------------------- CLI


def run_cli(*args):
    return run_module("rabbit.gait", *args, cwd=REPO_ROOT, timeout=120)


def test_cli_report_text(model):
    res = run_cli("report")
    assert res.returncode == 0, res.stderr
    paper = Gait.load("paper")
    assert "gait 'paper' (M = 3" in res.stdout
    assert f"{paper.hzd()['speed']:.6f} m/s" in res.stdout
    for name in MARGIN_NAMES:
        assert name in res.stdout
    assert "verdict: valid" in res.stdout


@pytest.mark.parametrize("name", GAITS)
def test_cli_report_json(name, capsys, model):
    argv = ["report", "--json"] + ([] if name == "paper" else ["--gait", name])
    assert gait_cli(argv) == 0
    out = capsys.readouterr().out

    def no_nan(token):
        raise AssertionError(f"non-JSON number {token} in the report")

    rep = json.loads(out, parse_constant=no_nan)
    for key in REPORT_KEYS:
        assert key in rep, key
    g = Gait.load(name)
    np.testing.assert_array_equal(np.array(rep["alpha"]), g.beta)
    assert np.array(rep["alpha"]).shape == (4, g.M + 1)
    hzd = g.hzd()
    for key in ("step_length", "step_time", "speed", "delta2"):
        assert rep[key] == hzd[key]
    assert rep["theta_plus"] == g.theta_plus and rep["theta_minus"] == g.theta_minus
    assert list(rep["margins"]) == list(MARGIN_NAMES)
    assert rep["margins"] == g.margins().values


def test_cli_low_torque_text(capsys, model):
    assert gait_cli(["report", "--gait", "low-torque"]) == 0
    out = capsys.readouterr().out
    assert "gait 'low-torque' (M = 5" in out
    assert out.count("\n    ") >= 4  # the four alpha rows


def test_cli_unknown_gait_exits_2_with_a_clear_message(model):
    res = run_cli("report", "--gait", "no-such-gait")
    assert res.returncode == 2
    assert "Traceback" not in res.stderr
    assert "unknown gait 'no-such-gait'" in res.stderr
    assert "low-torque" in res.stderr and "paper" in res.stderr
    assert res.stdout == ""
