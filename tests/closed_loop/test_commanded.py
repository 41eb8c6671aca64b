"""The low level commanded from Python (rabbit.sim.commanded): orbit speed against F(beta),
convergence in dt, the impact reset, falls, and the per-tick hook (the impact's root find:
test_walk.py).

References: the speed map F(beta), step time and step length of the HZD fixed point
(rabbit_gait_m<M>_hzd, a Chebyshev quadrature independent of the time integration), and
RK4 at smaller steps.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import requires_gcc
from control_support import gait_file, reference_beta, walk_from

from rabbit.sim.low_level import LowLevel
from rabbit.sim.options import FLBSGains, HybridOptions
from rabbit.sim.orbit_start import post_impact_orbit_state
from rabbit.sim.records import FallError

pytestmark = requires_gcc


def on_orbit(lib, beta, M=3, n_steps=3, **options):
    sim = LowLevel(M, HybridOptions(**options), library=lib)
    q, dq = post_impact_orbit_state(lib, beta)
    return sim, walk_from(sim, sim.initial_state(q, dq, beta), beta, n_steps=n_steps)


def test_reference_gait_is_contact_valid(lib, beta):
    from rabbit_codegen.zero_dynamics import DEFAULT_LIMITS, MARGIN_NAMES

    margins, mask = lib["rabbit_gait_m3_margins"](beta, np.array(DEFAULT_LIMITS))
    assert int(mask[0]) == 0, dict(zip(MARGIN_NAMES, margins, strict=True))
    speed = float(lib["rabbit_gait_m3_speed"](beta)[0][0])
    assert speed == pytest.approx(0.55, rel=1e-6)


def gait(lib, which: str) -> tuple[int, np.ndarray]:
    """(M, beta): the reference gait of control_support, or a shipped gait file."""
    if which == "reference":
        return 3, reference_beta(lib)
    found = gait_file(which)
    if found is None:
        pytest.skip(f"rabbit/gaits/{which}.json does not exist yet")
    return found


@pytest.mark.parametrize("which", ["reference", "paper", "low-torque"])
def test_speed_on_the_orbit_equals_speed_map(lib, which):
    """Started on the periodic orbit, each step's length / time equals F(beta) to 1e-6
    (h = 0.5 ms; at the default h = 1 ms the bias is ~4e-6 on the paper gait)."""
    M, beta = gait(lib, which)
    speed, step_time, step_length, *_ = lib[f"rabbit_gait_m{M}_hzd"](beta)
    _, res = on_orbit(lib, beta, M, n_steps=4, substeps=2)
    assert res.fall is None, res.fall
    assert len(res.steps) == 4
    for s in res.steps:
        assert s.complete
        assert s.average_speed == pytest.approx(float(speed[0]), rel=1e-6)
        assert s.step_time == pytest.approx(float(step_time[0]), rel=1e-6)
        assert s.step_length == pytest.approx(float(step_length[0]), rel=1e-6)
        assert s.liftoff_vy >= 0.0
        assert s.min_normal_force > 0.0
        assert s.min_foot_y > -1e-9


def test_halving_dt_changes_step_speeds_below_1e_5(lib, beta):
    _, coarse = on_orbit(lib, beta, n_steps=4, dt=1e-3)
    _, fine = on_orbit(lib, beta, n_steps=4, dt=5e-4)
    v1, v2 = coarse.average_speeds(), fine.average_speeds()
    assert np.all(np.abs(v1 - v2) / v2 < 1e-5), np.abs(v1 - v2) / v2


def test_rk4_converges_fast_in_the_substep(lib, beta):
    """Per-step speed errors against h = 1/16 ms fall by > 10 per halving of h."""
    _, ref = on_orbit(lib, beta, n_steps=2, substeps=16)
    errors = []
    for substeps in (1, 2, 4):
        _, res = on_orbit(lib, beta, n_steps=2, substeps=substeps)
        errors.append(np.abs(res.average_speeds() - ref.average_speeds()).max())
    assert errors[0] < 1e-5 * ref.average_speeds()[0]
    assert errors[0] > 10 * errors[1] > 100 * errors[2], errors


def test_samples_on_the_control_grid(lib, beta):
    sim, res = on_orbit(lib, beta, n_steps=2)
    t = res.trajectory.t
    dt = sim.options.dt
    grid = t[:-1]  # the last sample is the post-impact state at the final impact
    np.testing.assert_allclose(np.diff(grid), dt, atol=1e-12)
    assert res.trajectory.step[-1] == 2
    assert t[-1] == pytest.approx(res.steps[-1].t_impact, abs=1e-15)


@pytest.mark.parametrize("reinit", [True, False])
def test_impact_reset_relabels_and_reinitializes_u(lib, beta, reinit):
    """After the impact x+ = (R Delta(q-, dq-), u+): u+ = u_io (S_L = 0) by default, else u-."""
    sim = LowLevel(3, HybridOptions(reinit_u_at_impact=reinit), library=lib)
    q, dq = post_impact_orbit_state(lib, beta)
    res = walk_from(sim, sim.initial_state(q, dq, beta), beta, n_steps=1)
    x_plus = res.final.x
    x_minus_u = res.trajectory.u[-2]  # a tick before the impact
    q_p, dq_p = x_plus[:5], x_plus[5:10]
    S_plus = sim.vector_field(x_plus, beta)["S_L"]
    if reinit:
        np.testing.assert_allclose(x_plus[10:], sim.u_io(q_p, dq_p, beta), atol=1e-12)
        assert np.abs(S_plus).max() < 1e-9
    else:
        assert np.abs(x_plus[10:] - x_minus_u).max() < 5.0  # continuous u, one tick apart
        assert np.abs(S_plus).max() > 1.0
    # relabeled: the new stance tibia is the old swing tibia at theta+ of the gait
    assert q_p[0] == pytest.approx(beta[3, -1], abs=1e-6)
    np.testing.assert_allclose(sim.monitor(x_plus, beta).foot_p, [-0.42, 0.0], atol=1e-6)


def test_fall_under_a_huge_disturbance_is_reported(lib, beta):
    sim = LowLevel(3, HybridOptions(), library=lib)
    q, dq = post_impact_orbit_state(lib, beta)
    x0 = sim.initial_state(q, dq, beta)
    res = walk_from(sim, x0, beta, n_steps=5, tau_dist=np.full(4, 50.0))
    fall = res.fall
    assert fall is not None
    assert fall.cause == "theta_dot_reversed", fall  # +50 N m on every joint: it falls back
    assert fall.step == 0 and 0.0 < fall.time < 0.5
    assert "fall at t =" in str(fall) and fall.cause in str(fall)
    assert res.trajectory.t[-1] == pytest.approx(fall.time)
    strict = LowLevel(3, HybridOptions(raise_on_fall=True), library=lib)
    with pytest.raises(FallError, match=fall.cause) as info:
        walk_from(strict, x0, beta, n_steps=5, tau_dist=np.full(4, 50.0))
    assert info.value.fall == fall


def test_fall_with_absurd_gains_or_too_slow_a_start(lib, beta):
    q, dq = post_impact_orbit_state(lib, beta)
    absurd = FLBSGains(lambda3=(-200.0,) * 4)  # dS/dt = +200 S: the sliding surface repels
    sim = LowLevel(3, HybridOptions(gains=absurd), library=lib)
    x0 = sim.initial_state(q, dq, beta)
    x0[10:] += 1.0
    res = walk_from(sim, x0, beta, n_steps=3)
    assert res.fall is not None and res.fall.cause == "theta_dot_reversed", res.fall  # thrown back
    assert res.fall.step == 0 and not res.steps
    slow = LowLevel(3, HybridOptions(), library=lib)
    res = walk_from(slow, slow.initial_state(q, 0.3 * dq, beta), beta, n_steps=3)
    assert res.fall is not None and res.fall.cause == "theta_dot_reversed", res.fall
    assert res.fall.step == 0


def test_swing_foot_below_the_ground_is_a_scuff(lib, beta):
    sim = LowLevel(3, HybridOptions(), library=lib)
    q, dq = post_impact_orbit_state(lib, beta)
    q = q.copy()
    q[4] -= 0.15  # swing tibia: the foot, behind the stance foot, 19 mm into the ground
    res = walk_from(sim, sim.initial_state(q, dq, beta), beta, n_steps=1)
    assert res.fall is not None and res.fall.cause == "scuff", res.fall
    assert "below the ground" in res.fall.detail


def test_no_impact_within_the_time_limit(lib, beta):
    sim = LowLevel(3, HybridOptions(max_step_time=0.3), library=lib)
    q, dq = post_impact_orbit_state(lib, beta)
    res = walk_from(sim, sim.initial_state(q, dq, beta), beta, n_steps=2)
    assert res.fall is not None and res.fall.cause == "no_impact"
    assert res.fall.time == pytest.approx(0.3, abs=1.5e-3)


def test_hook_runs_every_tick_and_can_disturb(lib, beta):
    """The paper's disturbance pattern, +tau on every joint for the first 20 % of each step.

    tau = 20 N m here: the reference gait is slow (0.55 m/s, peak 13 N m) and falls back
    under the paper's 100 N m within 10 ms (dtheta/dt reverses)."""
    step_time = float(lib["rabbit_gait_m3_hzd"](beta)[1][0])
    seen = []

    def hook(tick, cmd):
        seen.append((tick.t, tick.step, tick.impact))
        on = tick.t - tick.t_step_start < 0.2 * step_time
        cmd.tau_dist = np.full(4, 20.0 if on else 0.0)

    sim = LowLevel(3, HybridOptions(), library=lib)
    q, dq = post_impact_orbit_state(lib, beta)
    res = walk_from(sim, sim.initial_state(q, dq, beta), beta, n_steps=4, hook=hook)
    assert res.fall is None, res.fall
    assert len(seen) == res.n_ticks
    assert sum(impact for *_, impact in seen) == 3  # the 4th impact ends the run
    ts = np.array([t for t, *_ in seen])
    np.testing.assert_allclose(np.diff(ts), sim.options.dt, atol=1e-12)
    speeds = res.average_speeds()
    nominal = float(lib["rabbit_gait_m3_speed"](beta)[0][0])
    assert np.all(np.abs(speeds / nominal - 1) < 0.02), speeds
    assert np.abs(res.trajectory.y).max() > 1e-3  # the disturbance was felt


