"""What a run or a study will need, estimated from its configuration before it starts.

A simulation keeps one trajectory sample per tick (the C core's rabbit_walk_sample, 456
bytes) in memory until it writes trajectory.npz, in arrays that grow by doubling; a study
keeps one row per trial and each worker walks one trial at a time. `check_run` and
`check_study` refuse, with one line (exit status 2), what would need more than the memory
budget: `--max-memory` (GB; default DEFAULT_MAX_MEMORY_GB, or $RABBIT_MAX_MEMORY). The
time is estimated too (TICK_SECONDS per tick on one core) and said with the long-run line.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from .._cli import InputError
from ..scenario.ranges import MAX_STEPS

DEFAULT_MAX_MEMORY_GB = 8.0
"""The memory budget of one command [GB] unless --max-memory or $RABBIT_MAX_MEMORY."""

MAX_TRIALS = 1_000_000
"""Most trials of one study (--trials)."""

SAMPLE_BYTES = 456
"""Bytes of one trajectory sample (one tick; rabbit.walk's sample dtype)."""

GROWTH = 3.0
"""Peak memory per kept sample, in samples: arrays grow by doubling (old + new while
copying), then the results are written from them."""

BASE_BYTES = 400e6
"""The interpreter, NumPy, the loaded library and the figures' working memory."""

ROW_BYTES = 4096
"""A study's memory per trial: its pending task and its row."""

TICK_SECONDS = 25e-6
"""Wall time of one 1 ms tick of the closed loop on one core (rigid plant, measured ~20-40
us); MuJoCo runs are slower (its own step, 0.1 ms by default)."""

STEP_TIME_BOUND = 1.0
"""[s] An upper bound on one step's duration, for estimates made before a gait is loaded
(the paper's gaits take 0.3-0.6 s)."""


@dataclass(frozen=True)
class Estimate:
    ticks: float
    memory: float  # bytes
    seconds: float  # wall time on one core

    def describe(self) -> str:
        return f"about {_gb(self.memory)} of memory and {_duration(self.seconds)}"


def _gb(n: float) -> str:
    return f"{n / 1e9:.3g} GB"


def _duration(s: float) -> str:
    if s < 120:
        return f"{s:.0f} s"
    if s < 7200:
        return f"{s / 60:.0f} min"
    if s < 2 * 86400:
        return f"{s / 3600:.0f} h"
    return f"{s / 86400:.3g} days"


def max_memory(given: float | None = None) -> float:
    """The memory budget in bytes: `given` [GB], else $RABBIT_MAX_MEMORY [GB], else the
    default."""
    source = "--max-memory"
    if given is None:
        env = os.environ.get("RABBIT_MAX_MEMORY")
        if env is None:
            return DEFAULT_MAX_MEMORY_GB * 1e9
        source = "RABBIT_MAX_MEMORY"
        try:
            given = float(env)
        except ValueError:
            raise InputError(f"{source}={env!r}: not a number of GB; e.g. 8") from None
    if isinstance(given, bool) or not (isinstance(given, (int, float)) and math.isfinite(given)):
        raise InputError(f"{source} must be a number of GB, got {given!r}")
    if not 0.1 <= given <= 1e4:
        raise InputError(f"{source} must be in [0.1, 10000] GB, got {given:g}")
    return float(given) * 1e9


def run_estimate(n_steps: int, step_time: float, dt: float) -> Estimate:
    ticks = n_steps * step_time / dt
    return Estimate(ticks, BASE_BYTES + GROWTH * SAMPLE_BYTES * ticks, ticks * TICK_SECONDS)


def check_steps(n_steps: int, arg: str = "--steps") -> None:
    if n_steps > MAX_STEPS:
        raise InputError(
            f"{arg} {n_steps}: more than {MAX_STEPS} steps in one run; split it (the "
            "memory budget bounds most runs below that, see docs/results.md)"
        )


def check_run(
    n_steps: int, step_time: float, dt: float, budget: float | None = None, what: str = "run"
) -> Estimate:
    """The estimate of a run of n_steps steps of step_time [s] at tick dt [s]; InputError
    when it needs more memory than the budget (bytes; default max_memory())."""
    check_steps(n_steps)
    est = run_estimate(n_steps, step_time, dt)
    budget = max_memory() if budget is None else budget
    if est.memory > budget:
        fits = max(1, int((budget - BASE_BYTES) / (GROWTH * SAMPLE_BYTES) * dt / step_time))
        raise InputError(
            f"this {what} of {n_steps} steps ({est.ticks:.3g} ticks of {dt:g} s) needs "
            f"{est.describe()}, beyond the memory budget of {_gb(budget)}; give at most "
            f"--steps {fits} here, a larger --max-memory, or split the run"
        )
    return est


def check_study(
    trials: int, workers: int, steps: int, budget: float | None = None, dt: float = 1e-3
) -> float:
    """The estimated memory [bytes] of a study; InputError beyond MAX_TRIALS or the budget."""
    if trials > MAX_TRIALS:
        raise InputError(
            f"--trials {trials}: more than {MAX_TRIALS} trials in one study; split it into "
            "studies of other seeds"
        )
    check_steps(steps)
    budget = max_memory() if budget is None else budget
    per_worker = GROWTH * SAMPLE_BYTES * run_estimate(steps, STEP_TIME_BOUND, dt).ticks
    need = BASE_BYTES + trials * ROW_BYTES + max(1, workers) * per_worker
    if need > budget:
        raise InputError(
            f"--trials {trials} with {workers} workers of {steps} steps each needs about "
            f"{_gb(need)} of memory, beyond the memory budget of {_gb(budget)}; give fewer "
            "trials, steps or workers, or a larger --max-memory"
        )
    return need
