"""The plant held to physics: the [plant] scenario table, the friction cone checked every
tick (strict: a slip is a fall; report: counted), and the actuator torque limit.

The friction thresholds come from the reference gait's orbit (rabbit_gait_m3_margins):
its largest stance ratio |F_x| / F_y and its impact-impulse ratio |P_x| / P_y.
"""

from __future__ import annotations

import dataclasses
import re

import numpy as np
import pytest
from conftest import requires_gcc
from control_support import walk_from

from rabbit.results import RunResults, format_summary, summarize
from rabbit.scenario import Plant, Scenario, ScenarioError, load_scenario
from rabbit.sim.low_level import LowLevel
from rabbit.sim.options import HybridOptions
from rabbit.sim.orbit_start import post_impact_orbit_state

# ---------------------------------------------------------------------- (a) [plant] table

HEAD = 'name = "p"\ngait = "paper"\n'


def _load(tmp_path, text: str) -> Scenario:
    path = tmp_path / "p.toml"
    path.write_text(HEAD + text)
    return load_scenario(path)


def test_plant_defaults_hold_the_plant_to_physics(tmp_path):
    sc = _load(tmp_path, "")
    assert sc.plant == Plant()
    assert sc.plant.engine == "rigid" and sc.plant.model == ""
    assert sc.plant.torque_limit == 150.0 and sc.torque_limit == 150.0  # on by default
    assert sc.plant.friction == 0.7 and sc.plant.contact == "slip" and sc.plant.max_slip == 0.02
    assert Scenario(name="x").plant == Plant()


def test_plant_table_is_read(tmp_path):
    sc = _load(
        tmp_path,
        '[plant]\nengine = "rigid"\nmodel = ""\ntorque_limit = 80\nfriction = 0.4\n'
        'contact = "report"\n',
    )
    assert sc.plant == Plant("rigid", "", 80.0, 0.4, "report")
    assert sc.torque_limit == 80.0


def test_torque_limit_zero_is_off(tmp_path):
    sc = _load(tmp_path, "[plant]\ntorque_limit = 0\n")
    assert sc.plant.torque_limit == 0.0
    assert sc.plant.saturation is None and sc.torque_limit is None


def test_old_top_level_torque_limit_still_works(tmp_path):
    assert _load(tmp_path, "torque_limit = 90.0\n").plant.torque_limit == 90.0
    both = _load(tmp_path, "torque_limit = 90.0\n[plant]\ntorque_limit = 90.0\nfriction = 0.5\n")
    assert both.plant.torque_limit == 90.0 and both.plant.friction == 0.5
    # the older constructor keyword: a number sets the limit, None turns it off
    assert Scenario(name="x", torque_limit=60.0).plant.torque_limit == 60.0
    assert Scenario(name="x", torque_limit=None).torque_limit is None
    sc = Scenario(name="x", torque_limit=60.0)
    assert dataclasses.replace(sc, steps=3).torque_limit == 60.0
    assert dataclasses.replace(sc, plant=Plant(torque_limit=20.0)).torque_limit == 20.0
    with pytest.raises(ScenarioError, match="disagrees"):
        Scenario(name="x", torque_limit=60.0, plant=Plant(torque_limit=20.0))


BAD_PLANT = {
    "engine": ('[plant]\nengine = "bullet"\n', r"'plant\.engine'.*one of 'rigid'.*'bullet'"),
    "model": ('[plant]\nmodel = "heavy"\n', r"'plant\.model'.*unknown model 'heavy'"),
    "torque negative": ("[plant]\ntorque_limit = -5\n", r"'plant\.torque_limit'.*>= 0"),
    "torque string": ('[plant]\ntorque_limit = "big"\n', r"'plant\.torque_limit'.*number"),
    "torque bool": ("[plant]\ntorque_limit = false\n", r"'plant\.torque_limit'.*number"),
    "friction zero": ("[plant]\nfriction = 0.0\n", r"'plant\.friction'.*> 0"),
    "friction inf": ("[plant]\nfriction = inf\n", r"'plant\.friction'.*finite"),
    "contact": (
        '[plant]\ncontact = "soft"\n',
        r"'plant\.contact'.*'slip', 'strict', 'report'.*'soft'",
    ),
    "unknown key": ("[plant]\nmass = 3\n", r"'plant\.mass'.*unknown"),
    "not a table": ("plant = 3\n", r"'plant'.*table"),
    "legacy negative": ("torque_limit = -1\n", r"'torque_limit'.*>= 0"),
    "legacy differs": (
        "torque_limit = 90.0\n[plant]\ntorque_limit = 100.0\n",
        r"'torque_limit'.*disagrees with plant\.torque_limit",
    ),
}


