"""python -m rabbit.simulate: a scenario of the paper (or a user file) in closed loop.

    python -m rabbit.simulate --scenario paper-step --out out/step [--steps N] [--gait NAME]

The whole closed loop runs in the C core (core/rabbit_walk_*.c, driven by rabbit.walk):
the low level (FLBS, impacts, plant checks), the high level (adaptive deforming, eq. 28-30)
every `high_level.update_period` seconds (default 10 ms) and the critic (eq. 31-32) every
tick. Python keeps the scenario, the reachable range, the results and the figures.
`--export-c FILE` also writes the run's configuration for the C example (examples/walker.c),
which prints the same steps. Writes
DIR/steps.csv, DIR/trajectory.npz, DIR/summary.json, DIR/columns.json, the figures and an
animation, atomically: an interrupted (Ctrl-C: exit status 130) or failed run leaves an
earlier DIR as it was and writes what it computed to DIR.partial/ (docs/results.md). A bad
argument or file: exit status 2 and one line on stderr (--debug: the traceback).
"""

from __future__ import annotations

import argparse
import numbers
import sys
import time
from collections.abc import Callable
from pathlib import Path

from . import _signals, run_record, walk_config
from ._cli import InputError, Parser, check_animation_steps, one_line, out_dir, refuse_inside
from ._cli import run as run_cli
from ._library import load_library
from .gait import Gait, load_gait
from .knobs import scenario_knobs
from .reachable import reachable_range
from .results import (
    RunResults,
    commit,
    commit_partial,
    format_summary,
    partial_dir,
    staged_files,
    summarize,
    write_all,  # noqa: F401 (public through rabbit.simulate)
    write_json,
)
from .scenario import Scenario, ScenarioError, load_scenario, run_notes, run_warnings, with_engine
from .sim import budget
from .sim.progress import RunWatch
from .walk import HL_EXTERNAL, Core, Hook, Walker

START_GAP = 0.05
"""A demand this far (relative) from the start gait's speed at step 0 gets a note."""

LONG_RUN = 500
"""Runs of more steps than this say their expected length at the start."""


def simulate(
    scenario: str | Path | Scenario = "paper-step",
    *,
    gait: str | None = None,
    steps: int | None = None,
    out: str | Path | None = None,
    progress: bool = True,
    figures: bool = True,
    animation: bool = True,
    animation_steps: tuple[int, int] | None = None,
    command: list[str] | None = None,
    high_level: Hook | None = None,
    export_c: str | Path | None = None,
    plant: str | None = None,
    mujoco_timestep: float | None = None,
    model: str | Path | None = None,
    max_memory: float | None = None,
) -> dict:
    """Run a scenario; write its files into `out` (if given); return the summary dict.

    The closed loop runs in the C core (rabbit.walk). `high_level`: a research hook that
    replaces the C high level and critic (the slow path): called every
    `high_level.update_period` with (Tick, Command), it sets beta, dbeta and tau_dist for
    the next period. `export_c`: also write the run's configuration for the C example
    (examples/walker.c), which then prints the same steps. `plant`: the plant engine
    ("rigid" or "mujoco", rabbit.mujoco.plant), overriding the scenario's plant.engine;
    `mujoco_timestep` [s]: MuJoCo's step (default rabbit.mujoco.mjcf.TIMESTEP, 0.1 ms).
    `model`: the robot the controller is designed for (a built-in name, a .toml or a .urdf
    path), overriding the scenario's top-level `model`; its gait must have been optimized
    for it (a gait file records its model's hash). `[plant] model` stays the plant's own.
    `max_memory` [GB]: the memory budget checked before the run starts (rabbit.sim.budget;
    default $RABBIT_MAX_MEMORY or 8 GB): a run estimated to need more is refused.

    `out` is written atomically (docs/results.md): the files go into a temporary folder
    beside it, which replaces `out` when the run is complete. A run that fails or is
    interrupted (KeyboardInterrupt, re-raised) leaves an earlier `out` as it was and writes
    what it computed to `out.partial/`, its summary.json saying why (`partial`).
    Warnings (unreachable demand, a disturbance cut off by `steps`) go to stderr also with
    progress=False.
    """
    sc = _scenario(scenario, plant, high_level)
    n_steps = _checked_steps(steps if steps is not None else sc.steps)
    budget.check_steps(n_steps)
    memory_budget = budget.max_memory(max_memory)
    if out is not None:
        out = out_dir(out, replaced=True)
        refuse_inside(export_c, out, "--export-c")
    if figures and animation:
        check_animation_steps(animation_steps, n_steps)
    say, warn = _reporters(progress)
    g, knobs = _gait_and_knobs(sc, gait, model)
    notes = _scenario_notes(sc, n_steps, warn)
    walker, reachable = _walker(sc, g, knobs, n_steps, high_level, export_c, say)
    notes += _start_notes(sc, g, knobs, walker, n_steps, memory_budget, out)
    provenance = run_record.provenance(sc, g, gait or sc.gait, command)
    tty = sys.stderr.isatty()
    watch = RunWatch(sc, reachable, n_steps, progress, tty, warn)
    run, wall = _walk(sc, g, walker, n_steps, high_level, mujoco_timestep, watch, notes)
    provenance["c_core"] = {"ticks": walker.state()["ticks"], "calls": walker.calls()}
    if sc.plant.engine == "mujoco":
        from .mujoco.plant_output import mujoco_provenance

        provenance["mujoco"] = mujoco_provenance(run)
    if progress and tty:
        print(file=sys.stderr)
    res = run_record.results(sc, g, knobs, run, reachable, wall, notes)
    _report_end(run, out, n_steps, res, provenance)
    if out is None:
        summary = summarize(res)
        summary.update(provenance)
        return summary
    return _write(res, out, provenance, say, figures, animation, animation_steps)