def test_paper_gait_survives_the_paper_disturbance(lib):
    """+100 N m on every joint for the first 20 % of 10 consecutive steps (scenario 3)."""
    M, beta = gait(lib, "paper")
    step_time = float(lib[f"rabbit_gait_m{M}_hzd"](beta)[1][0])

    def hook(tick, cmd):
        on = tick.t - tick.t_step_start < 0.2 * step_time
        cmd.tau_dist = np.full(4, 100.0 if on else 0.0)

    sim = LowLevel(M, HybridOptions(), library=lib)
    q, dq = post_impact_orbit_state(lib, beta)
    res = walk_from(sim, sim.initial_state(q, dq, beta), beta, n_steps=10, hook=hook)
    assert res.fall is None, res.fall
    nominal = float(lib[f"rabbit_gait_m{M}_speed"](beta)[0][0])
    assert np.all(np.abs(res.average_speeds() / nominal - 1) < 0.05)
    # the push right after impact presses the foot that just lifted off into the ground
    assert -0.005 < min(s.min_foot_y for s in res.steps) < 0.0


def elevate(beta: np.ndarray) -> np.ndarray:
    """Degree elevation M -> M + 1 (same curve): b'_i = i/(M+1) b_(i-1) + (1 - i/(M+1)) b_i."""
    M = beta.shape[1] - 1
    cols = [beta[:, 0]]
    for i in range(1, M + 1):
        cols.append(i / (M + 1) * beta[:, i - 1] + (1 - i / (M + 1)) * beta[:, i])
    cols.append(beta[:, M])
    return np.column_stack(cols)


def test_degree_elevated_gait_walks_the_same_orbit_with_m5(lib, beta):
    """The M = 5 functions on the M = 3 reference gait raised to degree 5 (the same curves,
    still impact invariant) give the same steps as the M = 3 functions."""
    beta5 = elevate(elevate(beta))
    assert beta5.shape == (4, 6)
    F3 = float(lib["rabbit_gait_m3_speed"](beta)[0][0])
    F5 = float(lib["rabbit_gait_m5_speed"](beta5)[0][0])
    assert F5 == pytest.approx(F3, rel=1e-12)
    _, res3 = on_orbit(lib, beta, 3, n_steps=2)
    _, res5 = on_orbit(lib, beta5, 5, n_steps=2)
    assert res5.fall is None
    np.testing.assert_allclose(res5.average_speeds(), res3.average_speeds(), rtol=1e-10)
    np.testing.assert_allclose(
        [s.t_impact for s in res5.steps], [s.t_impact for s in res3.steps], atol=1e-10
    )