@requires_gcc
def test_low_level_robustness_keys_are_read_and_mapped(tmp_path):
    """A scenario without [low_level] gets the C core's defaults (rabbit_walk_default_config:
    the torque filter on, the one-tick observer K_O = 1 / dt); given keys are mapped."""
    from rabbit.gait import load_gait
    from rabbit.walk import Core
    from rabbit.walk.core import Config
    from rabbit.walk_config import hybrid_options

    c = Config(Core.of(load_gait("family").library))
    sc = _load(tmp_path, "")
    ll = sc.low_level
    assert (ll.torque_filter, ll.normal_force_min, ll.friction_margin, ll.observer_gain) == (
        bool(c["torque_filter"]), c["filter_normal_min"], c["friction_margin"], c["observer_gain"]
    )  # fmt: skip
    assert ll.observer_gain * ll.dt == 1.0 and ll.torque_filter
    o = hybrid_options(sc)
    assert (o.torque_filter, o.observer_gain) == (True, ll.observer_gain)
    sc = _load(
        tmp_path,
        "[low_level]\ntorque_filter = false\nnormal_force_min = 30\nfriction_margin = 0.8\n"
        "observer_gain = 200\n",
    )
    o = hybrid_options(sc)
    assert (o.torque_filter, o.filter_normal_min, o.friction_margin, o.observer_gain) == (
        False, 30.0, 0.8, 200.0
    )  # fmt: skip


def test_the_default_observer_gain_with_a_longer_tick_says_what_to_set(tmp_path):
    with pytest.raises(ScenarioError, match=r"observer_gain.*the default.*observer_gain = 500"):
        _load(tmp_path, "[low_level]\ndt = 0.002\n")


BAD_LOW_LEVEL = {
    "filter not bool": ("[low_level]\ntorque_filter = 1\n", r"'low_level\.torque_filter'.*true"),
    "margin above 1": ("[low_level]\nfriction_margin = 1.5\n", r"'low_level\.friction_margin'"),
    "force negative": ("[low_level]\nnormal_force_min = -1\n", r"'low_level\.normal_force_min'"),
    "gain negative": ("[low_level]\nobserver_gain = -1\n", r"'low_level\.observer_gain'"),
    "gain past 1/dt": (
        "[low_level]\nobserver_gain = 2000\n",
        r"'low_level\.observer_gain'.*1 / dt",
    ),
}


@pytest.mark.parametrize("case", sorted(BAD_LOW_LEVEL))
def test_bad_low_level_robustness_keys_are_refused(case, tmp_path):
    text, message = BAD_LOW_LEVEL[case]
    with pytest.raises(ScenarioError, match=message):
        _load(tmp_path, text)


@pytest.mark.parametrize("case", sorted(BAD_PLANT))
def test_bad_plant_is_refused(case, tmp_path):
    text, pattern = BAD_PLANT[case]
    with pytest.raises(ScenarioError) as info:
        _load(tmp_path, text)
    msg = str(info.value)
    assert str(tmp_path / "p.toml") in msg
    assert re.search(pattern, msg), msg


def test_hybrid_options_validate_the_contact_settings():
    assert HybridOptions().friction is None and HybridOptions().contact == "slip"
    with pytest.raises(ValueError, match="friction"):
        HybridOptions(friction=0.0)
    with pytest.raises(ValueError, match="contact"):
        HybridOptions(contact="soft")


# ---------------------------------------------------------------------- closed loop


def walk(lib, beta, n_steps=3, hook=None, **options):
    sim = LowLevel(3, HybridOptions(**options), library=lib)
    q, dq = post_impact_orbit_state(lib, beta)
    return sim, walk_from(sim, sim.initial_state(q, dq, beta), beta, n_steps=n_steps, hook=hook)


@pytest.fixture(scope="module")
def unchecked(lib, beta):
    """The same walk without the friction check."""
    return walk(lib, beta)[1]


# ---------------------------------------------------------------------- (b) strict


@requires_gcc
def test_strict_stance_slip_ends_the_run(lib, beta, orbit, unchecked):
    mu = 0.95 * orbit["stance"]
    _, res = walk(lib, beta, friction=mu, contact="strict")
    f = res.fall
    assert f is not None and f.cause == "slip", f
    assert "stance" in f.detail and f"mu = {mu:g}" in f.detail and f"t = {f.time:.4f}" in f.detail
    ratio = float(re.search(r"F_y = ([0-9.]+) >", f.detail).group(1))
    assert ratio > mu
    assert f.step == 0 and 0.0 < f.time < orbit["T"]
    # everything up to the slip is kept: the samples are those of the unchecked walk
    tr, ref = res.trajectory, unchecked.trajectory
    assert tr.t[-1] == pytest.approx(f.time)
    n = len(tr.t)
    np.testing.assert_array_equal(tr.x, ref.x[:n])
    assert not res.steps


