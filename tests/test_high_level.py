"""The high level on its own (rabbit.high_level, rabbit.knobs): reference shaping and limits,
the C^1 knob follower, eq. 28-30 on the family's knobs, saturation at the border."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import requires_gcc

from rabbit.high_level import AdaptiveDeforming, KnobFilter, ReferenceLimiter, ShapedDemand
from rabbit.scenario import HighLevel


def _run_shaper(sh: ShapedDemand, target: float, t_end: float, dt: float = 0.01):
    out = []
    for _ in range(round(t_end / dt)):
        out.append(sh.update(target, 0.0, dt))
    return np.array(out)


def test_shaped_step_has_no_overshoot_and_a_consistent_derivative():
    sh = ShapedDemand(0.2, 1.0, (0.4, 1.8))
    vals = _run_shaper(sh, 1.2, 5.0)
    v, dv = vals[:, 0], vals[:, 1]
    assert np.all(np.diff(v) >= -1e-15) and v.max() <= 1.2 + 1e-12
    assert v[-1] == pytest.approx(1.2, abs=1e-6)
    # dv is the derivative of v (central differences of the exact filter steps)
    np.testing.assert_allclose((v[2:] - v[:-2]) / 0.02, dv[1:-1], atol=2e-3)


def test_shaped_demand_is_clamped_to_the_reachable_range():
    sh = ShapedDemand(0.2, 1.0, (0.4, 1.8))
    assert _run_shaper(sh, 100.0, 5.0)[-1, 0] == pytest.approx(1.8, abs=1e-6)
    assert _run_shaper(sh, -3.0, 5.0)[-1, 0] == pytest.approx(0.4, abs=1e-6)


def test_lead_is_the_reference_plus_lead_times_its_rate():
    sh = ShapedDemand(0.2, 1.0, (0.4, 1.8))
    _run_shaper(sh, 1.2, 0.3)
    v, dv = sh.v, sh.dv
    led, _ = sh.led(0.5)
    assert led == pytest.approx(v + 0.5 * dv) and dv > 0
    assert sh.led(0.0) == (v, dv)
    assert sh.led(100.0)[0] == 1.8  # clamped to the range


def test_reference_limiter_holds_the_tube_and_the_rate():
    ref = ReferenceLimiter(1.0, 0.1, 0.5)
    dt = 0.01
    vs = []
    for _ in range(300):
        v, dv = ref.update(1.6, 0.0, 0.8, 1.25, dt)
        assert abs(dv) <= 0.5 + 1e-12
        vs.append(v)
    assert max(vs) <= 1.25 + 1e-9 and vs[-1] == pytest.approx(1.25, abs=1e-6)
    assert ref.limited


def test_knob_filter_is_c1_and_converges():
    f = KnobFilter(0.02, np.zeros(3))
    target = np.array([1.0, -0.2, 0.05])
    ks, dks = [], []
    for _ in range(300):
        f.advance(target, 1e-3)
        ks.append(f.k.copy())
        dks.append(f.dk.copy())
    dks = np.array(dks)
    assert np.max(np.abs(np.diff(dks, axis=0))) < 2.0 * np.max(np.abs(target)) / 0.02**2 * 1e-3
    np.testing.assert_allclose(ks[-1], target, atol=1e-4)
    # exact solution of the critically damped follower from rest: 1 - (1 + t/tau) e^(-t/tau)
    t = 0.3
    assert ks[-1][0] == pytest.approx(1 - (1 + t / 0.02) * math.exp(-t / 0.02), abs=1e-12)


@pytest.fixture(scope="module")
def family_knobs():
    from rabbit.gait import load_gait
    from rabbit.knobs import FamilyKnobs

    return FamilyKnobs(load_gait("family"), HighLevel())


def _drive(hl: AdaptiveDeforming, v_des: float, seconds: float, dt: float = 0.01):
    for _ in range(round(seconds / dt)):
        hl.update(v_des, 0.0, np.array([0.3, 0.3]), dt)


@requires_gcc
def test_eq30_drives_the_speed_map_to_a_reachable_demand(family_knobs):
    hl = AdaptiveDeforming(family_knobs, ("pace",), HighLevel())
    _drive(hl, 1.3, 40.0)
    assert hl.state.speed == pytest.approx(1.3, abs=1e-4)
    assert not hl.state.saturated
    assert family_knobs.valid(hl.state.beta_c)


@requires_gcc
def test_eq30_saturates_at_the_border_and_stays_valid(family_knobs):
    hl = AdaptiveDeforming(family_knobs, ("pace", "torso"), HighLevel())
    _drive(hl, 5.0, 30.0)
    assert hl.state.saturated and hl.state.saturation_events >= 1
    assert family_knobs.valid(hl.state.beta_c)
    integral = hl.state.integral
    _drive(hl, 5.0, 1.0)
    assert hl.state.integral == integral  # anti-windup: frozen at the border


@requires_gcc
def test_unknown_knob_is_refused(family_knobs):
    with pytest.raises(ValueError, match="not available"):
        AdaptiveDeforming(family_knobs, ("hip",), HighLevel())


@requires_gcc
@pytest.mark.parametrize("active", [("torso",), ("pace", "step_length"), ("torso", "step_length")])
def test_any_subset_of_family_knobs_regulates(family_knobs, active):
    hl = AdaptiveDeforming(family_knobs, active, HighLevel())
    start = hl.state.beta_c.copy()
    _drive(hl, 1.08, 40.0)
    assert hl.state.speed == pytest.approx(1.08, abs=1e-3)
    moved = np.flatnonzero(np.abs(hl.state.beta_c - start) > 1e-9)
    assert set(moved) <= {family_knobs.names.index(k) for k in active}
    assert family_knobs.valid(hl.state.beta_c)
