"""The stick-slip stance contact of the rigid plant (contact = "slip", core/rabbit_walk_slip.c).

The thresholds come from the reference gait's orbit (rabbit_gait_m3_margins), as in
test_plant: below its largest stance friction ratio the stuck foot would need more friction
than the ground has at some phase of every step, so the foot must slide there and stick
again once the reaction is back inside the cone. Energy is computed with the numpy
kinematics of conftest (a robot whose stance foot moves at dx_f), not with codegen.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import kinetic_energy, link_masses, link_states, requires_gcc
from control_support import walk_from

from rabbit.scenario import ScenarioError, load_scenario
from rabbit.sim.low_level import LowLevel
from rabbit.sim.options import HybridOptions
from rabbit.sim.orbit_start import post_impact_orbit_state
from rabbit.simulate import simulate


def walk(lib, beta, n_steps=3, **options):
    sim = LowLevel(3, HybridOptions(**options), library=lib)
    q, dq = post_impact_orbit_state(lib, beta)
    return walk_from(sim, sim.initial_state(q, dq, beta), beta, n_steps=n_steps)


@requires_gcc
def test_the_paper_pulses_make_the_foot_slide_and_stick_again(tmp_path):
    """paper-disturbance's +100 N m pulses (steps 30-49) on the family gait, mu = 0.7: at
    each pulse's onset the stuck foot would need more friction than the ground has, so it
    slides, and it sticks again within the step. The slide's bookkeeping adds up."""
    sc = load_scenario("paper-disturbance")
    sc = dataclasses.replace(sc, steps=33, plant=dataclasses.replace(sc.plant, contact="slip"))
    out = tmp_path / "pd"
    summary = simulate(sc, out=out, progress=False, figures=False, animation=False)
    assert not summary["fell"], summary["fall"]
    rows = np.genfromtxt(out / "steps.csv", delimiter=",", names=True)
    traj = np.load(out / "trajectory.npz")
    assert np.all(rows["slide"][:30] == 0.0) and np.all(rows["slip_ticks"][:30] == 0)
    assert np.all(rows["slide"][30:] > 0.0) and np.all(rows["slip_ticks"][30:] > 0)
    assert np.all(rows["slide"] < sc.plant.max_slip)
    assert summary["slide_worst"] == pytest.approx(rows["slide"].max(), rel=1e-12)
    assert summary["slide_total"] == pytest.approx(rows["slide"].sum(), rel=1e-12)
    # within step 30 the stance foot moves at the onset, then stays where it stopped
    t, xf = traj["t"], traj["stance_foot_x"]
    inside = (t > rows["t_start"][30] + 1e-9) & (t < rows["t_impact"][30] - 1e-9)
    x_step = xf[inside]
    moved = np.flatnonzero(np.diff(x_step) != 0.0)
    assert moved.size > 5 and moved[-1] < 0.5 * x_step.size, "it must stick again early"
    assert np.all(x_step[moved[-1] + 1 :] == x_step[-1])
    path = np.abs(np.diff(x_step)).sum()
    assert path == pytest.approx(rows["slide"][30], rel=0.05)  # samples vs the integrated path


@requires_gcc
def test_the_one_tick_observer_reads_a_pulse_not_the_slide_it_starts():
    """paper-disturbance's first pulse (+100 N m on all joints from the start of step 30) with
    the default one-tick observer (K_O = 1 / dt): the onset makes the stance foot slide, and
    the observer's estimate stays the pulse, within 15 N m once it has caught up (two ticks
    after the onset), and never much above it. Before the slide was taken off the residual
    (rabbit_momentum_rate_free's c), the slide's onset and stick read as 800-1,300 N m."""
    from rabbit.scenario import LowLevel
    from rabbit.study import closed_loop

    sc = load_scenario("paper-disturbance")
    ll = dataclasses.replace(sc.low_level, observer_gain=LowLevel().observer_gain)
    assert ll.observer_gain * ll.dt == 1.0
    out = closed_loop.walker(dataclasses.replace(sc, low_level=ll)).run(31)
    assert out.fall is None, out.fall
    s = out.samples
    on = np.flatnonzero((s["step"] == 30) & (s["tau"][:, 0] == 100.0))
    assert on.size > 50 and np.all(np.diff(on) == 1)
    slid = np.abs(np.diff(s["stance_foot"][on[0] : on[-1] + 2, 0])).sum()
    assert slid > 1e-6, slid  # the onset slides the foot (measured 0.08 mm; stuck: 0.0)
    dhat = s["dhat"][on]
    assert np.abs(dhat).max() <= 130.0, np.abs(dhat).max()
    np.testing.assert_allclose(dhat[2:], 100.0, atol=15.0)