def _scenario(scenario: str | Path | Scenario, plant: str | None, high_level) -> Scenario:
    """The scenario, on the plant engine `plant` when given (a hook needs the rigid one)."""
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    if plant is not None:
        sc = with_engine(sc, plant)
    if sc.plant.engine == "mujoco" and high_level is not None:
        raise InputError("a research hook (high_level) needs the rigid plant engine")
    return sc


def _checked_steps(n_steps) -> int:
    """The number of steps to walk: an integer >= 1."""
    if isinstance(n_steps, bool) or not isinstance(n_steps, numbers.Integral):
        raise InputError(f"--steps must be an integer, got {n_steps!r}")
    n_steps = int(n_steps)
    if n_steps < 1:
        raise ScenarioError(f"--steps must be >= 1, got {n_steps}; give a positive number")
    return n_steps


def _reporters(progress: bool) -> tuple[Callable[[str], None], Callable[[str], None]]:
    """(say, warn): progress lines (only with progress) and warnings (always), on stderr."""
    say = (lambda m: print(m, file=sys.stderr, flush=True)) if progress else (lambda m: None)

    def warn(m: str) -> None:
        lead = "\n" if m.startswith("\n") and progress and sys.stderr.isatty() else ""
        print(f"{lead}rabbit: warning: {m.strip()}", file=sys.stderr, flush=True)

    return say, warn


def _gait_and_knobs(sc: Scenario, gait: str | None, model) -> tuple:
    """The gait (or gait family) of the run and its knob map."""
    g = load_gait(gait or sc.gait, model=model or sc.model)
    knobs = scenario_knobs(
        g, sc.high_level, sc.knobs, prefix=f"scenario {sc.name}: ", family_hint="--gait family"
    )
    return g, knobs


def _scenario_notes(sc: Scenario, n_steps: int, warn) -> list[str]:
    """The run's first notes: the scenario's warnings (also printed) and notes."""
    notes: list[str] = []
    for w in run_warnings(sc, n_steps):
        warn(w)
        notes.append(w)
    return notes + run_notes(sc, n_steps)


