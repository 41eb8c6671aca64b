"""Gait family by speed continuation (CasADi + IPOPT, build time): `make gaits`.

Members are optimized gaits (rabbit.gait.optimize, torso and step length free) at a ladder of
speeds, each started from its neighbour and pulled toward it by a proximity term, so that
neighbours are close and the interpolation between them (rabbit.gait.family) stays valid.
Members are optimized with a stance-friction margin below mu: where members sit on the
friction limit, midpoints of their free data break it. After the ladder,
every segment is checked on a dense grid of the speed knob; a segment with an invalid
point gets a member at its middle, until every point is valid or the spacing reaches
`min_spacing`.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from .optimize import (
    GAITS_DIR,
    GaitOptimizationError,
    GaitProblem,
    GaitTarget,
    free_data_vector,
    solve_at,
    verify,
)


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
    delta2_max: float = 0.9  # impact contraction per step up to fine_above ...
    top_delta2_max: float = 0.9  # ... changing linearly to this at `top`
    proximity: float = 5.0
    samples_per_segment: int = 12
    smoothing_sweeps: int = 2
    model: str = "rabbit"  # the robot (built-in name, .toml or .urdf path)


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
        delta2_max=delta2_bound(family, speed),
        model=family.model,
    )


@dataclass
class Member:
    speed: float
    z: list  # free data: q- (5) and interior columns, column-major
    beta: list
    margins: dict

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

    def member(self, z0: np.ndarray, speed: float) -> tuple[Member, np.ndarray]:
        prob, target = self.problem(speed)
        z2 = solve_at(prob, z0, speed, f"family member {speed:.4f} m/s", z_ref=z0)
        beta = np.array(prob.beta_fn(z2))
        margins, failures, _ = verify(beta, target, prob.p)
        if failures:
            raise GaitOptimizationError(
                f"member at {speed:.4f} m/s fails the fine grid: {failures}"
            )
        return Member(float(prob.speed_fn(z2)), z2.tolist(), beta.tolist(), margins), z2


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
) -> list[Member]:
    """Members along `speeds` from z; stops at the first speed with no valid member, after
    one retry at half the distance. ends[end]: why it stopped (or that it reached the end
    of the ladder)."""
    ends = {} if ends is None else ends
    ends[end] = f"reached the ladder's end ({speeds[-1] if speeds else '-'} m/s)"
    members: list[Member] = []
    last = None
    for v in speeds:
        try:
            m, z_new = solver.member(z, v)
        except GaitOptimizationError as exc:
            if last is None:
                log(f"[family]   {exc}; the branch ends")
                ends[end] = str(exc)
                break
            mid = round(0.5 * (last + v), 6)
            try:
                m_mid, z_mid = solver.member(z, mid)
                members.append(m_mid)
                log(f"[family]   member {mid:.4f} m/s (retry)")
                m, z_new = solver.member(z_mid, v)
            except GaitOptimizationError as exc2:
                log(f"[family]   {exc2}; the branch ends")
                ends[end] = str(exc2)
                break
        members.append(m)
        z, last = z_new, v
        s = m.summary()
        log(
            f"[family]   member {m.speed:.4f} m/s: step {s['step_length']:.3f} m, torso "
            f"{s['torso']:.3f} rad, {s['peak_torque']:.0f} N m, friction "
            f"{s['max_friction_ratio']:.3f}"
        )
    return members


def optimize_members(family: FamilyTarget, log=print) -> list[Member]:
    """The ladder: start member, then the upward and downward branches."""
    start = np.array(json.loads((GAITS_DIR / f"{family.start_from}.json").read_text())["beta"])
    solver = _Solver(family)
    log(
        f"[family] model '{family.model}': start from '{family.start_from}' at "
        f"{family.start_speed} m/s"
    )
    m0, z0 = solver.member(free_data_vector(start), family.start_speed)
    ends: dict[str, str] = {}
    up = continue_branch(
        solver, z0, _ladder(family.start_speed, family.top, family), log, ends, "top"
    )
    down = continue_branch(
        solver, z0, _ladder(family.start_speed, family.bottom, family), log, ends, "bottom"
    )
    members = sorted(down + [m0] + up, key=lambda m: m.speed)
    return members, ends


def refine(
    members: list[Member],
    family: FamilyTarget,
    log=print,
    *,
    friction_room: float = 0.03,
    scan=None,
) -> list[Member]:
    """Insert a member at the middle of every segment whose dense scan (`scan(members)` ->
    (pace, valid, friction) arrays) has an invalid point or a stance friction ratio above the
    members' bound + friction_room, until none has or the spacing reaches min_spacing."""
    solver = _Solver(family)
    for _ in range(8):
        pace, valid, friction = scan(members)
        speeds = [m.speed for m in members]
        todo = []
        for i, (a, b) in enumerate(zip(speeds[:-1], speeds[1:])):
            inside = (pace >= a) & (pace <= b)
            bound = member_target(family, b).stance_friction_max + friction_room
            bad = np.any(~valid[inside]) or np.any(friction[inside] > bound)
            if bad and b - a > family.min_spacing + 1e-9:
                todo.append(i)
        if not todo:
            return members
        for i in reversed(todo):
            a, b = members[i], members[i + 1]
            mid = round(0.5 * (a.speed + b.speed), 6)
            m, _ = solver.member(np.array(a.z), mid)
            log(f"[family]   refined: member {mid:.4f} m/s between {a.speed} and {b.speed}")
            members.insert(i + 1, m)
    return members


