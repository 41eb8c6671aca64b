"""The high level and the critic of the C core (rabbit_walk.c), in isolation and in the loop.

Analytic cases: the critically damped follower against its closed form; each critic rule
(eq. 31-32) and the alpha floor; eq. 28-30 driving F to a reachable demand, saturating at the
valid region's border with a frozen integral (anti-windup), any subset of knobs. The knobs'
validity in the loop is judged by the Python knob map (rabbit.knobs: the knob domain and the
margins' verdict of the beta Python builds), not by the C core's own rabbit_walk_valid, the
predicate its high level enforces.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import requires_gcc

from rabbit import walk_config
from rabbit.gait import load_gait
from rabbit.knobs import knob_map
from rabbit.reachable import reachable_range
from rabbit.scenario import Critic, Demand, HighLevel, Scenario
from rabbit.sim.options import HybridOptions
from rabbit.walk import Core, Walker

pytestmark = requires_gcc
OPTIONS = HybridOptions(torque_limit=150.0, friction=0.7, record_trajectory=True)


@pytest.fixture(scope="module")
def family():
    return load_gait("family")


def _walker(family, active=("pace",), v=1.0, critic=None, **hl):
    sc = Scenario(
        name="t",
        knobs=active,
        demand=Demand(initial=v),
        high_level=HighLevel(**hl),
        critic=critic or Critic(),
    )
    knobs = knob_map(family, sc.high_level)
    reachable = reachable_range(knobs, sc.knobs, sc.high_level)
    cfg = walk_config.scenario(Core.of(family.library), sc, knobs, OPTIONS, reachable)
    return Walker(family.library, cfg), knobs, reachable


def test_follower_is_the_exact_critically_damped_step(family):
    core = Core.of(family.library)
    v, dv = np.zeros(1), np.zeros(1)
    dvs = []
    for _ in range(300):
        core.lib.rabbit_walk_follow(v.ctypes.data, dv.ctypes.data, 1.0, 0.02, 1e-3)
        dvs.append(dv[0])
    t = 0.3  # from rest: 1 - (1 + t / tau) e^(-t / tau)
    assert v[0] == pytest.approx(1 - (1 + t / 0.02) * math.exp(-t / 0.02), abs=1e-12)
    # C^1: the rate moves by at most (target / tau^2) dt per step
    assert np.max(np.abs(np.diff(dvs))) <= 1.0 / 0.02**2 * 1e-3


def _critic(family, **params):
    walker, _, _ = _walker(family, critic=Critic(**params))
    return walker


def test_critic_rule_1_drops_alpha_when_psi_is_high(family):
    w = _critic(family)
    for _ in range(2000):  # e_psi > E_max: u_psi = 1, psi -> 1
        psi, alpha = w.critic(0.2, 1e-3)
    assert psi > 0.6
    np.testing.assert_array_equal(alpha, [0.01, 0.01])


def test_critic_rule_3_restores_alpha_up_to_its_nominal(family):
    w = _critic(family)
    for _ in range(2000):
        w.critic(0.2, 1e-3)
    seen = []
    for _ in range(5000):  # no error: psi decays below 0.2, alpha grows at `increase`
        psi, alpha = w.critic(0.0, 1e-3)
        seen.append(alpha[0])
    assert psi < 0.2
    np.testing.assert_allclose(alpha, [0.3, 0.3], rtol=0, atol=0)
    assert np.all(np.diff(seen) >= 0) and max(seen) <= 0.3


def test_critic_decrease_never_raises_alpha_to_its_floor(family):
    """Rule 1 sets alpha = 0.01 < alpha_min = 0.05; psi then falls to ~0.3 and rises again
    through the 0.35-0.55 band (dpsi/dt > 0, the decrease rule). The decrease must not lift
    alpha to alpha_min (the old floor did: 0.01 -> 0.05, fivefold)."""
    w = _critic(family)
    for _ in range(2000):
        w.critic(0.2, 1e-3)
    psi = 1.0
    while psi > 0.3:  # decay, above rule 3's 0.2
        psi, alpha = w.critic(0.0, 1e-3)
    assert 0.2 < psi <= 0.3 and alpha[0] == 0.01
    in_band = []
    while psi < 0.58:
        psi, alpha = w.critic(0.2, 1e-3)
        if 0.35 < psi < 0.55:
            in_band.append(alpha[0])
    assert in_band and max(in_band) <= 0.01


def test_critic_decrease_is_floored_at_alpha_min(family):
    """From the nominal 0.3, rising through the band decays alpha by `decrease`, floored."""
    w = _critic(family, decrease=200.0)
    psi, alpha = 0.0, None
    while psi < 0.55:
        psi, alpha = w.critic(0.2, 1e-3)
    assert alpha[0] == pytest.approx(0.05)


def _walk(walker, n):
    out = walker.run(n)
    assert out.fall is None, out.fall
    return out


def test_eq30_drives_the_speed_map_to_a_reachable_demand(family):
    """In the loop (shaped, led, rate-limited reference; knobs at rest through impacts) F
    overshoots a 1.0 -> 1.3 demand by ~4 % in the first steps, then converges on the slow
    mode of the integral of eq. 28: within 0.15 % after 50 steps, and still closing."""
    walker, knobs, _ = _walker(family, v=1.3)
    out = _walk(walker, 50)
    last = out.steps[-1]
    assert last["v_recommended"] == pytest.approx(1.3, rel=1.5e-3)
    errors = np.abs(out.steps["v_recommended"][30:] - 1.3)
    assert np.all(np.diff(errors) < 0)
    assert out.steps[-5:]["saturated"].sum() == 0
    assert knobs.valid(out.samples[-1]["knobs"])
    # the reference moves once per update period (10 ticks), at most 0.5 m/s^2
    s = out.samples[:-1:10]
    rate = np.diff(s["v_reference"]) / np.diff(s["t"])
    assert 0.4 < np.max(np.abs(rate)) <= 0.5 * (1 + 1e-9)


def test_eq30_saturates_at_the_border_and_stays_valid(family):
    """A demand of 5 m/s: the reference is clamped to the range, the pace rests at its
    border, every step from then on is flagged saturated, and the knobs stay valid."""
    walker, knobs, reachable = _walker(family, v=5.0)
    out = _walk(walker, 25)
    assert out.steps[-10:]["saturated"].min() == 1.0
    s = out.samples
    assert np.all(s["v_reference"] <= reachable["speed_max"] * (1 + 1e-12))
    assert all(knobs.valid(k) for k in s["knobs"][::100])
    assert out.steps[-1]["v_recommended"] == pytest.approx(reachable["speed_max"], rel=1e-3)


def test_unknown_knob_is_refused(family):
    sc = Scenario(name="t", knobs=("hip",))
    knobs = knob_map(family, sc.high_level)
    reach = {"speed_min": 0.4, "speed_max": 1.8}
    with pytest.raises(ValueError, match="not available"):
        walk_config.scenario(Core.of(family.library), sc, knobs, OPTIONS, reach)


@pytest.mark.parametrize("active", [("torso",), ("pace", "step_length"), ("torso", "step_length")])
def test_any_subset_of_family_knobs_regulates(family, active):
    walker, knobs, _ = _walker(family, active=active, v=1.08)
    out = _walk(walker, 50)
    assert out.steps[-1]["v_recommended"] == pytest.approx(1.08, abs=2e-3)
    k = out.samples["knobs"]
    moved = np.flatnonzero(np.abs(k[-1] - k[0]) > 1e-9)
    assert set(moved) <= {knobs.names.index(n) for n in active}
    assert knobs.valid(k[-1])


def test_the_knob_domain_contains_the_familys_own_gaits(family):
    """A scenario box narrower than the family (step length >= 0.42 m, where the family's
    slow members walk 0.38-0.42 m steps) cuts off neither the reachable range nor the walk:
    the domain is widened to the family's extreme step length (the spline's exact extremum,
    above which a dense sample of the chart never goes), in Python and in the C core, and a
    0.45 m/s demand is walked there without saturating."""
    lo, hi = family.chart_bounds(0)
    dense = family.chart_array(np.linspace(*family.pace_range, 20001))[:, 0]
    assert lo <= dense.min() <= lo + 1e-9 and hi - 1e-9 <= dense.max() <= hi
    assert lo < 0.42 < hi < 0.9
    walker, knobs, reachable = _walker(family, v=0.45, step_bounds=(0.42, 0.9))
    assert knobs.step_bounds == (lo, 0.9) and knobs.torso_bounds == (1.1, 2.2)
    assert reachable["speed_min"] == pytest.approx(family.pace_range[0], abs=1e-6)
    out = _walk(walker, 40)
    assert out.steps[-1]["v_recommended"] == pytest.approx(0.45, rel=2e-3)
    assert out.steps[-10:]["saturated"].sum() == 0
