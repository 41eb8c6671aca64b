"""Section: one member solve of the gait family optimizer (rabbit.gait.family_members), the
elastic route against the warm-started one, interleaved in one process.

RABBIT's family target; the start member at 1.0 m/s (from `low-torque`, elastic route) is
solved once. Then, per repeat: the next rung of the ladder (1.1 m/s, pulled toward the
1.0 m/s member) by the elastic route (elastic solve from the neighbour, then the hard solve:
the optimizer before the warm starts) and warm-started at the neighbour's primal-dual point
(rabbit.gait.optimize.solve_near); and a smoothing solve (the 1.1 m/s
member again, pulled toward a point 30 % of the way back to its neighbour) by the elastic
route from that reference and warm-started at the member itself. The build of the
warm-start solver (once per process) is timed once. Needs CasADi (the codegen extra).
"""

from __future__ import annotations

import json
import time

import numpy as np

from .common import Row, require, set_ratios, stats_row, time_interleaved

SECTION = "gait family"


def run(ctx) -> list[Row]:
    require("casadi", "pip install '.[codegen]'")
    from rabbit.gait.family_members import FamilyTarget, _Solver
    from rabbit.gait.optimize import (
        GAITS_DIR,
        free_data_vector,
        near_solver,
        solve_at_with_duals,
        solve_near,
    )

    family = FamilyTarget()
    solver = _Solver(family)
    start = np.array(json.loads((GAITS_DIR / "low-torque.json").read_text())["beta"])
    m0, z0 = solver.member(free_data_vector(start), 1.0)
    prob, _ = solver.problem(1.1)
    t0 = time.perf_counter()
    near_solver(prob)
    build = time.perf_counter() - t0
    m1, z1 = solver.member(z0, 1.1, start=(z0, m0.duals))
    ref = z1 + 0.3 * (z0 - z1)
    out: dict[str, np.ndarray] = {}

    def run_elastic(key, z, speed, z_ref):
        out[key] = solve_at_with_duals(prob, z, speed, key, z_ref=z_ref)[0]

    def run_warm(key, z, duals, speed, z_ref):
        found = solve_near(prob, z, duals, speed, z_ref=z_ref)
        if found is None:
            raise RuntimeError(f"{key}: the warm start did not converge")
        out[key] = found[0]

    variants = {
        "ladder rung, elastic route": lambda: run_elastic("le", z0, 1.1, z0),
        "ladder rung, warm-started (SX)": lambda: run_warm("lw", z0, m0.duals, 1.1, z0),
        "smoothing solve, elastic route": lambda: run_elastic("se", ref, m1.speed, ref),
        "smoothing solve, warm-started (SX)": lambda: run_warm(
            "sw", np.array(m1.z), m1.duals, m1.speed, ref
        ),
    }
    repeats = max(2, ctx.repeats // 2)
    timed = time_interleaved(variants, repeats, numbers={k: 1 for k in variants})
    ladder_diff = float(np.abs(out["le"] - out["lw"]).max())
    smooth_diff = float(np.abs(out["se"] - out["sw"]).max())
    rows = [
        stats_row(SECTION, label, samples, number=n, note=_note(label, ladder_diff, smooth_diff))
        for label, (samples, n) in timed.items()
    ]
    set_ratios(rows[:2], rows[0])
    set_ratios(rows[2:], rows[2])
    rows.append(
        Row(
            SECTION,
            "build of the warm-start solver (once per process)",
            "s",
            build,
            repeats=1,
            note="its exact derivatives from per-node SX derivatives (optimize_hessian)",
        )
    )
    return rows


def _note(label: str, ladder_diff: float, smooth_diff: float) -> str:
    if label.startswith("ladder") and "warm" in label:
        return f"reference: the elastic route; max |z - z_elastic| = {ladder_diff:.1e}"
    if label.startswith("smoothing") and "warm" in label:
        return f"reference: the elastic route; max |z - z_elastic| = {smooth_diff:.1e}"
    return "the optimizer before the warm starts"