@requires_gcc
def test_strict_impact_slip_keeps_the_steps_before(lib, beta, orbit, unchecked):
    """mu between the stance and the impact ratio: step 0 walks, its impact slips."""
    mu = 0.5 * (orbit["stance"] + orbit["impact"])
    _, res = walk(lib, beta, friction=mu, contact="strict")
    f = res.fall
    assert f is not None and f.cause == "slip", f
    assert "impact" in f.detail and f"mu = {mu:g}" in f.detail
    assert len(res.steps) == 1 and res.steps[0].complete
    kept, ref = res.steps[0], unchecked.steps[0]
    assert kept.impact_slip and kept.slip_ticks == 0
    assert kept.t_impact == ref.t_impact and kept.average_speed == ref.average_speed
    assert kept.impulse_friction_ratio > mu
    assert f.step == 1 and f.time == pytest.approx(kept.t_impact, abs=1e-12)
    assert res.trajectory.t[-1] == pytest.approx(f.time, abs=1e-12)


def push_in_step_2(T: float):
    """+30 N m on every joint for the first 80 % of step 2 (T: the orbit's step time)."""

    def hook(tick, cmd):
        on = tick.step == 2 and tick.t - tick.t_step_start < 0.8 * T
        cmd.tau_dist[...] = 30.0 if on else 0.0

    return hook


@requires_gcc
def test_strict_slip_under_a_push_after_two_steps(lib, beta, orbit):
    """mu above both orbit ratios: steps 0 and 1 walk within the cone, a push makes the
    stance foot slip in step 2 (the stance ratio reaches ~0.7 when the push stops)."""
    mu = 1.05 * orbit["impact"]
    hook = push_in_step_2(orbit["T"])
    _, res = walk(lib, beta, n_steps=4, hook=hook, friction=mu, contact="strict")
    f = res.fall
    assert f is not None and f.cause == "slip" and "stance" in f.detail, f
    assert f.step == 2 and [s.index for s in res.steps] == [0, 1]
    assert res.steps[1].t_impact < f.time < res.steps[1].t_impact + orbit["T"]
    assert res.trajectory.t[-1] == pytest.approx(f.time)
    # report mode: the same push is survived, its slip counted in step 2 only
    _, rep = walk(lib, beta, n_steps=4, hook=hook, friction=mu, contact="report")
    assert rep.fall is None and len(rep.steps) == 4
    ticks = [s.slip_ticks for s in rep.steps]
    assert ticks[2] > 0 and ticks[:2] == [0, 0] and ticks[3] == 0, ticks


# ---------------------------------------------------------------------- (c) report


@requires_gcc
def test_report_mode_walks_and_counts(lib, beta, orbit, unchecked):
    below = 0.95 * orbit["stance"]
    between = 0.5 * (orbit["stance"] + orbit["impact"])
    above = 1.05 * orbit["impact"]
    counts = {}
    for name, mu in (("below", below), ("between", between), ("above", above)):
        _, res = walk(lib, beta, friction=mu, contact="report")
        assert res.fall is None, (name, res.fall)
        assert len(res.steps) == 3
        # counting changes nothing in the walk
        np.testing.assert_array_equal(res.trajectory.x, unchecked.trajectory.x)
        counts[name] = [(s.slip_ticks, s.impact_slip) for s in res.steps]
    assert all(ticks > 0 and slip for ticks, slip in counts["below"]), counts
    assert all(ticks == 0 and slip for ticks, slip in counts["between"]), counts
    assert all(ticks == 0 and not slip for ticks, slip in counts["above"]), counts
    assert [(s.slip_ticks, s.impact_slip) for s in unchecked.steps] == [(0, False)] * 3
    # strict with mu above the orbit's ratios walks as well
    _, res = walk(lib, beta, friction=above, contact="strict")
    assert res.fall is None and len(res.steps) == 3


# ---------------------------------------------------------------------- (d) torque limit


