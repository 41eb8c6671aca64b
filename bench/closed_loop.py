"""Section 3: paper-step end to end in the C core, the naive SciPy baseline, and a tick profile.

The closed loop runs in the C core (core/rabbit_walk_*.c): Python hands it the whole run
and gets the samples back. The profile counts the generated calls of a run (the C core keeps
the counts, rabbit_walk_calls), times each function alone in the C harness on representative
inputs, and splits the run's wall time into those functions, the core's own bookkeeping and
Python (setup, the reachable-range march, result arrays) by difference.
"""

from __future__ import annotations

import csv
import dataclasses
import statistics
import time
from pathlib import Path

import numpy as np

from .common import Row, set_ratios, stats_row

SECTION = "closed loop"
PROFILE = "closed loop profile: where a control tick goes (paper-step, gait family)"
LONG_STEPS = 1000


def paper_scenario():
    """paper-step as the paper runs it: the `paper` gait (M = 3), the torso knob, and the
    paper's plant (no torque limit; friction recorded, not enforced). The SciPy baseline is
    written for that gait, so both sides of the comparison walk the same robot."""
    from rabbit.scenario import Plant, load_scenario

    sc = load_scenario("paper-step")
    return dataclasses.replace(
        sc, gait="paper", knobs=("torso",), plant=Plant(torque_limit=0.0, contact="report")
    )


def default_scenario():
    from rabbit.scenario import load_scenario

    return load_scenario("paper-step")


def _simulate(scenario, out: Path | None, steps: int | None = None) -> tuple[dict, float]:
    from rabbit.simulate import simulate

    t0 = time.perf_counter()
    summary = simulate(scenario, steps=steps, out=out, figures=False, progress=False)
    return summary, time.perf_counter() - t0


def _speeds(out: Path) -> list[float]:
    with (out / "steps.csv").open() as fh:
        return [float(r["v_actual"]) for r in csv.DictReader(fh)]


def _done(summary: dict) -> str:
    text = f"{summary['steps_completed']} steps, {summary['simulated_time']:.2f} s simulated"
    if summary["fell"]:
        text += f", FELL: {summary['fall']}"
    return text


def run(ctx) -> list[Row]:
    from .baseline import SolveIvpBaseline

    repeats = 1 if ctx.quick else 3
    n_base = 2 if ctx.quick else 4
    rows: list[Row] = []

    # ----------------------------------------- the default paper-step (family), end to end
    e2e, rtf, wall = [], [], []
    summary = {}
    for r in range(repeats):
        summary, t = _simulate(default_scenario(), ctx.workdir / f"paper-step-{r}")
        e2e.append(t)
        wall.append(summary["wall_time"])
        rtf.append(summary["simulated_time"] / t)
    done = _done(summary)
    ctx.cache["closed_loop_summary"] = summary
    rows += [
        stats_row(
            SECTION,
            "paper-step (default: gait family, 150 N m, strict friction): end to end, "
            "results written, figures off",
            e2e,
            note=f"{done}; {summary.get('saturated_steps', '?')} steps saturated",
        ),
        stats_row(
            SECTION,
            "paper-step: real-time factor end to end (simulated s per wall s)",
            rtf,
            unit="x",
            note="target >= 100x on this 2-core machine",
        ),
        stats_row(SECTION, "paper-step: the C core's run alone (Walker.run)", wall),
    ]

    # ------------------------------------------------------------ 1,000 steps, no files
    if not ctx.quick:
        long_summary, t = _simulate(default_scenario(), None, steps=LONG_STEPS)
        rows.append(
            stats_row(
                SECTION,
                f"{LONG_STEPS} simulated steps of paper-step (no files): wall",
                [t],
                note=f"{_done(long_summary)}; target <= 10 s",
            )
        )

    # --------------------------------- paper gait, first n_base steps: project vs SciPy
    baseline = SolveIvpBaseline(ctx.casadi_functions, paper_scenario())
    proj, proj_e2e, base, diffs, evals = [], [], [], [], []
    for r in range(repeats):
        out = ctx.workdir / f"paper-gait-{n_base}-{r}"
        for _ in range(3):
            s, t = _simulate(paper_scenario(), out, steps=n_base)
            proj.append(s["wall_time"] / s["simulated_time"])
            proj_e2e.append(t / s["simulated_time"])
        b = baseline.run(n_base)
        base.append(b["wall_time"] / b["simulated_time"])
        evals.append(b["rhs_evaluations"] / b["simulated_time"])
        diffs.append(max(abs(a - c) for a, c in zip(_speeds(out), b["speeds"], strict=True)))
    ref = stats_row(
        SECTION,
        f"project, paper gait, first {n_base} steps: wall of the run per simulated second",
        proj,
        unit="s/s",
        note=(
            "reference: the C core (RK4 at 1 ms, high level and critic in C), the run as the "
            "baseline's is timed (no setup, no files); end to end with setup and files "
            f"{statistics.median(proj_e2e) * 1e3:.1f} ms/s"
        ),
    )
    base_row = stats_row(
        SECTION,
        f"baseline, first {n_base} steps: solve_ivp RK45 + CasADi VM vector field, "
        "eq. 30 in Python: wall per simulated second",
        base,
        unit="s/s",
        note=(
            f"rtol 1e-6, atol 1e-8; {statistics.median(evals):.0f} vector-field calls per "
            f"simulated s; per-step speeds differ from the project's by <= {max(diffs):.1e} m/s"
        ),
    )
    set_ratios([ref, base_row], ref)
    rows += [ref, base_row]
    rows += profile(ctx, summary)
    return rows


