"""Section 3: the paper-step scenario end to end, the naive SciPy baseline, and a profile.

Where the time of a control tick goes is measured without a profiler's distortion: one run
counts the C calls of every generated function (a thin wrapper around each ctypes function
pointer); the bare C time per call comes from the C harness on inputs captured in that run,
the binding time per call from calling the same function from Python on the same inputs.
calls x C time and calls x binding time, against the wall time of uninstrumented runs, give
the three shares; the rest is Python (integrator loop, hook, high level, critic, logging).
A cProfile run then splits the Python part by function (cProfile slows Python down, so its
shares are of the profiled run).
"""

from __future__ import annotations

import cProfile
import csv
import gc
import io
import pstats
import statistics
import time
from pathlib import Path

import numpy as np

from .common import Row, calibrate, set_ratios, stats_row

SECTION = "closed loop"
PROFILE = "closed loop profile, {what}: where a control tick goes"


def paper_scenario():
    """paper-step as the paper runs it: the `paper` gait (M = 3), the torso knob, and the
    paper's plant (no torque limit; friction recorded, not enforced). The baseline below is
    written for that gait, so both sides of the comparison do the same work."""
    import dataclasses

    from rabbit.scenario import Plant, load_scenario

    sc = load_scenario("paper-step")
    return dataclasses.replace(
        sc, gait="paper", knobs=("torso",), plant=Plant(torque_limit=0.0, contact="report")
    )


SCENARIO = paper_scenario
PLAIN_STEPS = 10  # paper-step walks at 1.0 m/s until step 15: the high level never saturates


def _simulate(out: Path | None, steps: int | None = None) -> tuple[dict, float]:
    from rabbit.simulate import simulate

    t0 = time.perf_counter()
    summary = simulate(SCENARIO(), steps=steps, out=out, figures=False, progress=False)
    return summary, time.perf_counter() - t0


def _speeds(out: Path) -> list[float]:
    with (out / "steps.csv").open() as fh:
        return [float(r["v_actual"]) for r in csv.DictReader(fh)]


def run(ctx) -> list[Row]:
    from .baseline import SolveIvpBaseline

    repeats = 1 if ctx.quick else 3
    n_base = 2 if ctx.quick else 4
    rows: list[Row] = []

    # ------------------------------------------------------------- full scenario, project
    full_wall, full_e2e, rtf, per_sim = [], [], [], []
    summary = {}
    for r in range(repeats):
        summary, e2e = _simulate(ctx.workdir / f"paper-step-{r}")
        full_wall.append(summary["wall_time"])
        full_e2e.append(e2e)
        rtf.append(summary["simulated_time"] / summary["wall_time"])
        per_sim.append(summary["wall_time"] / summary["simulated_time"])
    done = f"{summary['steps_completed']} steps, {summary['simulated_time']:.2f} s simulated"
    if summary["fell"]:
        done += f", FELL: {summary['fall']}"
    ctx.cache["closed_loop_wall"] = statistics.median(full_wall)
    ctx.cache["closed_loop_sim_time"] = summary["simulated_time"]

    # ------------------------------------------------- first n_base steps: project vs SciPy
    baseline = SolveIvpBaseline(ctx.casadi_functions, SCENARIO())
    proj, base, diffs, evals = [], [], [], []
    for r in range(repeats):
        out = ctx.workdir / f"paper-step-{n_base}-{r}"
        for _ in range(3):  # short and cheap: three samples per baseline run
            s, _ = _simulate(out, steps=n_base)
            proj.append(s["wall_time"] / s["simulated_time"])
        b = baseline.run(n_base)
        base.append(b["wall_time"] / b["simulated_time"])
        evals.append(b["rhs_evaluations"] / b["simulated_time"])
        v_proj = _speeds(out)
        diffs.append(max(abs(a - c) for a, c in zip(v_proj, b["speeds"], strict=True)))
    ref = stats_row(
        SECTION,
        f"project, first {n_base} steps: wall per simulated second",
        proj,
        unit="s/s",
        note="reference: RK4 in C at 1 ms, high level in Python",
    )
    base_row = stats_row(
        SECTION,
        f"baseline, first {n_base} steps: solve_ivp RK45 + CasADi VM vector field, "
        "high level in Python: wall per simulated second",
        base,
        unit="s/s",
        note=(
            f"rtol 1e-6, atol 1e-8; {statistics.median(evals):.0f} vector-field calls per "
            f"simulated s; per-step speeds differ from the project's by <= {max(diffs):.1e} m/s"
        ),
    )
    full_row = stats_row(
        SECTION,
        "project, all of paper-step: wall per simulated second",
        per_sim,
        unit="s/s",
        note=done,
    )
    set_ratios([ref, base_row, full_row], ref)
    rows += [
        stats_row(
            SECTION,
            "project, paper-step (all steps, figures off): wall time of the run",
            full_wall,
            note=done,
        ),
        stats_row(
            SECTION,
            "project, paper-step: end to end (simulate(): setup, run, writing results)",
            full_e2e,
            note="includes the reachable-range sweep and steps.csv/trajectory.npz",
        ),
        stats_row(
            SECTION,
            "project, paper-step: real-time factor (simulated s per wall s)",
            rtf,
            unit="x",
        ),
        ref,
        base_row,
        full_row,
    ]
    saturated = summary.get("saturated_steps", "?")
    rows += profile(
        ctx,
        None,
        ctx.cache["closed_loop_wall"],
        f"all of paper-step ({saturated} of {summary['steps_completed']} steps saturated)",
    )
    plain = []
    for _ in range(repeats):
        s, _ = _simulate(None, steps=PLAIN_STEPS)
        plain.append(s["wall_time"])
    rows += profile(
        ctx,
        PLAIN_STEPS,
        statistics.median(plain),
        f"first {PLAIN_STEPS} steps of paper-step (1.0 m/s, no saturation)",
    )
    return rows


