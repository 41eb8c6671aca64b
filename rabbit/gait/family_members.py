"""The building blocks of a gait family (rabbit.gait.family_optimize): its target, the
member NLPs and a branch of the speed ladder."""

from __future__ import annotations

from dataclasses import dataclass, field, fields, replace

import numpy as np

from .optimize import (
    GaitOptimizationError,
    GaitProblem,
    GaitTarget,
    solve_at_with_duals,
    solve_near,
    verify,
)
from .robust_torque import check_option


@dataclass(frozen=True)
class FamilyTarget:
    """The ladder of a gait family: speeds from `start_speed` up to `top` and down to `bottom`
    in steps of `spacing` (finer above `fine_above`), starting from a committed gait."""

    name: str = "family"
    M: int = 5
    start_from: str = "low-torque"
    start_speed: float = 1.0
    bottom: float = 0.4
    top: float = 1.8
    spacing: float = 0.1
    fine_spacing: float = 0.05
    fine_above: float = 1.4
    min_spacing: float = 0.0125
    torso_range: tuple[float, float] = (1.4, 2.0)
    torque_limit: float = 135.0
    stance_friction_max: float = 0.6
    top_friction_max: float = 0.6  # stance friction bound of members above fine_above
    robust_speed: float = 0.2  # contact limits hold from 0.8 to 1.2 x the orbit speed
    robust_torque: float = 0.0  # contact for u + d, d in a box (GaitTarget), 0 = off [N m]
    robust_torque_sign: str = "both"
    robust_torque_window: tuple[float, float] = (0.0, 1.0)
    delta2_max: float = 0.9  # impact contraction per step up to fine_above ...
    top_delta2_max: float = 0.9  # ... changing linearly to this at `top`
    proximity: float = 5.0
    samples_per_segment: int = 12
    smoothing_sweeps: int = 2
    model: str = "rabbit"  # the robot (built-in name, .toml or .urdf path)

    def __post_init__(self) -> None:
        check_option(self.robust_torque, self.robust_torque_sign, self.robust_torque_window)
        window = tuple(float(w) for w in self.robust_torque_window)
        object.__setattr__(self, "robust_torque_window", window)  # hashable, from JSON too


def delta2_bound(family: FamilyTarget, speed: float) -> float:
    """delta^2 <= this at `speed`: the walked speed follows F with delta^2 per step, so a
    small delta^2 is a fast gait change (a lag of T / -ln(delta^2)); the top of the range
    needs a larger one."""
    if speed <= family.fine_above:
        return family.delta2_max
    w = min((speed - family.fine_above) / (family.top - family.fine_above), 1.0)
    return round(family.delta2_max + w * (family.top_delta2_max - family.delta2_max), 6)


def member_target(family: FamilyTarget, speed: float) -> GaitTarget:
    fine = speed > family.fine_above + 1e-9
    return GaitTarget(
        family.name,
        M=family.M,
        speed=speed,
        torso=None,
        torso_range=family.torso_range,
        step_length=None,
        torque_limit=family.torque_limit,
        stance_friction_max=family.top_friction_max if fine else family.stance_friction_max,
        proximity=family.proximity,
        robust_speed=family.robust_speed,
        robust_torque=family.robust_torque,
        robust_torque_sign=family.robust_torque_sign,
        robust_torque_window=tuple(family.robust_torque_window),
        delta2_max=delta2_bound(family, speed),
        model=family.model,
    )


