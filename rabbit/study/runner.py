"""run_study: a study's trials on a pool or a Dask cluster, written atomically into a folder.

The folder's files are staged in a temporary folder beside it and replace it only when all
are written (rabbit.results.stage / commit); a study stopped by Ctrl-C or an error writes
the completed trials, with `partial` (the reason) in summary.json, to DIR.partial/ and
leaves an earlier DIR as it was.
"""

from __future__ import annotations

import dataclasses
import math
import os
import sys
import time
from pathlib import Path
from typing import Any

from .. import _signals
from .._cli import InputError, one_line, out_dir
from ..results import commit, commit_partial, discard, stage, write_json
from ..sim import budget
from . import report
from .executors import Dask, Pool
from .kinds import KIND_MODULES, Kind, get_kind, kind_names

FILES = ("trials.csv", "summary.json", "survival.png", "speed_error.png")

SURVIVAL = "survived = walked every step of the trial without a fall (any fall cause)"


def resolve(
    kind: str,
    steps: int | None = None,
    params: Any = None,
    *,
    model: str | None = None,
    gait: str | None = None,
    plant: str | None = None,
) -> tuple[Kind, Any]:
    """The kind and its parameters (defaults; `steps`, `model` (the controller's robot),
    `gait` and `plant` (the plant engine, for a kind that has one) overriding), checked."""
    if kind not in KIND_MODULES:
        raise InputError(f"unknown study kind {kind!r}; the kinds are {', '.join(kind_names())}")
    k = get_kind(kind)
    p = params if params is not None else k.defaults
    if steps is not None:
        if isinstance(steps, bool) or not isinstance(steps, int) or steps < 1:
            raise InputError(f"--steps must be a positive integer, got {steps!r}")
        p = dataclasses.replace(p, steps=steps)
    if model is not None:
        from rabbit_codegen.model_files import load_model_file

        load_model_file(model)  # a bad file: one error line before any trial
        p = dataclasses.replace(p, model=str(model))
    if gait is not None:
        p = dataclasses.replace(p, gait=str(gait))
    if plant is not None:
        if not any(f.name == "plant" for f in dataclasses.fields(p)):
            raise InputError(f"--plant: the {kind} study has no choice of plant")
        p = dataclasses.replace(p, plant=str(plant))
    if k.check is not None:
        try:
            k.check(p)
        except ValueError as exc:
            raise InputError(str(exc)) from None
    return k, p


def summarize(kind: Kind, params: Any, rows: list[dict], seed: int, trials: int) -> dict:
    """summary.json of the (completed) rows, without timing and executor."""
    doc: dict = {
        "kind": kind.name,
        "description": kind.description,
        "params": dataclasses.asdict(params),
        "seed": seed,
        "trials": trials,
        "trials_completed": len(rows),
        "x_label": kind.x_label,
        "x_unit": kind.x_unit,
        "survival_definition": SURVIVAL,
        "ci_method": "Wilson score interval, 95 % (z = 1.96)",
        "seeding": "trial i draws from numpy default_rng(SeedSequence(seed, spawn_key=(i,)))"
        "; its 64-bit seed is the `seed` column of trials.csv",
    }
    if kind.series is None:
        doc.update(report.survival_block(rows))
    else:
        doc["series_column"] = kind.series
        doc["series"] = {
            name: report.survival_block(rs)
            for name, rs in report._series_of(rows, kind.series).items()
        }
    if kind.extra is not None:
        doc.update(kind.extra(rows, params))
    return doc


