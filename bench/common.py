"""Timing helpers, result rows and the C harness shared by the benchmark sections.

Every timing is a list of repeats; a row reports their median, min and max. Variants that are
compared with each other are measured interleaved (repeat r of every variant before repeat
r + 1 of any), so that a noisy neighbour on a shared machine hits them all alike, and their
ratios come from the same run.
"""

from __future__ import annotations

import gc
import json
import os
import shutil
import statistics
import subprocess
import tempfile
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

BENCH_DIR = Path(__file__).resolve().parent
REPO_ROOT = BENCH_DIR.parent
GENERATED = REPO_ROOT / "generated"
HARNESS_SOURCE = BENCH_DIR / "c" / "fd_bench.c"


class MissingDependency(RuntimeError):
    """A required tool or package is not available; the message says how to get it."""


def require(module: str, hint: str):
    """Import a required module or fail with a clear message."""
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError as exc:
        raise MissingDependency(f"the benchmarks need {module!r} ({hint}): {exc}") from exc


def optional(module: str):
    import importlib

    try:
        return importlib.import_module(module)
    except ImportError:
        return None


@dataclass
class Row:
    """One line of the results: a statistic over repeats, in SI units (seconds, bytes, ...)."""

    section: str
    label: str
    unit: str  # "s" (per call / per state / per simulated second / total), "B", "-", ...
    median: float | None
    min: float | None = None
    max: float | None = None
    repeats: int = 0
    number: int = 0  # calls per repeat
    ratio: float | None = None  # median / median of `ratio_to` (same run)
    ratio_to: str | None = None
    note: str = ""
    extra: dict = field(default_factory=dict)

    def as_dict(self) -> dict:
        return asdict(self)


def stats_row(section: str, label: str, samples: list[float], unit: str = "s", **kw) -> Row:
    if not samples:
        return Row(section, label, unit, None, note=kw.pop("note", "n/a"), **kw)
    return Row(
        section,
        label,
        unit,
        statistics.median(samples),
        min(samples),
        max(samples),
        repeats=len(samples),
        **kw,
    )


def na_row(section: str, label: str, why: str, unit: str = "s") -> Row:
    return Row(section, label, unit, None, note=f"n/a: {why}")


def set_ratios(rows: list[Row], reference: Row) -> None:
    """ratio = median / reference median for every row with a value (same unit)."""
    for r in rows:
        if r.median is not None and reference.median:
            r.ratio = r.median / reference.median
            r.ratio_to = reference.label


def calibrate(fn: Callable[[], object], target: float) -> int:
    """Calls per repeat so that one repeat takes about `target` seconds (at least 1)."""
    number = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(number):
            fn()
        dt = time.perf_counter() - t0
        if dt >= 0.02 or number >= 10**7:
            break
        number *= 10
    return max(1, int(number * target / max(dt, 1e-9)))


def time_interleaved(
    variants: dict[str, Callable[[], object]],
    repeats: int,
    target: float = 0.1,
    numbers: dict[str, int] | None = None,
) -> dict[str, tuple[list[float], int]]:
    """Seconds per call of each variant, `repeats` samples each, taken round-robin."""
    numbers = dict(numbers or {})
    for name, fn in variants.items():
        fn()  # warm up (first-call costs, lazy initialisation)
        numbers.setdefault(name, calibrate(fn, target))
    samples: dict[str, list[float]] = {name: [] for name in variants}
    enabled = gc.isenabled()
    gc.disable()
    try:
        for _ in range(repeats):
            for name, fn in variants.items():
                n = numbers[name]
                t0 = time.perf_counter()
                for _ in range(n):
                    fn()
                samples[name].append((time.perf_counter() - t0) / n)
    finally:
        if enabled:
            gc.enable()
    return {name: (samples[name], numbers[name]) for name in variants}


def time_once(fn: Callable[[], object]) -> tuple[float, object]:
    t0 = time.perf_counter()
    out = fn()
    return time.perf_counter() - t0, out


# ---------------------------------------------------------------------------- C harness


class Harness:
    """bench/c/fd_bench.c compiled with -O2 against generated/rabbit_model.c."""

    def __init__(self, workdir: Path):
        cc = os.environ.get("RABBIT_CC") or os.environ.get("CC") or "gcc"
        compiler = shutil.which(cc) or shutil.which("cc")
        if compiler is None:
            raise MissingDependency("the C harness needs a C compiler (gcc; or set RABBIT_CC)")
        self.compiler = compiler
        self.exe = workdir / "fd_bench"
        cmd = [
            compiler,
            "-O2",
            "-std=c99",
            f"-I{GENERATED}",
            str(HARNESS_SOURCE),
            str(GENERATED / "rabbit_model.c"),
            "-o",
            str(self.exe),
            "-lm",
            "-ldl",
        ]
        proc = subprocess.run(cmd, capture_output=True, text=True)
        if proc.returncode != 0:
            raise RuntimeError(f"compiling the C harness failed:\n{' '.join(cmd)}\n{proc.stderr}")

    def _run(self, args: list[str], values: np.ndarray) -> dict:
        text = " ".join(repr(float(v)) for v in np.ravel(values))
        proc = subprocess.run(
            [str(self.exe), *args], input=text, capture_output=True, text=True, timeout=300
        )
        if proc.returncode != 0:
            raise RuntimeError(f"fd_bench {' '.join(args)} failed: {proc.stderr.strip()}")
        return json.loads(proc.stdout)

    @staticmethod
    def _number(pilot_ns: float, target: float) -> int:
        return max(1, int(target / max(pilot_ns * 1e-9, 1e-10)))

    def forward_dynamics(self, state: np.ndarray, repeats: int, target: float = 0.1):
        """(seconds per call per repeat, number, ddq) on one state (q, dq, u, tau_dist)."""
        pilot = self._run(["fd", "1", "1000"], state)["ns_per_call"][0]
        n = self._number(pilot, target)
        out = self._run(["fd", str(repeats), str(n)], state)
        return [t * 1e-9 for t in out["ns_per_call"]], n, np.array(out["outputs"][0])

    def forward_dynamics_batch(self, states: np.ndarray, repeats: int):
        """(seconds per state per repeat, ddq of the first and the last state)."""
        out = self._run(["fd-batch", str(repeats), str(len(states))], states)
        return [t * 1e-9 for t in out["ns_per_call"]], [np.array(o) for o in out["outputs"]]

    def function(
        self,
        library: Path,
        name: str,
        inputs: list,
        repeats: int,
        target: float = 0.1,
        number: int | None = None,
    ) -> tuple[list[float], int, np.ndarray]:
        """Any generated function of `library` (dlopen): seconds per call, number, output 0."""
        flat = np.concatenate([np.ravel(np.asarray(a, dtype=float), order="F") for a in inputs])
        n = number
        if n is None:
            pilot = self._run(["lib", str(library), name, "1", "100"], flat)["ns_per_call"][0]
            n = self._number(pilot, target)
        out = self._run(["lib", str(library), name, str(repeats), str(n)], flat)
        return [t * 1e-9 for t in out["ns_per_call"]], n, np.array(out["outputs"][0])


def temporary_dir() -> tempfile.TemporaryDirectory:
    return tempfile.TemporaryDirectory(prefix="rabbit-bench-")
