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

import contextlib
import json
import threading
from dataclasses import asdict
from pathlib import Path

import numpy as np

from .family_members import (
    FamilyTarget,
    Member,
    _ladder,
    _Solver,
    continue_branch,
    delta2_bound,
    member_target,
    robust_start,
)
from .optimize import GAITS_DIR, GaitOptimizationError, free_data_vector, near_solver

__all__ = [
    "FAMILIES",
    "FamilyTarget",
    "Member",
    "backward",
    "build_family",
    "continue_branch",
    "delta2_bound",
    "member_target",
    "refine",
    "smooth",
    "write_members",
]


_WORKER_SOLVERS: dict[FamilyTarget, _Solver] = {}
"""A worker process's member NLPs, built on its first job and kept for the next ones."""


def _worker_solver(family: FamilyTarget) -> _Solver:
    if family not in _WORKER_SOLVERS:
        _WORKER_SOLVERS[family] = _Solver(family)
    return _WORKER_SOLVERS[family]


def _warm_job(family: FamilyTarget) -> None:
    """Build a worker's member NLPs and warm-start solvers (rabbit.gait.optimize.solve_near)
    while the main process solves the start member."""
    solver = _worker_solver(family)
    for speed in sorted({family.start_speed, family.bottom, family.top}):
        near_solver(solver.problem(speed)[0])


def _branch_job(family: FamilyTarget, z0: np.ndarray, speeds: list[float], end: str, duals=None):
    """One branch of the ladder in a worker process: (members, why it stopped)."""
    ends: dict[str, str] = {}

    def log(line: str) -> None:
        print(line.replace("[family]", f"[family {end}]", 1), flush=True)

    members = continue_branch(_worker_solver(family), z0, speeds, log, ends, end, duals)
    return members, ends[end]


def _member_job(family: FamilyTarget, ref: np.ndarray, speed: float, solver=None, start=None):
    """(member at `speed` pulled toward `ref`, None) or (None, why not), started from
    start = (z, duals) if given (else from ref); in a worker process unless `solver` is
    given. A pure function of its arguments."""
    try:
        return (solver or _worker_solver(family)).member(ref, speed, start=start)[0], None
    except GaitOptimizationError as exc:
        return None, str(exc)


@contextlib.contextmanager
def _pool(workers: int, family: FamilyTarget):
    """Two worker processes (spawned: no CasADi state is forked), or None for one. Both
    start at once and build their solvers (_warm_job) while the main process works."""
    if workers < 2:
        yield None
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    ctx = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(max_workers=2, mp_context=ctx) as pool:
        for _ in range(2):  # each submit to a busy pool starts a process
            pool.submit(_warm_job, family)
        yield pool


def _branches(family, solver, z0, log, pool, duals=None) -> tuple[list, dict[str, str]]:
    """The upward and downward branches from z0: side by side on the pool when there is
    one (each branch is the same sequence of solves either way: the same result)."""
    ladders = {
        "top": _ladder(family.start_speed, family.top, family),
        "bottom": _ladder(family.start_speed, family.bottom, family),
    }
    if pool is None:
        ends: dict[str, str] = {}
        found = [continue_branch(solver, z0, ladders[e], log, ends, e, duals) for e in ladders]
        return [m for ms in found for m in ms], ends
    jobs = {e: pool.submit(_branch_job, family, z0, ladders[e], e, duals) for e in ladders}
    results = {e: job.result() for e, job in jobs.items()}
    return [m for e in ladders for m in results[e][0]], {e: results[e][1] for e in ladders}


def backward(members: list[Member], family: FamilyTarget, log=print, solver=None) -> list:
    """The ladder's members re-solved from the top down, each warm-started at the member
    above it and pulled toward it (_Solver.member_near), as far down as that succeeds.

    Where the upward ladder's warm start fails, the elastic route may land on another
    branch of optima (rabbit-uniform at 1.55 m/s: 0.52 away in z, where neighbouring rungs
    are 0.12-0.17 apart): the branch below it folds a little above, and the family bends
    from one branch to the other within a segment or two (|d beta / d pace| 3.5 against
    <= 1.3 elsewhere), a shape change the closed loop crosses in a few hundredths of a
    second and the low level cannot follow (the stance foot lifts). From the top down the
    members follow the branch that reaches the top, continuously; below the point where
    that branch ends (the warm start fails), the members of the ladder are kept."""
    solver = solver or _Solver(family)
    members = list(members)
    above = members[-1]
    for i in range(len(members) - 2, -1, -1):
        m = members[i]
        new = solver.member_near(np.array(above.z), m.speed, (above.z, above.duals))
        if new is None:
            log(f"[family]   from the top down: no member at {m.speed:.4f} m/s on that branch")
            break
        moved = np.linalg.norm(np.array(new.z) - np.array(m.z))
        log(f"[family]   from the top down: member {m.speed:.4f} m/s moved {moved:.3g}")
        members[i] = above = new
    return members


def _backward_job(members: list[Member], family: FamilyTarget) -> list[Member]:
    return backward(members, family, lambda line: print(line, flush=True), _worker_solver(family))


