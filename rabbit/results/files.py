"""Writing a run's data files into a folder: steps.csv, trajectory.npz (members deflated
where that pays), columns.json (the schema's units) and summary.json (strict JSON)."""

from __future__ import annotations

import csv
import io
import json
import math
import zipfile
import zlib
from pathlib import Path

import numpy as np

from .schema import (
    COLUMNS_FILE,
    STEP_COLUMNS,
    STEP_UNITS,
    STEPS_FILE,
    SUMMARY_FILE,
    TRAJECTORY_FILE,
    TRAJECTORY_UNITS,
)
from .summary import RunResults, summarize


def write_steps_csv(rows: list[dict], path: Path) -> None:
    """steps.csv: one row per step, the columns STEP_COLUMNS (floats written exactly)."""
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=STEP_COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})


def write_columns_json(path: Path) -> None:
    """columns.json: name -> {unit, description} of steps.csv and trajectory.npz."""
    doc = {
        STEPS_FILE: {k: {"unit": u, "description": d} for k, (u, d) in STEP_UNITS.items()},
        TRAJECTORY_FILE: {
            k: {"unit": u, "description": d} for k, (u, d) in TRAJECTORY_UNITS.items()
        },
    }
    path.write_text(json.dumps(doc, indent=2) + "\n")


def write_files(res: RunResults, out: Path, extra: dict | None = None) -> dict:
    """steps.csv, trajectory.npz, summary.json, columns.json into the (existing) folder out;
    returns the summary (with `extra` merged in)."""
    write_steps_csv(res.steps, out / STEPS_FILE)
    names = [k for k in res.trajectory]
    units = [TRAJECTORY_UNITS.get(k, ("", ""))[0] for k in names]
    save_npz(
        out / TRAJECTORY_FILE,
        {
            **res.trajectory,
            "names": np.array(names, dtype=str),
            "units": np.array(units, dtype=str),
        },
    )
    write_columns_json(out / COLUMNS_FILE)
    summary = summarize(res)
    summary.update(extra or {})
    write_json(summary, out / SUMMARY_FILE)
    return summary


def save_npz(path: Path, arrays: dict, level: int = 1, worth: float = 0.9) -> None:
    """An .npz (read by np.load) whose members are deflated (zlib level `level`) where that
    pays: a member whose first 64 KiB do not shrink below `worth` of their size is stored.
    The joint angles, rates and torques of a run barely compress (94-97 %) and were most of
    the writing time; the piecewise-constant columns (step, demand, tau, alpha) shrink to a
    few percent."""
    with zipfile.ZipFile(path, "w", zipfile.ZIP_STORED, allowZip64=True) as zf:
        for name, value in arrays.items():
            buf = io.BytesIO()
            np.lib.format.write_array(buf, np.asanyarray(value), allow_pickle=False)
            data = buf.getvalue()
            probe = data[: 1 << 16]
            packs = len(zlib.compress(probe, level)) < worth * len(probe)
            zf.writestr(
                f"{name}.npy",
                data,
                compress_type=zipfile.ZIP_DEFLATED if packs else zipfile.ZIP_STORED,
                compresslevel=level if packs else None,
            )


def strict_json(doc: dict) -> str:
    """Strict JSON text (no NaN/inf: they become null, listed under `null_values`)."""
    nulls: list[str] = []
    clean = _strict(doc, "", nulls)
    if nulls and isinstance(clean, dict):
        clean["null_values"] = {
            k: "not a finite number (no data: e.g. no step completed)" for k in nulls
        }
    return json.dumps(clean, indent=2, allow_nan=False)


def write_json(doc: dict, path: Path) -> None:
    """Strict JSON (no NaN/inf: they become null, listed under `null_values` with the reason)."""
    path.write_text(strict_json(doc) + "\n")


def _strict(o, where: str, nulls: list):
    if isinstance(o, dict):
        return {k: _strict(v, f"{where}.{k}" if where else str(k), nulls) for k, v in o.items()}
    if isinstance(o, (list, tuple)):
        return [_strict(v, f"{where}[{i}]", nulls) for i, v in enumerate(o)]
    if isinstance(o, np.ndarray):
        return _strict(o.tolist(), where, nulls)
    if isinstance(o, (np.floating, np.integer, np.bool_)):
        o = o.item()
    if isinstance(o, float) and not math.isfinite(o):
        nulls.append(where)
        return None
    return o