@requires_gcc
def test_torque_limit_clips_the_plant_torque(lib, beta, orbit, unchecked):
    limit = 0.93 * orbit["torque"]  # the reference gait still walks with it
    sim, res = walk(lib, beta, torque_limit=limit)
    assert res.fall is None, res.fall
    assert max(s.peak_abs_u_cmd for s in res.steps) > limit  # the controller asked for more
    for s in res.steps:
        assert s.peak_abs_u <= limit + 1e-12
    assert max(s.peak_abs_u for s in res.steps) == pytest.approx(limit)
    assert res.average_speeds()[0] != unchecked.average_speeds()[0]
    for s in unchecked.steps:  # without a limit the plant applies the controller's u
        assert s.peak_abs_u == s.peak_abs_u_cmd

    # the generated plant uses clip(u): its ddq and the monitor's stance reaction at a
    # state whose u exceeds the limit equal the unlimited plant's at the clipped u
    x = res.trajectory.x[np.argmax(np.abs(res.trajectory.u).max(axis=1))].copy()
    x[10:14] *= 1.5 * limit / np.abs(x[10:14]).max()
    assert np.abs(x[10:14]).max() > limit
    free = LowLevel(3, HybridOptions(), library=lib)
    x_clip = np.concatenate([x[:10], sim.applied_torque(x[10:14])])
    np.testing.assert_allclose(np.abs(x_clip[10:14]).max(), limit)
    dx_lim = sim.vector_field(x, beta)["dx"]
    dx_clip = free.vector_field(x_clip, beta)["dx"]
    np.testing.assert_allclose(dx_lim[:10], dx_clip[:10], rtol=1e-12, atol=1e-9)
    assert np.abs(dx_lim[5:10] - free.vector_field(x, beta)["dx"][5:10]).max() > 1e-3
    np.testing.assert_allclose(
        sim.monitor(x, beta).grf, free.monitor(x_clip, beta).grf, rtol=1e-12, atol=1e-9
    )


# ---------------------------------------------------------------------- (e) torque filter


@requires_gcc
def test_the_torque_filter_holds_the_limit_without_windup(lib, beta, orbit):
    """Anti-windup: with the filter, the integrated u restarts from the applied torque
    whenever the limit acted, so no tick starts from a u past the limit."""
    limit = 0.93 * orbit["torque"]
    _, plain = walk(lib, beta, torque_limit=limit)
    _, res = walk(lib, beta, torque_limit=limit, torque_filter=True)
    assert res.fall is None, res.fall
    assert np.abs(plain.trajectory.u).max() > limit  # without it the integrator winds up
    assert np.abs(res.trajectory.u[:-1]).max() <= limit + 1e-9  # the last: the stop at an impact
    for s in res.steps:
        assert s.peak_abs_u <= limit + 1e-9 and s.peak_abs_u_cmd > limit
        assert s.filter_ticks == 0  # only the limit acted (no contact constraint)


@requires_gcc
def test_the_torque_filter_starts_every_tick_inside_the_cone(lib, beta, orbit, unchecked):
    """The orbit needs a friction ratio of orbit["stance"]. With mu 5 % below it and the
    filter on, every tick starts from a torque whose stance reaction (the sample's, after the
    filter) is inside the filter's cone friction_margin * mu with F_n >= normal_force_min;
    the filter acted in a counted number of ticks (the gait itself needs more friction, so
    the walk may still fail: that is the judge's call, not the filter's)."""
    mu, margin = 0.95 * orbit["stance"], 0.9
    sim, res = walk(lib, beta, friction=mu, contact="report", torque_filter=True)
    _, off = walk(lib, beta, friction=mu, contact="report")
    assert sum(s.slip_ticks for s in off.steps) > 0 and all(s.filter_ticks == 0 for s in off.steps)
    assert sum(s.filter_ticks for s in res.steps) > 0
    grf = np.array([sim.monitor(x, beta).grf for x in res.trajectory.x[:-1]])  # the last: the end
    assert (grf[:, 1] >= 20.0 - 1e-6).all()
    assert (np.abs(grf[:, 0]) <= margin * mu * grf[:, 1] + 1e-6).all()


# ---------------------------------------------------------------------- results


def _results(**kw) -> RunResults:
    rows = [
        {
            "v_actual": 1.0,
            "v_desired": 1.0,
            "v_recommended": 1.0,
            "saturated": 0,
            "peak_abs_u": 10.0,
            "min_normal_force": 100.0,
            "max_friction_ratio": 0.3,
            "slip_ticks": ticks,
            "impact_slip": slip,
        }
        for ticks, slip in ((3, 1), (0, 0), (2, 1))
    ]
    traj = {"u": np.ones((5, 4)), "y_norm": np.zeros(5)}
    return RunResults(
        scenario="s",
        gait="g",
        knobs=("torso",),
        steps=rows,
        trajectory=traj,
        reachable={},
        fall=None,
        wall_time=1.0,
        simulated_time=1.0,
        demand_kind="steps",
        **kw,
    )


def test_summary_has_the_plant_and_the_slip_counts():
    plant = {"engine": "rigid", "torque_limit": 150.0, "friction": 0.7, "contact": "report"}
    summary = summarize(_results(plant=plant))
    assert summary["plant"] == plant
    assert summary["slip_ticks"] == 5 and summary["impact_slips"] == 2
    assert "friction cone violated in 5 ticks and at 2 impacts (report mode)" in (
        format_summary(summary)
    )
    assert summarize(_results())["plant"] is None  # older callers: no plant block
