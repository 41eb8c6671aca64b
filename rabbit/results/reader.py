"""The files of a run, read back: steps.csv, trajectory.npz and summary.json, checked against
the schema (docs/results.md). `load_run(DIR)` returns a `Run` with numpy arrays; `load(DIR)`
is the public entry point (also as pandas DataFrames). A missing or malformed file raises
ResultFileError naming the file."""

from __future__ import annotations

import csv
import json
import math
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .schema import (
    INTEGER_STEP_COLUMNS,
    OPTIONAL_TRAJECTORY_ARRAYS,
    REQUIRED_STEP_COLUMNS,
    STEPS_FILE,
    SUMMARY_FILE,
    TRAJECTORY_ARRAYS,
    TRAJECTORY_FILE,
)


class ResultFileError(ValueError):
    """A result file of a run is missing or malformed; the message names the file."""


@dataclass
class Run:
    """The loaded result files of one run.

    steps: column name -> array over the rows of steps.csv (`step` etc. as int).
    trajectory: array name -> array at the control rate (trajectory.npz).
    summary: the object of summary.json.
    """

    out_dir: Path
    steps: dict[str, np.ndarray]
    trajectory: dict[str, np.ndarray]
    summary: dict

    @property
    def step_index(self) -> np.ndarray:
        return self.steps["step"]

    @property
    def knobs(self) -> tuple[str, ...]:
        knobs = self.summary.get("knobs")
        if knobs:
            return tuple(knobs)
        c = self.steps.get("step_length_c")
        varies = c is not None and np.nanmax(c) - np.nanmin(c) > 1e-9
        return ("torso", "step_length") if varies else ("torso",)

    @property
    def title(self) -> str:
        parts = [str(self.summary.get("scenario", self.out_dir.name))]
        if "gait" in self.summary:
            parts.append(f"gait {self.summary['gait']}")
        parts.append("knobs: " + ", ".join(self.knobs))
        return " | ".join(parts)


def load_steps(path: Path) -> dict[str, np.ndarray]:
    """Read steps.csv: the required columns `REQUIRED_STEP_COLUMNS`, any others as floats."""
    path = Path(path)
    if not path.is_file():
        raise ResultFileError(f"{path}: missing (expected the per-step table {STEPS_FILE})")
    try:
        with path.open(newline="") as f:
            reader = csv.reader(f)
            header = next(reader, None)
            rows = [row for row in reader if row and any(cell.strip() for cell in row)]
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise ResultFileError(f"{path}: cannot be read as CSV: {exc}") from exc
    if not header:
        raise ResultFileError(f"{path}: empty, expected a header {','.join(REQUIRED_STEP_COLUMNS)}")
    header = [h.strip() for h in header]
    missing = [c for c in REQUIRED_STEP_COLUMNS if c not in header]
    if missing:
        raise ResultFileError(f"{path}: missing column(s) {', '.join(missing)}")
    columns: dict[str, list[float]] = {h: [] for h in header}
    for line, row in enumerate(rows, start=2):
        if len(row) != len(header):
            raise ResultFileError(
                f"{path}: row {line} has {len(row)} fields, the header has {len(header)}"
            )
        for name, cell in zip(header, row):
            columns[name].append(_number(path, line, name, cell))
    out: dict[str, np.ndarray] = {}
    for name, values in columns.items():
        a = np.asarray(values, dtype=float)
        if name in INTEGER_STEP_COLUMNS:
            if not np.all(np.isfinite(a) & (a == np.round(a))):
                raise ResultFileError(f"{path}: column {name} must hold integers")
            a = a.astype(int)
        out[name] = a
    if np.any(np.diff(out["step"]) <= 0):
        raise ResultFileError(f"{path}: column step must be strictly increasing")
    return out


def _number(path: Path, line: int, name: str, cell: str) -> float:
    text = cell.strip()
    if text == "":
        return math.nan
    low = text.lower()
    if low in ("true", "false"):
        return 1.0 if low == "true" else 0.0
    try:
        return float(text)
    except ValueError:
        raise ResultFileError(
            f"{path}: row {line}, column {name}: not a number: {text!r}"
        ) from None