# ------------------------------------------------------------------------------ profile


class _CountingCall:
    """Stands in for a ctypes function pointer: counts calls, keeps the first inputs."""

    def __init__(self, fn):
        self.fn = fn
        self.cfun = fn._cfun
        self.calls = 0
        self.first_inputs = None

    def __call__(self, *args):
        self.calls += 1
        if self.first_inputs is None:
            self.first_inputs = self.fn._in_block.copy()
        return self.cfun(*args)


def _split_inputs(fn, block: np.ndarray) -> list[np.ndarray]:
    out, start = [], 0
    for spec in fn.inputs:
        out.append(block[start : start + spec.size].reshape(spec.shape, order="F").copy())
        start += spec.size
    return out


def _count_calls(lib, steps: int | None) -> dict:
    """One instrumented run: calls and captured inputs of every generated function."""
    natives = {n: f for n, f in lib.functions.items() if hasattr(f, "_cfun")}
    wrappers = {n: _CountingCall(f) for n, f in natives.items()}
    for n, w in wrappers.items():
        natives[n]._cfun = w
    try:
        summary, _ = _simulate(None, steps=steps)
    finally:
        for n, w in wrappers.items():
            natives[n]._cfun = w.cfun
    return {n: w for n, w in wrappers.items() if w.calls}, summary


def _python_call(lib, name: str, inputs: list[np.ndarray]):
    """The call the runtime makes: the integrator's fast path for the step, else the binding."""
    fn = lib[name]
    if name.endswith("_step"):
        try:
            from rabbit.hybrid import _FastCall

            fast = _FastCall(fn)
            return lambda: fast(*inputs)
        except ImportError:
            pass
    return lambda: fn(*inputs)


def _unit_cost(ctx, name: str, inputs: list[np.ndarray]) -> dict:
    """C time per call (harness) and binding time per call (Python call - C), paired.

    The harness and the Python call alternate, one repeat each, so that a busy neighbour
    slows both; the binding time is the median of the paired differences.
    """
    call = _python_call(ctx.library, name, inputs)
    _, c_number, _ = ctx.harness.function(ctx.library_path, name, inputs, 1, target=0.02)
    py_number = calibrate(call, 0.02)
    c_samples, py_samples = [], []
    enabled = gc.isenabled()
    for _ in range(ctx.repeats):
        c, _, _ = ctx.harness.function(ctx.library_path, name, inputs, 1, number=c_number)
        c_samples.append(c[0])
        gc.disable()
        try:
            t0 = time.perf_counter()
            for _ in range(py_number):
                call()
            py_samples.append((time.perf_counter() - t0) / py_number)
        finally:
            if enabled:
                gc.enable()
    diffs = [p - c for p, c in zip(py_samples, c_samples, strict=True)]
    return {
        "c_s": statistics.median(c_samples),
        "python_s": statistics.median(py_samples),
        "binding_s": max(statistics.median(diffs), 0.0),
    }