# ------------------------------------------------------------------------------ profile


def _inputs(library) -> dict:
    """Representative inputs of every function the C core calls (family at 1.0 m/s)."""
    from rabbit.gait import Limits, load_gait
    from rabbit.sim.low_level import LowLevel
    from rabbit.sim.options import PAPER_GAINS, HybridOptions
    from rabbit.sim.orbit_start import post_impact_orbit_state

    fam = load_gait("family")
    M = fam.M
    beta = fam.beta([1.0, 0.0, 0.0])[0]
    zero = np.zeros_like(beta)
    q, dq = post_impact_orbit_state(library, beta)
    x = LowLevel(M, HybridOptions(), library=library).initial_state(q, dq, beta)
    gains, tau, opts = PAPER_GAINS.as_vector(), np.zeros(4), np.array([0.1, 150.0])
    c, dc = fam.chart(1.0)
    pre, gp = f"rabbit_control_m{M}", f"rabbit_gait_m{M}"
    return {
        "step": (
            f"{pre}_step",
            [x, beta, zero, gains, tau, opts, np.array([1e-3]), np.ones(1), np.zeros(4)],
        ),
        "u_io": (f"{pre}_u_io", [q, dq, beta, zero, gains]),
        "monitor": (f"{pre}_monitor", [x, beta, zero, gains, tau, opts]),
        "hzd": (f"{gp}_hzd", [beta]),
        "speed": (f"{gp}_speed", [beta]),
        "margins": (f"{gp}_margins", [beta, Limits().as_array()]),
        "family": (f"{gp}_family", [c, dc, np.zeros(2), fam.knees]),
        "family_beta": (f"{gp}_family_beta", [c, np.zeros(2), fam.knees]),
        "impact_map": ("rabbit_impact_map", [q, dq]),
        "mass_matrix": ("rabbit_mass_matrix", [q]),
    }


def profile(ctx, summary: dict) -> list[Row]:
    """Shares of each generated function, the core's bookkeeping and Python in paper-step."""
    core = summary.get("c_core")
    if not core:
        return []
    ticks, calls = core["ticks"], core["calls"]
    e2e = statistics.median(
        [_simulate(default_scenario(), None)[1] for _ in range(1 if ctx.quick else 3)]
    )
    inputs = _inputs(ctx.library)
    rows = [
        Row(
            PROFILE,
            "one control tick (1 ms): end-to-end wall / ticks",
            "s",
            e2e / ticks,
            repeats=1,
            note=f"{ticks} ticks, {summary['simulated_time']:.1f} s simulated",
        )
    ]
    c_total = 0.0
    for name, n in sorted(calls.items(), key=lambda kv: -kv[1]):
        if not n or name not in inputs:
            continue
        fn, args = inputs[name]
        per_call, _, _ = ctx.harness.function(ctx.library_path, fn, args, ctx.repeats, 0.02)
        us = statistics.median(per_call) * 1e6
        seconds = n * statistics.median(per_call)
        c_total += seconds
        rows.append(
            Row(
                PROFILE,
                f"{fn}: {n / ticks:.3g} calls per tick x {us:.2f} us",
                "s",
                seconds / ticks,
                repeats=1,
                note=f"{100 * seconds / e2e:.0f} % of the run",
                extra={"calls": n, "share_percent": 100 * seconds / e2e},
            )
        )
    rest = e2e - c_total
    rows.append(
        Row(
            PROFILE,
            "the rest: the core's own C (high level, critic, Brent, checks), Python setup "
            "(reachable range, family load), result arrays and files",
            "s",
            rest / ticks,
            repeats=1,
            note=f"{100 * rest / e2e:.0f} % of the run (by difference)",
        )
    )
    return rows