@dataclass
class Member:
    speed: float
    z: list  # free data: q- (5) and interior columns, column-major
    beta: list
    margins: dict
    # the multipliers (lam_g, lam_x) of the member's solution: the warm start of its
    # neighbours' solves; not part of the family file
    duals: tuple | None = field(default=None, repr=False, compare=False)

    def record(self) -> dict:
        """The member as the family file holds it (speed, z, beta, margins)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "duals"}

    def summary(self) -> dict:
        m = self.margins
        return {
            "speed": self.speed,
            "step_length": m["step_length"],
            "step_time": m["step_time"],
            "torso": self.beta[1][-1],
            "peak_torque": m["peak_torque"],
            "max_friction_ratio": m["max_friction_ratio"],
            "min_normal_force": m["min_normal_force"],
            "delta2": m["delta2"],
        }


class _Solver:
    """One GaitProblem per friction bound (the bound is part of the NLP)."""

    def __init__(self, family: FamilyTarget):
        self.family = family
        self._problems: dict[float, GaitProblem] = {}

    def problem(self, speed: float) -> tuple[GaitProblem, GaitTarget]:
        target = member_target(self.family, speed)
        key = (target.stance_friction_max, target.delta2_max)
        if key not in self._problems:
            self._problems[key] = GaitProblem(target)
        return self._problems[key], replace(target, speed=speed)

    def member(
        self, z0: np.ndarray, speed: float, *, start: tuple | None = None
    ) -> tuple[Member, np.ndarray]:
        """The member at `speed` pulled toward z0. start = (z, duals), a neighbour's
        primal-dual point: first a warm-started hard solve from it (rabbit.gait.optimize.
        solve_near); where that fails or its optimum fails the fine grid, the elastic
        route from z0 (solve_at) decides, as without a start."""
        prob, target = self.problem(speed)
        if start is not None and start[1] is not None:
            m = self.member_near(z0, speed, start)
            if m is not None:
                return m, np.array(m.z)
        what = f"family member {speed:.4f} m/s"
        z2, duals = solve_at_with_duals(prob, z0, speed, what, z_ref=z0)
        m, failures = _checked(prob, target, z2, duals)
        if m is None:
            raise GaitOptimizationError(
                f"member at {speed:.4f} m/s fails the fine grid: {failures}"
            )
        return m, z2

    def member_near(self, z0: np.ndarray, speed: float, start: tuple) -> Member | None:
        """The member at `speed` pulled toward z0 by the warm-started hard solve from
        start = (z, duals) alone: a member on the branch of solutions through start, or
        None where that solve fails or its optimum fails the fine grid."""
        prob, target = self.problem(speed)
        found = solve_near(prob, np.asarray(start[0]), start[1], speed, z_ref=z0)
        return None if found is None else _checked(prob, target, *found)[0]


def _checked(prob: GaitProblem, target: GaitTarget, z: np.ndarray, duals) -> tuple:
    """(the member of solution z, []), or (None, the failures of the 65-node check)."""
    beta = np.array(prob.beta_fn(z))
    margins, failures, _ = verify(beta, target, prob.p)
    if failures:
        return None, failures
    return Member(float(prob.speed_fn(z)), z.tolist(), beta.tolist(), margins, duals), []


def _ladder(start: float, end: float, family: FamilyTarget) -> list[float]:
    out, v = [], start
    sign = 1.0 if end > start else -1.0
    while True:
        step = (
            family.fine_spacing
            if v + sign * 1e-9 > family.fine_above and sign > 0
            else (family.spacing)
        )
        v = round(v + sign * step, 6)
        if sign * (v - end) > 1e-9:
            break
        out.append(v)
    return out


def continue_branch(
    solver: _Solver,
    z: np.ndarray,
    speeds: list[float],
    log,
    ends: dict | None = None,
    end: str = "",
    duals: tuple | None = None,
) -> list[Member]:
    """Members along `speeds` from z; stops at the first speed with no valid member, after
    one retry at half the distance. ends[end]: why it stopped (or that it reached the end
    of the ladder). duals: the multipliers of the solution z (each member is then first
    warm-started at its predecessor's primal-dual point, _Solver.member)."""
    ends = {} if ends is None else ends
    ends[end] = f"reached the ladder's end ({speeds[-1] if speeds else '-'} m/s)"
    members: list[Member] = []
    last = None
    for v in speeds:
        try:
            m, z_new = solver.member(z, v, start=(z, duals))
        except GaitOptimizationError as exc:
            if last is None:
                log(f"[family]   {exc}; the branch ends")
                ends[end] = str(exc)
                break
            mid = round(0.5 * (last + v), 6)
            try:
                m_mid, z_mid = solver.member(z, mid, start=(z, duals))
                members.append(m_mid)
                log(f"[family]   member {mid:.4f} m/s (retry)")
                m, z_new = solver.member(z_mid, v, start=(z_mid, m_mid.duals))
            except GaitOptimizationError as exc2:
                log(f"[family]   {exc2}; the branch ends")
                ends[end] = str(exc2)
                break
        members.append(m)
        z, last, duals = z_new, v, m.duals
        s = m.summary()
        log(
            f"[family]   member {m.speed:.4f} m/s: step {s['step_length']:.3f} m, torso "
            f"{s['torso']:.3f} rad, {s['peak_torque']:.0f} N m, friction "
            f"{s['max_friction_ratio']:.3f}, delta2 {s['delta2']:.3f}; valid on the 65-node check"
        )
    return members


ROBUST_STAGE = 10.0
"""Largest box increase [N m] of one stage of the start member's continuation in the box."""


def robust_start(family: FamilyTarget, z: np.ndarray, log) -> np.ndarray:
    """The start point of the ladder under a torque box: the start member re-optimized at
    box sizes rising in stages of at most ROBUST_STAGE N m, each from the previous one
    (straight to a large box, the elastic solve from the unrobust start ends elsewhere)."""
    stages = int(np.ceil(family.robust_torque / ROBUST_STAGE))
    for k in range(1, stages):
        d = round(family.robust_torque * k / stages, 6)
        try:
            _, z = _Solver(replace(family, robust_torque=d)).member(z, family.start_speed)
        except GaitOptimizationError as exc:
            raise GaitOptimizationError(f"{exc} (under a {d:g} N m torque box)") from None
        log(f"[family]   start member under a {d:g} N m box")
    return z