def _walker(sc: Scenario, g, knobs, n_steps, high_level, export_c, say) -> tuple[Walker, dict]:
    """The run's C core (configuration, also exported with export_c, and plant model) and
    the reachable speeds."""
    options = walk_config.hybrid_options(sc)
    core = Core.of(g.library)
    reachable = reachable_range(knobs, sc.knobs, sc.high_level)
    say(
        f"rabbit: scenario {sc.name} on gait '{g.name}' (M = {g.M}), knobs "
        f"{'+'.join(sc.knobs)}, {n_steps} steps; reachable {reachable['speed_min']:.3f}-"
        f"{reachable['speed_max']:.3f} m/s"
    )
    cfg = walk_config.scenario(core, sc, knobs, options, reachable)
    if high_level is not None:  # the C core starts on the orbit of beta_nom
        cfg["high_level"] = HL_EXTERNAL
        cfg["beta_nom"] = knobs.beta(knobs.start())
    if export_c is not None:
        walk_config.write_export(cfg, sc, g, n_steps, export_c)
    walker = Walker(g.library, cfg)
    if sc.plant.model:
        plant_library = load_library(sc.plant.model)
        say(
            f"rabbit: the plant is model '{plant_library.params.name}' "
            f"({plant_library.params.source}); the controller keeps '{g.library.params.name}'"
        )
        walker.set_plant(plant_library)
    return walker, reachable


def _start_notes(sc, g, knobs, walker, n_steps, memory_budget, out) -> list[str]:
    """The memory budget checked for the run (rabbit.sim.budget), a note when the demand
    starts away from the start gait's speed, and the expected length of a long run."""
    notes = []
    start_gait = Gait(knobs.beta(knobs.start()), library=g.library).hzd()
    estimate = budget.check_run(n_steps, start_gait["step_time"], sc.low_level.dt, memory_budget)
    v_start, v_demand = float(walker.knobs(knobs.start())[1]), float(sc.demand.value(0.0))
    if abs(v_demand - v_start) > START_GAP * v_start:
        notes.append(
            f"the demand starts at {v_demand:.3f} m/s while the robot starts on its start gait "
            f"at {v_start:.3f} m/s: the first steps close that gap"
        )
    if n_steps > LONG_RUN:
        step_time = start_gait["step_time"]
        print(
            f"rabbit: a long run: {n_steps} steps, about {n_steps * step_time:.0f} s of simulated "
            f"time ({step_time:.3f} s per step); it can take minutes ({estimate.describe()}): "
            "Ctrl-C stops it and keeps what is done in "
            f"{partial_dir(out) if out is not None else 'nothing (no out)'}",
            file=sys.stderr,
            flush=True,
        )
    return notes


def _walk(sc: Scenario, g, walker, n_steps, high_level, mujoco_timestep, watch, notes):
    """Walk n_steps on the scenario's plant engine: (the run's output, its wall time [s]);
    the MuJoCo engine's notes go to `notes`."""
    start = time.perf_counter()
    if sc.plant.engine == "mujoco":
        from .mujoco.mjcf import TIMESTEP
        from .mujoco.plant import run_mujoco
        from .mujoco.plant_output import mujoco_notes

        run = run_mujoco(
            walker,
            load_library(sc.plant.model).params if sc.plant.model else g.library.params,
            n_steps,
            friction=sc.plant.friction,
            torque_limit=sc.plant.saturation,
            contact=sc.plant.contact,
            max_slip=sc.plant.max_slip,
            timestep=TIMESTEP if mujoco_timestep is None else mujoco_timestep,
            on_step=watch,
        )
        notes += mujoco_notes(run)
    else:
        run = walker.run(n_steps, hook=high_level, on_step=watch)
    return run, time.perf_counter() - start


def _report_end(run, out: Path | None, n_steps: int, res: RunResults, provenance: dict) -> None:
    """An interrupted run: its partial results written (with out) and KeyboardInterrupt
    raised; a fall: one line on stderr."""
    if run.interrupted:
        if out is None:
            raise KeyboardInterrupt
        reason = f"{_signals.reason()} after {len(run.steps)} of {n_steps} steps"
        tmp, _ = staged_files(res, out, {**provenance, "partial": reason})
        dst = commit_partial(tmp, out)
        print(
            f"rabbit: {_signals.reason().split(' (')[0]} after {len(run.steps)} of {n_steps} "
            f"steps: partial results in {dst}/ ({out} is left as it was)",
            file=sys.stderr,
            flush=True,
        )
        exc = KeyboardInterrupt()
        exc.rabbit_reported = True
        raise exc
    if run.fall is not None:
        f = run.fall
        print(
            f"rabbit: the robot fell at t = {f.time:.3f} s in step {f.step}: {f.cause} "
            f"({f.detail}); results up to the fall are written",
            file=sys.stderr,
        )