def optimize_members(
    family: FamilyTarget, log=print, solver: _Solver | None = None, pool=None
) -> tuple[list[Member], dict[str, str]]:
    """The ladder: start member, then the upward and downward branches (in parallel on
    `pool`, a two-process executor, when given), then the members re-solved from the top
    down (`backward`); also why each branch stopped."""
    start = np.array(json.loads((GAITS_DIR / f"{family.start_from}.json").read_text())["beta"])
    solver = solver or _Solver(family)
    log(
        f"[family] model '{family.model}': start from '{family.start_from}' at "
        f"{family.start_speed} m/s"
    )
    z_start = free_data_vector(start)
    if family.robust_torque > 0:  # the box by continuation (family_members.robust_start)
        z_start = robust_start(family, z_start, log)
    m0, z0 = solver.member(z_start, family.start_speed)
    branch_members, ends = _branches(family, solver, z0, log, pool, m0.duals)
    members = sorted([m0, *branch_members], key=lambda m: m.speed)
    if pool is None:
        return backward(members, family, log, solver), ends
    return pool.submit(_backward_job, members, family).result(), ends


def refine(
    members: list[Member],
    family: FamilyTarget,
    log=print,
    *,
    friction_room: float = 0.03,
    scan=None,
    solver: _Solver | None = None,
) -> list[Member]:
    """Insert a member at the middle of every segment whose dense scan (`scan(members)` ->
    (pace, valid, friction) arrays; under a torque box, valid includes its margin) has an
    invalid point or a stance friction ratio above the
    members' bound + friction_room, until none has or the spacing reaches min_spacing."""
    solver = solver or _Solver(family)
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
            m, _ = solver.member(np.array(a.z), mid, start=(a.z, a.duals))
            log(f"[family]   refined: member {mid:.4f} m/s between {a.speed} and {b.speed}")
            members.insert(i + 1, m)
    return members


def smooth(
    members: list[Member],
    family: FamilyTarget,
    log=print,
    sweeps: int = 1,
    solver: _Solver | None = None,
    pool=None,
) -> list:
    """Red-black sweeps: each inner member re-optimized with its proximity reference at
    the linear interpolation of its neighbours' free data, which removes the zigzags a
    continuation leaves (a zigzag is curvature of beta along the knob, i.e. a d^2 beta /
    dt^2 the low level does not model). The odd members first (their neighbours held),
    then the even ones: the members of one colour are independent, so they run side by
    side on `pool` when given, with the same result as one by one."""
    solver = solver or _Solver(family)
    for sweep in range(sweeps):
        for first in (1, 2):
            todo = list(range(first, len(members) - 1, 2))
            refs = []
            for i in todo:
                a, m, b = members[i - 1], members[i], members[i + 1]
                w = (m.speed - a.speed) / (b.speed - a.speed)
                refs.append((1 - w) * np.array(a.z) + w * np.array(b.z))
            speeds = [members[i].speed for i in todo]
            # each member starts at its own solution (the same NLP, another reference)
            starts = [(members[i].z, members[i].duals) for i in todo]
            if pool is None:
                results = [
                    _member_job(family, r, v, solver, s) for r, v, s in zip(refs, speeds, starts)
                ]
            else:
                n = len(todo)
                results = list(
                    pool.map(_member_job, [family] * n, refs, speeds, [None] * n, starts)
                )
            for i, (new, error) in zip(todo, results):
                m = members[i]
                if new is None:
                    log(f"[family]   smoothing kept member {m.speed:.4f} m/s ({error})")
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

    gf = fam.GaitFamily([m.record() for m in members], name=family.name, model=family.model)
    out = gf.scan(family.samples_per_segment)
    valid = out["valid"]
    if family.robust_torque > 0:  # the torque box holds between the members too
        from .robust_torque import robust_margins

        t = member_target(family, family.start_speed)
        box = (t.robust_torque, t.robust_torque_sign, t.robust_torque_window)
        limits = {"mu": t.mu, "min_normal_force": t.min_normal_force}
        held = [robust_margins(gf.gait([p, 0.0, 0.0]), *box, **limits) for p in out["pace"]]
        valid = valid & np.array([h["valid"] for h in held])
    return out["pace"], valid, out["friction"]


def _prebuild(model: str) -> None:
    """Load (generate and compile once) the model's library; an error is left for the
    dense scan to raise."""
    from .._library import load_library

    try:
        load_library(model)
    except Exception:  # noqa: BLE001 - reported by the dense scan
        pass


def build_family(
    family: FamilyTarget | None = None, log=print, workers: int = 2
) -> tuple[list[Member], dict[str, str]]:
    """The ladder of members, then refinement until the dense scan is valid everywhere;
    also why each end of the ladder stopped ({"top": ..., "bottom": ...}). One set of
    NLPs and solvers serves every stage (each is built once); workers >= 2 runs the two
    branches of the ladder, and the members of one colour of a smoothing sweep, side by
    side in two processes (the same family as with workers = 1)."""
    family = family or FamilyTarget()
    # the dense scan needs the model's compiled C: generate it (a new model: tens of
    # seconds, mostly the C compiler) while the ladder runs in the workers
    prebuild = threading.Thread(target=_prebuild, args=(family.model,), daemon=True)
    prebuild.start()
    solver = _Solver(family)
    with _pool(workers, family) as pool:
        members, ends = optimize_members(family, log, solver, pool)
        members = smooth(
            members, family, log, sweeps=family.smoothing_sweeps, solver=solver, pool=pool
        )
    prebuild.join()
    scan = lambda ms: dense_scan(ms, family)  # noqa: E731
    return refine(members, family, log, scan=scan, solver=solver), ends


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
        "members": [m.record() for m in members],
    }
    path.write_text(json.dumps(data, indent=1) + "\n")


FAMILIES = {"family": FamilyTarget()}
"""Committed gait families by name (rabbit/gaits/NAME.json)."""