def run_study(
    kind: str,
    trials: int,
    out: str | Path,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    seed: int = 0,
    steps: int | None = None,
    params: Any = None,
    model: str | None = None,
    gait: str | None = None,
    plant: str | None = None,
    progress: bool = True,
    figures: bool = True,
    command: list[str] | None = None,
    max_memory: float | None = None,
) -> dict:
    """Run `trials` trials of study `kind` and write DIR = `out` (trials.csv, summary.json,
    survival.png, speed_error.png); return the summary.

    workers: size of the local process pool (default os.cpu_count()); scheduler: the
    address of a Dask distributed scheduler (tcp://HOST:PORT) to run on instead (not both).
    seed: the study's seed (trial i's random numbers come from (seed, i) alone). steps:
    steps walked per trial (the kind's default otherwise); params: the kind's parameter
    dataclass (its defaults otherwise); model, gait: the controller's robot (a built-in
    name, a .toml or a .urdf path) and its gait or family, and plant (the plant engine,
    "rigid" or "mujoco", for a kind with a `plant` parameter), overriding params. Ctrl-C
    (KeyboardInterrupt, re-raised) or an error leaves an earlier DIR untouched and writes
    the completed trials to DIR.partial/.
    max_memory [GB]: the memory budget checked first (rabbit.sim.budget.check_study).
    """
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise InputError(f"--trials must be a positive integer, got {trials!r}")
    if workers is not None and scheduler is not None:
        raise InputError("--workers and --scheduler exclude each other; give one of them")
    if workers is not None and (isinstance(workers, bool) or workers < 1):
        raise InputError(f"--workers must be >= 1, got {workers!r}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise InputError(f"--seed must be an integer >= 0, got {seed!r}")
    k, p = resolve(kind, steps, params, model=model, gait=gait, plant=plant)
    budget.check_study(
        trials, workers or os.cpu_count() or 1, p.steps, budget.max_memory(max_memory)
    )
    out = out_dir(out, replaced=True)
    module = KIND_MODULES[kind]
    setup = time.perf_counter()
    if scheduler is None and k.warm is not None:
        # build and load here first: a stale or broken library is one clean error, and
        # the workers find the library built instead of compiling it side by side
        k.warm(p)
    executor = Dask(scheduler) if scheduler is not None else Pool(workers)
    setup = time.perf_counter() - setup
    say = (lambda m: print(m, file=sys.stderr, flush=True)) if progress else (lambda m: None)
    rows: dict[int, dict] = {}
    bar = report.Progress(trials, enabled=progress)
    try:
        described = executor.describe()
        say(
            f"rabbit.study: {k.name}: {trials} trials, seed {seed}, {p.steps} steps each, on "
            f"{described['type']} ({described['workers']} workers)"
        )
        if described["workers"] == 0:
            say(f"rabbit.study: the scheduler has no workers yet: waiting for them ({scheduler})")
        start = time.perf_counter()
        failure: BaseException | None = None
        try:
            for row in executor.rows(module, p, seed, list(range(trials))):
                rows[int(row["trial"])] = row
                bar.update(row)
        except BaseException as exc:  # Ctrl-C or a failure: keep what is done
            failure = exc
        wall = time.perf_counter() - start
        bar.close()
    finally:
        if isinstance(executor, Dask):
            executor.close()
    done = [rows[i] for i in sorted(rows)]
    summary = summarize(k, p, done, seed, trials)
    summary.update(
        wall_time=wall,
        setup_time=setup,
        timing=(
            "wall_time: from submitting the trials to the last row (worker start-up "
            "included); setup_time: loading the library here and reaching the executor"
        ),
        trials_per_second=len(done) / wall if wall > 0 else math.nan,
        workers=described["workers"],
        executor=described,
        command=list(command) if command is not None else list(sys.argv),
        files=list(FILES if figures else FILES[:2]),
    )
    if failure is not None:
        interrupted = isinstance(failure, KeyboardInterrupt)
        why = _signals.reason() if interrupted else one_line(failure)
        summary["partial"] = f"stopped after {len(done)} of {trials} trials: {why}"
        dst = _write(k, done, summary, out, figures=False, partial=True)
        print(
            f"rabbit.study: {summary['partial']}; the completed trials are in {dst}/ ({out} "
            "is left as it was)",
            file=sys.stderr,
            flush=True,
        )
        if interrupted:
            failure.rabbit_reported = True  # type: ignore[attr-defined]
        raise failure
    _write(k, done, summary, out, figures=figures, partial=False)
    return summary


def _write(kind: Kind, rows: list[dict], summary: dict, out: Path, *, figures, partial) -> Path:
    """trials.csv, summary.json and (figures) the figures staged, then committed to `out` or
    (partial, or when the figures fail: the data are kept) to out.partial/."""
    tmp = stage(out)
    try:
        report.write_trials_csv(rows, kind.columns, tmp / "trials.csv")
        write_json(summary, tmp / "summary.json")
    except BaseException:
        discard(tmp)
        raise
    if figures and rows and not partial:
        try:
            report.figures(rows, kind, tmp)
        except BaseException as exc:
            why = _signals.reason() if isinstance(exc, KeyboardInterrupt) else one_line(exc)
            summary["partial"] = f"the figures failed: {why}"
            write_json(summary, tmp / "summary.json")
            dst = commit_partial(tmp, out)
            print(
                f"rabbit.study: the figures failed ({why}): the data are in {dst}/ ({out} is "
                "left as it was)",
                file=sys.stderr,
            )
            raise
    if partial:
        return commit_partial(tmp, out)
    commit(tmp, out)
    return out