def profile(ctx, steps: int | None, wall: float, what: str) -> list[Row]:
    """Shares of C, binding and Python in a run of `steps` steps (None: all) lasting `wall`."""
    section = PROFILE.format(what=what)
    lib = ctx.library
    counted, summary = _count_calls(lib, steps)
    ticks = round(summary["simulated_time"] / 1e-3)
    per_fn = {}
    unit_costs = ctx.cache.setdefault("unit_costs", {})  # the same per-call costs for both runs
    for name, w in sorted(counted.items(), key=lambda kv: -kv[1].calls):
        if name not in unit_costs:
            unit_costs[name] = _unit_cost(ctx, name, _split_inputs(lib[name], w.first_inputs))
        per_fn[name] = {"calls": w.calls, **unit_costs[name]}

    def group(pred) -> tuple[float, float]:
        sel = [v for k, v in per_fn.items() if pred(k)]
        return sum(v["calls"] * v["c_s"] for v in sel), sum(
            v["calls"] * v["binding_s"] for v in sel
        )

    c_low, b_low = group(lambda k: not k.startswith("rabbit_gait_"))
    c_high, b_high = group(lambda k: k.startswith("rabbit_gait_"))
    python = wall - c_low - c_high - b_low - b_high
    py_parts = _cprofile_parts(steps)

    def share_row(label: str, seconds: float, note: str = "") -> Row:
        share = 100 * seconds / wall
        row = Row(section, label, "s", seconds / ticks, repeats=1, note=f"{share:.0f} % of the run")
        if note:
            row.note += f"; {note}"
        row.extra["share_percent"] = share
        return row

    step = per_fn.get("rabbit_control_m3_step", {})
    rows = [
        Row(
            section,
            "one control tick (1 ms): wall of the run / ticks",
            "s",
            wall / ticks,
            repeats=1,
            note=f"{ticks} ticks; per-function calls and times in results.json",
            extra={"functions": per_fn},
        ),
        share_row(
            "bare C of the low level (RK4 step, impact search, monitor, impact map, u_io)",
            c_low,
            f"step: {step.get('c_s', float('nan')) * 1e6:.1f} us in C per call",
        ),
        share_row("bare C of the high level (rabbit_gait_m3_*: F, margins, ...)", c_high),
        share_row(
            "ctypes binding + numpy copies (all generated calls)",
            b_low + b_high,
            f"step: {step.get('binding_s', float('nan')) * 1e6:.1f} us per call",
        ),
        share_row(
            "Python: integrator loop, hook (critic, high level), logging",
            python,
            "by difference",
        ),
    ]
    total = py_parts.pop("_total")
    for label, seconds in py_parts.items():
        rows.append(
            Row(
                section,
                f"cProfile: {label}",
                "s",
                seconds / ticks,
                repeats=1,
                note=f"{100 * seconds / total:.0f} % of the profiled run (cumulative)",
            )
        )
    return rows


_PROFILED = {
    "HybridSimulator.run (the whole loop)": ("hybrid.py", "run"),
    "HybridSimulator._tick (C step + impact handling)": ("hybrid.py", "_tick"),
    "hook: supervisor's Supervisor.__call__": ("supervisor.py", "__call__"),
    "high level: AdaptiveDeforming.update": ("high_level.py", "update"),
    "high level: validity bisection (AdaptiveDeforming.valid)": ("high_level.py", "valid"),
    "critic: CriticAgent.update": ("high_level.py", "update@critic"),
    "per-step close (Supervisor._close_step)": ("supervisor.py", "_close_step"),
    "samples and step stats (_Recorder.add, _StepStats.add)": ("hybrid.py", "add"),
    "fall checks (HybridSimulator._check)": ("hybrid.py", "_check"),
}


def _cprofile_parts(steps: int | None) -> dict:
    """Cumulative time of the main Python functions in one cProfile'd run."""
    prof = cProfile.Profile()
    prof.enable()
    try:
        _simulate(None, steps=steps)
    finally:
        prof.disable()
    st = pstats.Stats(prof, stream=io.StringIO())
    table = st.stats  # (file, line, name) -> (cc, nc, tt, ct, callers)
    out = {}
    for label, (file, name) in _PROFILED.items():
        want_critic = name == "update@critic"
        fname = "update" if want_critic else name
        ct = 0.0
        for (path, line, func), (_, _, _, cum, _) in table.items():
            if not path.endswith(file) or func != fname:
                continue
            if file == "high_level.py" and fname == "update":
                src = _class_of(path, line)
                if (src == "CriticAgent") != want_critic:
                    continue
            ct += cum
        out[label] = ct
    run_total = out["HybridSimulator.run (the whole loop)"]
    out["_total"] = run_total if run_total > 0 else st.total_tt
    return out


def _class_of(path: str, line: int) -> str:
    """Name of the class whose body holds `line` of `path` (for same-named methods)."""
    try:
        lines = Path(path).read_text().splitlines()
    except OSError:
        return ""
    for text in reversed(lines[: max(line, 1)]):
        if text.startswith("class "):
            return text[6:].split("(")[0].split(":")[0].strip()
    return ""
