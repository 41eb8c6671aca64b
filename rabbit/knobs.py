"""The knobs the high level moves: one interface over a single gait and a gait family.

A knob map turns a knob vector k into an impact-invariant beta with F(k) and dF/dk:

* `GaitKnobs`: the characterization map around one gait, k = (torso angle
  at impact [rad], step length [m]);
* `FamilyKnobs`: a gait family (rabbit.gait.family), k = (pace [m/s], torso angle offset
  [rad], step length offset [m]) from the family's interpolated member at that pace.

`valid(k)` is the knob domain (torso angle and step length inside the scenario's bounds,
the pace inside the members' range) and the orbit's validity verdict. On a family the
domain's bounds (`torso_bounds`, `step_bounds`) are the scenario's widened to contain the
family's own gaits along the pace: a member is an optimized gait of its robot, made under
the optimizer's bounds (step length 0.25-0.9 m), so the scenario's box limits what the
offsets add, not the family (docs/own-robot.md, section 6). The C core gets the same
bounds (rabbit.walk_config).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .gait import Gait
from .gait.family import FAMILY_KNOBS, GaitFamily
from .scenario import HighLevel, ScenarioError


@dataclass(frozen=True)
class KnobPoint:
    """F(k) [m/s], dF/dk and beta at a knob vector k."""

    speed: float
    jac: np.ndarray
    beta: np.ndarray


def _covering(bounds, span: tuple[float, float]) -> tuple[float, float]:
    """The interval `bounds` widened to contain `span` (unchanged where it already does)."""
    return min(float(bounds[0]), span[0]), max(float(bounds[1]), span[1])


class GaitKnobs:
    """k = (torso angle at impact, step length) on the characterization map of one gait."""

    names = ("torso", "step_length")

    def __init__(self, gait: Gait, params: HighLevel):
        self.gait, self.p = gait, params
        self.library = gait.library
        self.M = gait.M
        self.scales = np.array(params.knob_scales, dtype=float)
        self.torso_bounds = tuple(params.torso_bounds)
        self.step_bounds = tuple(params.step_bounds)

    def start(self) -> np.ndarray:
        return self.gait.nominal_characterization().copy()

    def evaluate(self, k) -> KnobPoint:
        F, jac, beta = self.gait.speed_characterization(k)
        return KnobPoint(F, jac, beta)

    def beta(self, k) -> np.ndarray:
        return self.gait.characterize(k)

    def physical(self, k) -> dict[str, float]:
        return {"torso": float(k[0]), "step_length": float(k[1])}

    def physical_arrays(self, K: np.ndarray) -> dict[str, np.ndarray]:
        """Knob vectors (n x 2) as the trajectory's beta_c (torso angle, step length)."""
        return {"beta_c": np.asarray(K, dtype=float).reshape(-1, 2)}

    def in_domain(self, k) -> bool:
        (t_lo, t_hi), (s_lo, s_hi) = self.torso_bounds, self.step_bounds
        return bool(t_lo <= k[0] <= t_hi and s_lo <= k[1] <= s_hi)

    def valid(self, k) -> bool:
        return self.in_domain(k) and Gait(self.beta(k), library=self.library).margins().valid


class FamilyKnobs:
    """k = (pace, torso offset, step offset) on a gait family."""

    names = FAMILY_KNOBS

    def __init__(self, family: GaitFamily, params: HighLevel):
        self.family, self.p = family, params
        self.library = family.library
        self.M = family.M
        self.scales = np.array([params.pace_scale, *params.knob_scales], dtype=float)
        self.torso_bounds = _covering(params.torso_bounds, family.chart_bounds(3))
        self.step_bounds = _covering(params.step_bounds, family.chart_bounds(0))

    def start(self) -> np.ndarray:
        return self.family.nominal_knobs()

    def evaluate(self, k) -> KnobPoint:
        pt = self.family.point(k)
        return KnobPoint(pt.speed, pt.jac, pt.beta)

    def beta(self, k) -> np.ndarray:
        return self.family.beta(k)[0]

    def physical(self, k) -> dict[str, float]:
        return self.family.physical(k)

    def physical_arrays(self, K: np.ndarray) -> dict[str, np.ndarray]:
        """Knob vectors (n x 3) as beta_c = (torso angle, step length) (n x 2) and pace (n)."""
        K = np.asarray(K, dtype=float).reshape(-1, 3)
        c = self.family.chart_array(K[:, 0])
        return {"beta_c": np.column_stack([c[:, 3] + K[:, 1], c[:, 0] + K[:, 2]]), "pace": K[:, 0]}

    def in_domain(self, k) -> bool:
        lo, hi = self.family.pace_range
        if not lo <= k[0] <= hi:
            return False
        phys = self.family.physical(k)
        (t_lo, t_hi), (s_lo, s_hi) = self.torso_bounds, self.step_bounds
        return bool(t_lo <= phys["torso"] <= t_hi and s_lo <= phys["step_length"] <= s_hi)

    def valid(self, k) -> bool:
        return self.in_domain(k) and Gait(self.beta(k), library=self.library).margins().valid


KnobMap = GaitKnobs | FamilyKnobs


def knob_map(gait: Gait | GaitFamily, params: HighLevel) -> KnobMap:
    return FamilyKnobs(gait, params) if isinstance(gait, GaitFamily) else GaitKnobs(gait, params)


def scenario_knobs(
    gait: Gait | GaitFamily,
    params: HighLevel,
    active,
    *,
    prefix: str = "",
    family_hint: str = "the gait 'family'",
) -> KnobMap:
    """The knob map of a gait for a scenario's active knobs: ScenarioError when the knob
    'pace' is active on a single gait (the pace moves along a gait family). prefix starts the
    message (e.g. the scenario's name), family_hint says how to name a family there."""
    knobs = knob_map(gait, params)
    if "pace" in active and not isinstance(gait, GaitFamily):
        raise ScenarioError(
            f"{prefix}the knob 'pace' needs a gait family, but '{gait.name}' is a single gait; "
            f"use {family_hint} or knobs from ('torso', 'step_length')"
        )
    return knobs