def _write(res: RunResults, out: Path, provenance, say, figures, animation, steps) -> dict:
    """The run's files and figures staged beside `out`, then renamed to it; the summary.
    Failed figures: the data go to out.partial/ and the error is re-raised."""
    tmp, summary = staged_files(res, out, provenance)
    try:
        if figures:
            _figures(tmp, say, animation, steps)
    except BaseException as exc:
        why = _signals.reason() if isinstance(exc, KeyboardInterrupt) else one_line(exc)
        summary["partial"] = f"the figures failed: {why}"
        write_json(summary, tmp / "summary.json")
        dst = commit_partial(tmp, out)
        print(
            f"rabbit: the figures failed ({why}): the data are in {dst}/ ({out} is left as it was)",
            file=sys.stderr,
        )
        raise
    commit(tmp, out)
    return summary


def _figures(out: Path, say, animation: bool, steps: tuple[int, int] | None = None) -> None:
    try:
        from . import viz
    except ImportError as exc:  # pragma: no cover - viz ships with the package
        say(f"rabbit: figures skipped ({exc})")
        return
    paths = viz.plot_all(out)
    if animation:
        paths.append(viz.animate(out, steps=steps))
    say("rabbit: figures: " + ", ".join(Path(p).name for p in paths))


def main(argv: list[str] | None = None) -> int:
    parser = Parser(
        prog="python -m rabbit.simulate",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--scenario", default="paper-step", help="built-in name or TOML path")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("--steps", type=int, default=None, help="override the number of steps")
    parser.add_argument("--gait", default=None, help="nominal gait (paper, low-torque, path)")
    parser.add_argument(
        "--model",
        default=None,
        metavar="NAME|PATH",
        help="the controller's robot: built-in name, .toml or .urdf (default: the scenario's)",
    )
    parser.add_argument("--no-figures", action="store_true")
    parser.add_argument("--no-animation", action="store_true")
    parser.add_argument(
        "--animate-steps",
        type=int,
        nargs=2,
        metavar=("FIRST", "LAST"),
        default=None,
        help="step range of animation.gif (default: 6 steps around the first demand change)",
    )
    parser.add_argument(
        "--export-c",
        type=Path,
        default=None,
        metavar="FILE",
        help="also write the run's configuration for the C example (examples/walker.c)",
    )
    parser.add_argument(
        "--plant",
        default=None,
        metavar="ENGINE",
        help="plant engine: rigid or mujoco (default: the scenario's plant.engine)",
    )
    parser.add_argument(
        "--mujoco-timestep",
        type=float,
        default=None,
        metavar="S",
        help="MuJoCo's step [s] with --plant mujoco (default 1e-4; a divisor of the 1 ms tick)",
    )
    parser.add_argument(
        "--max-memory",
        type=float,
        default=None,
        metavar="GB",
        help="memory budget checked before the run (default $RABBIT_MAX_MEMORY or 8)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress (warnings still)")
    parser.add_argument("--debug", action="store_true", help="tracebacks for errors")
    args = parser.parse_args(argv)

    def body() -> int:
        summary = simulate(
            args.scenario,
            gait=args.gait,
            steps=args.steps,
            out=args.out,
            progress=not args.quiet,
            figures=not args.no_figures,
            animation=not args.no_animation,
            animation_steps=tuple(args.animate_steps) if args.animate_steps else None,
            command=["python", "-m", "rabbit.simulate", *(sys.argv[1:] if argv is None else argv)],
            export_c=args.export_c,
            plant=args.plant,
            mujoco_timestep=args.mujoco_timestep,
            model=args.model,
            max_memory=args.max_memory,
        )
        print(format_summary(summary))
        print(f"results in {args.out}/ (steps.csv, trajectory.npz, summary.json, figures)")
        return 1 if summary["fell"] else 0

    return run_cli(body, args.debug)


if __name__ == "__main__":
    sys.exit(main())