def load_trajectory(path: Path) -> dict[str, np.ndarray]:
    """Read trajectory.npz; check names and shapes (`TRAJECTORY_ARRAYS`, optional ones)."""
    path = Path(path)
    if not path.is_file():
        raise ResultFileError(f"{path}: missing (expected the trajectory {TRAJECTORY_FILE})")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: np.asarray(data[name]) for name in data.files}
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise ResultFileError(f"{path}: cannot be read as a .npz archive: {exc}") from exc
    missing = [name for name in TRAJECTORY_ARRAYS if name not in arrays]
    if missing:
        raise ResultFileError(f"{path}: missing array(s) {', '.join(missing)}")
    t = arrays["t"]
    if t.ndim != 1 or t.size < 2:
        raise ResultFileError(f"{path}: array t must be 1-D with at least 2 samples")
    n = t.size
    spec = {**TRAJECTORY_ARRAYS, **OPTIONAL_TRAJECTORY_ARRAYS}
    out: dict[str, np.ndarray] = {}
    for name, a in arrays.items():
        if name not in spec:
            out[name] = a
            continue
        widths = spec[name]
        expected = f"({n},)" if widths is None else f"({n}, {' or '.join(map(str, widths))})"
        ok = a.shape == (n,) if widths is None else (a.ndim == 2 and a.shape[0] == n)
        ok = ok and (widths is None or a.shape[1] in widths)
        if not ok:
            raise ResultFileError(f"{path}: array {name} has shape {a.shape}, expected {expected}")
        if not np.issubdtype(a.dtype, np.number) and a.dtype != bool:
            raise ResultFileError(f"{path}: array {name} is not numeric (dtype {a.dtype})")
        out[name] = a.astype(int) if name == "step" else a.astype(float)
    if not np.all(np.isfinite(out["t"])) or np.any(np.diff(out["t"]) < 0):
        raise ResultFileError(f"{path}: array t must be finite and non-decreasing")
    if not np.all(np.isfinite(out["q"])):
        raise ResultFileError(f"{path}: array q holds non-finite values")
    if np.any(np.diff(out["step"]) < 0):
        raise ResultFileError(f"{path}: array step must be non-decreasing")
    return out


def load_summary(path: Path) -> dict:
    """Read summary.json (an object); check the keys the figures use."""
    path = Path(path)
    if not path.is_file():
        raise ResultFileError(f"{path}: missing (expected the run summary {SUMMARY_FILE})")
    try:
        summary = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ResultFileError(f"{path}: not valid JSON: {exc}") from exc
    if not isinstance(summary, dict):
        raise ResultFileError(f"{path}: must hold a JSON object, got {type(summary).__name__}")
    knobs = summary.get("knobs")
    if knobs is not None and not (
        isinstance(knobs, list) and knobs and all(isinstance(k, str) for k in knobs)
    ):
        raise ResultFileError(f"{path}: key 'knobs' must be a non-empty list of names")
    dist = summary.get("disturbance")
    if dist is not None:
        if not isinstance(dist, dict):
            raise ResultFileError(f"{path}: key 'disturbance' must be an object or null")
        for key in ("first_step", "n_steps"):
            v = dist.get(key)
            if isinstance(v, bool) or not isinstance(v, int):
                raise ResultFileError(
                    f"{path}: key 'disturbance.{key}' must be an integer, got {v!r}"
                )
    return summary


def load_run(out_dir: Path) -> Run:
    """Read steps.csv, trajectory.npz and summary.json from a run's output directory."""
    out_dir = Path(out_dir)
    if not out_dir.is_dir():
        raise ResultFileError(f"{out_dir}: not a directory (expected a run's output folder)")
    return Run(
        out_dir=out_dir,
        steps=load_steps(out_dir / STEPS_FILE),
        trajectory=load_trajectory(out_dir / TRAJECTORY_FILE),
        summary=load_summary(out_dir / SUMMARY_FILE),
    )


def load(out_dir: Path | str, *, pandas: bool = False):
    """A run's result folder read back (a `Run`): steps (column -> array),
    trajectory (name -> array at the control rate) and summary (summary.json). With
    pandas=True: (steps DataFrame, trajectory DataFrame with vector columns split into
    q1..q5 etc., summary dict), when pandas is installed."""
    run = load_run(Path(out_dir))
    if not pandas:
        return run
    try:
        import pandas as pd
    except ImportError:
        raise ImportError(
            "rabbit.results.load(..., pandas=True) needs pandas: pip install pandas"
        ) from None
    columns = {}
    for name, arr in run.trajectory.items():
        a = np.asarray(arr)
        if a.ndim == 1 and len(a) == len(run.trajectory["t"]):
            columns[name] = a
        elif a.ndim == 2 and len(a) == len(run.trajectory["t"]):
            for j in range(a.shape[1]):
                columns[f"{name}{j + 1}"] = a[:, j]
    return pd.DataFrame(run.steps), pd.DataFrame(columns), run.summary