def smooth(members: list[Member], family: FamilyTarget, log=print, sweeps: int = 1) -> list:
    """Gauss-Seidel sweeps: each inner member re-optimized with its proximity reference at
    the linear interpolation of its neighbours' free data, which removes the zigzags a
    continuation leaves (a zigzag is curvature of beta along the knob, i.e. a d^2 beta /
    dt^2 the low level does not model)."""
    solver = _Solver(family)
    for sweep in range(sweeps):
        for i in range(1, len(members) - 1):
            a, m, b = members[i - 1], members[i], members[i + 1]
            w = (m.speed - a.speed) / (b.speed - a.speed)
            ref = (1 - w) * np.array(a.z) + w * np.array(b.z)
            try:
                new, _ = solver.member(ref, m.speed)
            except GaitOptimizationError as exc:
                log(f"[family]   smoothing kept member {m.speed:.4f} m/s ({exc})")
                continue
            members[i] = new
            log(
                f"[family]   smoothed {m.speed:.4f} m/s (sweep {sweep + 1}): moved "
                f"{np.linalg.norm(np.array(new.z) - np.array(m.z)):.3g}"
            )
    return members


def dense_scan(members: list[Member], family: FamilyTarget):
    """(pace, valid, friction) of the interpolated family (compiled C) at the samples."""
    from . import family as fam

    gf = fam.GaitFamily([asdict(m) for m in members], name=family.name, model=family.model)
    out = gf.scan(family.samples_per_segment)
    return out["pace"], out["valid"], out["friction"]


def build_family(
    family: FamilyTarget = FamilyTarget(), log=print
) -> tuple[list[Member], dict[str, str]]:
    """The ladder of members, then refinement until the dense scan is valid everywhere;
    also why each end of the ladder stopped ({"top": ..., "bottom": ...})."""
    members, ends = optimize_members(family, log)
    members = smooth(members, family, log, sweeps=family.smoothing_sweeps)
    return refine(members, family, log, scan=lambda ms: dense_scan(ms, family)), ends


def write_members(
    members: list[Member], family: FamilyTarget, path: Path, ends: dict | None = None
) -> None:
    from .model_record import model_record

    data = {
        "name": family.name,
        "kind": "family",
        "model": model_record(family.model),
        "M": family.M,
        "nominal_speed": family.start_speed,
        "interpolation": "natural cubic spline of the family chart over the member speeds",
        "target": asdict(family),
        "report": [m.summary() for m in members],
        "ends": ends or {},
        "members": [asdict(m) for m in members],
    }
    path.write_text(json.dumps(data, indent=1) + "\n")


FAMILIES = {"family": FamilyTarget()}
"""Committed gait families by name (rabbit/gaits/NAME.json)."""