@requires_gcc
def test_slip_mode_with_enough_friction_is_the_stuck_walk(lib, beta, orbit):
    """mu above both orbit ratios: nothing slides, and the walk is the unchecked one bit for
    bit (the judge adds no work while the foot is stuck)."""
    mu = 1.05 * orbit["impact"]
    free = walk(lib, beta)
    res = walk(lib, beta, friction=mu, contact="slip")
    assert res.fall is None
    np.testing.assert_array_equal(res.trajectory.x, free.trajectory.x)
    assert [s.t_impact for s in res.steps] == [s.t_impact for s in free.steps]
    assert all(s.slide == 0.0 and s.slip_ticks == 0 for s in res.steps)
    assert np.all(res.trajectory.stance_foot == 0.0)


def _energy(p, q, dq, dxf) -> float:
    """T + V of the robot whose stance foot moves at (dx_f, 0) (numpy kinematics)."""
    r, v = link_states(p, q, dq, base_velocity=(dxf, 0.0))
    return kinetic_energy(p, v, dq) + p.gravity * float(link_masses(p) @ r[:, 1])


@requires_gcc
def test_energy_does_not_increase_while_sliding(model, lib, beta):
    """A passive robot (torques clipped to 1e-12 N m) on slippery ground (mu = 0.1) from the
    orbit's start: while the foot slides Coulomb friction only takes energy out, so T + V
    never increases from one sample to the next over the sliding ticks, and it is conserved
    (to the RK4 error) while the foot is stuck."""
    p = model.params
    res = walk(lib, beta, n_steps=1, friction=0.1, contact="slip", torque_limit=1e-12)
    tr = res.trajectory
    E = np.array(
        [_energy(p, x[:5], x[5:10], f[1]) for x, f in zip(tr.x, tr.stance_foot, strict=True)]
    )
    sliding = (tr.stance_foot[:-1, 1] != 0.0) & (tr.stance_foot[1:, 1] != 0.0)
    assert sliding.sum() >= 20, "the foot must slide for the test to mean much"
    dE, tol = np.diff(E), 1e-9 * max(1.0, abs(E[0]))
    assert np.all(dE[sliding] <= tol), dE[sliding].max()
    assert -dE[sliding].sum() > 1e3 * tol, "the slide must dissipate for the test to mean much"
    stuck = (tr.stance_foot[:-1, 1] == 0.0) & (tr.stance_foot[1:, 1] == 0.0)
    if stuck.any():
        assert np.all(np.abs(dE[stuck]) <= 1e-6 * max(1.0, abs(E[0])))


@requires_gcc
def test_a_slide_longer_than_max_slip_is_a_fall(lib, beta, orbit):
    mu = 0.9 * orbit["stance"]
    res = walk(lib, beta, friction=mu, contact="slip", max_slip=1e-5)
    f = res.fall
    assert f is not None and f.cause == "slip", f
    assert "slid" in f.detail and "max_slip = 1e-05 m" in f.detail
    assert f.step == 0 and not res.steps


def test_scenario_contact_slip_and_max_slip(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text('name = "s"\ngait = "paper"\n[plant]\ncontact = "slip"\nmax_slip = 0.05\n')
    sc = load_scenario(path)
    assert sc.plant.contact == "slip" and sc.plant.max_slip == 0.05
    for bad, message in (("0.0", "max_slip"), ("-1.0", "max_slip"), ("nan", "max_slip")):
        path.write_text(f'name = "s"\ngait = "paper"\n[plant]\nmax_slip = {bad}\n')
        with pytest.raises(ScenarioError, match=message):
            load_scenario(path)
    with pytest.raises(ValueError, match="max_slip"):
        HybridOptions(max_slip=0.0)
