"""Results of a closed-loop run: steps.csv, trajectory.npz, summary.json, columns.json and
the summary table (docs/results.md).

A run's folder is written atomically: `stage(out)` makes a temporary folder beside it, the
files (and figures) go there, and `commit(stage, out)` replaces `out` only then; a run that
fails or is interrupted leaves an earlier `out` untouched and its files in `out.partial/`
(`commit_partial`), with `partial` (the reason) in its summary.json.
"""

from __future__ import annotations

import csv
import json
import math
import os
import shutil
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

STEP_COLUMNS = (
    "step",
    "t_start",
    "t_impact",
    "step_length",
    "v_actual",
    "v_desired",
    "v_recommended",
    "pace",
    "torso",
    "step_length_c",
    "psi",
    "alpha1",
    "alpha2",
    "peak_abs_u",
    "min_normal_force",
    "max_friction_ratio",
    "saturated",
    "disturbed",
    "slip_ticks",
    "impact_slip",
)
REQUIRED_STEP_COLUMNS = (
    "step",
    "t_start",
    "t_impact",
    "step_length",
    "v_actual",
    "v_desired",
    "v_recommended",
    "torso",
    "psi",
    "alpha1",
    "alpha2",
)
"""The columns a reader (rabbit.run_files) requires; the others of STEP_COLUMNS are optional
(runs written by older versions lack some)."""
STEP_UNITS = {
    "step": ("-", "step index, 0-based"),
    "t_start": ("s", "time of the step's start (the previous impact)"),
    "t_impact": ("s", "time of the step's impact"),
    "step_length": ("m", "walked step length (swing foot x at the impact)"),
    "v_actual": ("m/s", "walked average speed of the step, step_length / duration"),
    "v_desired": ("m/s", "demanded speed of the step"),
    "v_recommended": ("m/s", "speed F of the gait the high level recommends at the step's end"),
    "pace": ("m/s", "pace knob (gait family); empty/nan on a single gait"),
    "torso": ("rad", "torso angle at impact of the commanded gait (beta_c[0])"),
    "step_length_c": ("m", "step length of the commanded gait (beta_c[1])"),
    "psi": ("-", "critic's performance index at the step's end"),
    "alpha1": ("1/s", "gain alpha1 of the adaptive law at the step's end"),
    "alpha2": ("1/s", "gain alpha2 of the adaptive law at the step's end"),
    "peak_abs_u": ("N m", "largest |u| over the step's joints and ticks"),
    "min_normal_force": ("N", "smallest normal ground reaction of the stance foot"),
    "max_friction_ratio": ("-", "largest |F_x| / F_y of the stance foot"),
    "saturated": ("0/1", "the demand was held at the border of the reachable range"),
    "disturbed": ("0/1", "a disturbance pulse acted during the step"),
    "slip_ticks": ("-", "ticks outside the friction cone (contact = report)"),
    "impact_slip": ("0/1", "the impact impulse left the friction cone"),
}
TRAJECTORY_UNITS = {
    "t": ("s", "time at each control tick"),
    "q": ("rad", "joint and absolute angles q1..q5"),
    "dq": ("rad/s", "their rates"),
    "u": ("N m", "joint torques applied (after the plant's torque limit)"),
    "step": ("-", "step index of each tick"),
    "beta_c": ("rad, m", "commanded torso angle at impact and step length"),
    "pace": ("m/s", "commanded pace (gait family only)"),
    "psi": ("-", "critic's performance index"),
    "alpha": ("1/s", "gains alpha1, alpha2 of the adaptive law"),
    "v_desired": ("m/s", "demanded speed"),
    "tau_dist": ("N m", "disturbance torques on the 4 joints"),
    "y_norm": ("rad, rad/s", "output error ||(y, dy)|| of the low level"),
    "stance_foot_x": ("m", "x of the stance foot"),
}
FILES = ("steps.csv", "trajectory.npz", "summary.json", "columns.json")
"""The data files of a run folder (figures and animation.gif come beside them)."""

SETTLE_TOL = 0.02
REACH_TOL = 1e-4
"""A demand within this (relative) of the border of the reachable range counts as reachable:
the border is located by bisection, and a demand equal to the top member's speed (1.8 m/s)
would otherwise be 'unreachable' by 1e-8 m/s."""


@dataclass
class RunResults:
    """Everything a run produced (also when it ended in a fall).

    plant: {engine, torque_limit (None: off), friction, contact} of the simulated robot
    (rabbit.scenario.Plant), or None. Step rows may carry slip_ticks and impact_slip (0/1):
    friction-cone violations counted in contact = "report" mode.
    """

    scenario: str
    gait: str
    knobs: tuple[str, ...]
    steps: list[dict]
    trajectory: dict[str, np.ndarray]
    reachable: dict
    fall: dict | None
    wall_time: float
    simulated_time: float
    demand_kind: str
    demand_changes: list = field(default_factory=list)
    disturbance: dict | None = None
    notes: list = field(default_factory=list)
    plant: dict | None = None


def write_steps_csv(rows: list[dict], path: Path) -> None:
    with path.open("w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=STEP_COLUMNS, extrasaction="ignore")
        w.writeheader()
        for r in rows:
            w.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in r.items()})


def _segments(res: RunResults) -> list[tuple[int, int]]:
    n = len(res.steps)
    if res.demand_kind != "steps":
        return [(0, n)]
    cuts = [0] + [c for c, _ in res.demand_changes if 0 < c < n] + [n]
    return [(a, b) for a, b in zip(cuts[:-1], cuts[1:]) if b > a]


def settle_steps(actual: np.ndarray, target: float, tol: float = SETTLE_TOL) -> int | None:
    """Steps from the segment start until |v - target| <= tol * target holds to its end."""
    ok = np.abs(actual - target) <= tol * abs(target)
    if not ok[-1]:
        return None
    bad = np.flatnonzero(~ok)
    return int(bad[-1] + 1) if bad.size else 0


def sine_lag(desired: np.ndarray, actual: np.ndarray, max_lag: int = 15) -> float:
    """Lag [steps] maximizing the correlation of actual(i) with desired(i - lag), refined by a
    parabola through the best three integer lags."""
    d = desired - desired.mean()
    a = actual - actual.mean()
    lags = np.arange(0, min(max_lag, len(d) // 2) + 1)
    corr = np.array([np.dot(a[k:], d[: len(d) - k]) / (len(d) - k) for k in lags])
    k = int(np.argmax(corr))
    if 0 < k < len(lags) - 1:
        c0, c1, c2 = corr[k - 1], corr[k], corr[k + 1]
        denom = c0 - 2 * c1 + c2
        return float(k + (0.5 * (c0 - c2) / denom if denom != 0 else 0.0))
    return float(k)


def summarize(res: RunResults) -> dict:
    rows = res.steps
    va = np.array([r["v_actual"] for r in rows])
    vd = np.array([r["v_desired"] for r in rows])
    vr = np.array([r["v_recommended"] for r in rows])
    sat = np.array([r["saturated"] for r in rows], dtype=bool)
    lo, hi = res.reachable.get("speed_min", -math.inf), res.reachable.get("speed_max", math.inf)
    segments = []
    for a, b in _segments(res):
        seg = {"first_step": a, "last_step": b - 1, "steps": b - a}
        seg["peak_abs_u"] = max(r["peak_abs_u"] for r in rows[a:b])
        seg["min_normal_force"] = min(r["min_normal_force"] for r in rows[a:b])
        seg["saturated_steps"] = int(sat[a:b].sum())
        if res.demand_kind == "steps":
            demand = float(vd[a])
            tail = va[max(a, b - 5) : b]
            seg.update(
                demand=demand,
                reachable=bool(lo * (1 - REACH_TOL) <= demand <= hi * (1 + REACH_TOL)),
                settled_speed=float(tail.mean()),
                settled_recommended=float(vr[b - 1]),
                steps_to_settle=settle_steps(va[a:b], demand),
            )
            if not seg["reachable"]:
                seg["steps_to_settle_at_border"] = settle_steps(va[a:b], float(vr[b - 1]))
        else:
            start = min(a + 30, b - 1) if b - a > 45 else a
            seg.update(
                demand_min=float(vd.min()),
                demand_max=float(vd.max()),
                actual_min=float(va[start:b].min()),
                actual_max=float(va[start:b].max()),
                lag_steps=sine_lag(vd[start:b], va[start:b]),
                rms_error=float(np.sqrt(np.mean((va[start:b] - vd[start:b]) ** 2))),
                evaluated_from_step=start,
            )
        segments.append(seg)
    traj = res.trajectory
    return {
        "scenario": res.scenario,
        "gait": res.gait,
        "knobs": list(res.knobs),
        "steps_completed": len(rows),
        "fell": res.fall is not None,
        "fall": res.fall,
        "reachable": res.reachable,
        "segments": segments,
        "peak_abs_u": float(np.abs(traj["u"]).max()) if len(traj.get("u", [])) else math.nan,
        "min_normal_force": min((r["min_normal_force"] for r in rows), default=math.nan),
        "max_friction_ratio": max((r["max_friction_ratio"] for r in rows), default=math.nan),
        "saturated_steps": int(sat.sum()),
        "max_tracking_error": float(np.max(traj["y_norm"])) if len(traj["y_norm"]) else math.nan,
        "max_output_error": float(np.max(traj["y_norm"])) if len(traj["y_norm"]) else math.nan,
        "speed_error_rms": float(np.sqrt(np.mean((va - vd) ** 2))) if len(rows) else math.nan,
        "speed_error_max": float(np.max(np.abs(va - vd))) if len(rows) else math.nan,
        "disturbance": res.disturbance,
        "plant": res.plant,
        "slip_ticks": int(sum(r.get("slip_ticks", 0) for r in rows)),
        "impact_slips": int(sum(bool(r.get("impact_slip", 0)) for r in rows)),
        "simulated_time": res.simulated_time,
        "wall_time": res.wall_time,
        "real_time_factor": res.simulated_time / res.wall_time if res.wall_time > 0 else math.nan,
        "notes": res.notes,
    }


def format_summary(summary: dict) -> str:
    """The end-of-run table for the console."""
    lines = [
        f"scenario {summary['scenario']} on gait '{summary['gait']}', knobs "
        f"{'+'.join(summary['knobs'])}: {summary['steps_completed']} steps, "
        f"{summary['simulated_time']:.2f} s simulated in {summary['wall_time']:.1f} s "
        f"(real-time factor {summary['real_time_factor']:.1f})"
    ]
    r = summary["reachable"]
    if r:
        lines.append(
            f"reachable speed range with these knobs: {r['speed_min']:.3f}-{r['speed_max']:.3f} m/s"
        )
    for s in summary["segments"]:
        head = f"  steps {s['first_step']:3d}-{s['last_step']:3d}: "
        if "demand" in s:
            settle = s["steps_to_settle"]
            txt = (
                f"demand {s['demand']:.3f} m/s -> settled {s['settled_speed']:.4f} m/s, "
                f"settle(2%) {settle if settle is not None else 'never'} steps"
            )
            if not s["reachable"]:
                txt += (
                    f"; UNREACHABLE: held at the border, F = {s['settled_recommended']:.4f} "
                    f"m/s (settled there in {s.get('steps_to_settle_at_border')} steps)"
                )
        else:
            txt = (
                f"demand {s['demand_min']:.2f}-{s['demand_max']:.2f} m/s, actual "
                f"{s['actual_min']:.3f}-{s['actual_max']:.3f} m/s, lag "
                f"{s['lag_steps']:.1f} steps, rms error {s['rms_error']:.4f} m/s "
                f"(from step {s['evaluated_from_step']})"
            )
        txt += (
            f"; peak |u| {s['peak_abs_u']:.0f} N m, min F_n {s['min_normal_force']:.0f} N"
            f", saturated {s['saturated_steps']} steps"
        )
        lines.append(head + txt)
    lines.append(
        f"peak |u| {summary['peak_abs_u']:.1f} N m, min normal force "
        f"{summary['min_normal_force']:.1f} N, max friction ratio "
        f"{summary['max_friction_ratio']:.3f}, max ||(y, dy)|| "
        f"{summary['max_tracking_error']:.2e}"
    )
    slips, impact_slips = summary.get("slip_ticks", 0), summary.get("impact_slips", 0)
    mode = (summary.get("plant") or {}).get("contact", "report")
    if (slips or impact_slips) and mode != "strict":  # strict: the slip is the fall below
        lines.append(
            f"friction cone violated in {slips} ticks and at {impact_slips} impacts ({mode} mode)"
        )
    if summary["fell"]:
        f = summary["fall"]
        lines.append(
            f"FELL at t = {f['time']:.3f} s, step {f['step']}: {f['cause']} ({f['detail']})"
        )
    else:
        lines.append("no fall")
    return "\n".join(lines)


def write_columns_json(path: Path) -> None:
    """columns.json: name -> {unit, description} of steps.csv and trajectory.npz."""
    doc = {
        "steps.csv": {k: {"unit": u, "description": d} for k, (u, d) in STEP_UNITS.items()},
        "trajectory.npz": {
            k: {"unit": u, "description": d} for k, (u, d) in TRAJECTORY_UNITS.items()
        },
    }
    path.write_text(json.dumps(doc, indent=2) + "\n")


def write_files(res: RunResults, out: Path, extra: dict | None = None) -> dict:
    """steps.csv, trajectory.npz, summary.json, columns.json into the (existing) folder out;
    returns the summary (with `extra` merged in)."""
    write_steps_csv(res.steps, out / "steps.csv")
    names = [k for k in res.trajectory]
    units = [TRAJECTORY_UNITS.get(k, ("", ""))[0] for k in names]
    save_npz(
        out / "trajectory.npz",
        {
            **res.trajectory,
            "names": np.array(names, dtype=str),
            "units": np.array(units, dtype=str),
        },
    )
    write_columns_json(out / "columns.json")
    summary = summarize(res)
    summary.update(extra or {})
    write_json(summary, out / "summary.json")
    return summary


def save_npz(path: Path, arrays: dict, level: int = 1, worth: float = 0.9) -> None:
    """An .npz (read by np.load) whose members are deflated (zlib level `level`) where that
    pays: a member whose first 64 KiB do not shrink below `worth` of their size is stored.
    The joint angles, rates and torques of a run barely compress (94-97 %) and were most of
    the writing time; the piecewise-constant columns (step, demand, tau, alpha) shrink to a
    few percent."""
    import io
    import zipfile
    import zlib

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


def load(out_dir: Path | str, *, pandas: bool = False):
    """A run's result folder read back (rabbit.run_files.Run): steps (column -> array),
    trajectory (name -> array at the control rate) and summary (summary.json). With
    pandas=True: (steps DataFrame, trajectory DataFrame with vector columns split into
    q1..q5 etc., summary dict), when pandas is installed."""
    from .run_files import load_run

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


def _tmp_name(out: Path, tag: str) -> Path:
    return out.parent / f".{out.name}.{tag}-{os.getpid()}"


def stage(out: Path) -> Path:
    """A new empty folder beside `out` to write a run into (see commit)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp_name(out, "tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    return tmp


def _replace(src: Path, dst: Path) -> None:
    """Put folder src at dst, removing what was at dst (only once src is in place)."""
    old = None
    if dst.exists() or dst.is_symlink():
        old = _tmp_name(dst, "old")
        if old.exists():
            shutil.rmtree(old)
        dst.rename(old)
    src.rename(dst)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def commit(tmp: Path, out: Path) -> None:
    """Replace `out` by the complete run in `tmp`; a stale `out.partial` goes too."""
    out = Path(out)
    _replace(tmp, out)
    shutil.rmtree(partial_dir(out), ignore_errors=True)


def partial_dir(out: Path) -> Path:
    out = Path(out)
    return out.with_name(out.name + ".partial")


def commit_partial(tmp: Path, out: Path) -> Path:
    """Move an incomplete run in `tmp` to out.partial/ (out is left as it was)."""
    dst = partial_dir(out)
    _replace(tmp, dst)
    return dst


def discard(tmp: Path) -> None:
    shutil.rmtree(tmp, ignore_errors=True)


def staged_files(res: RunResults, out: Path | str, extra: dict | None = None):
    """(staging folder, summary): the run's files written into a new folder beside `out`
    (removed again if writing fails); commit() or commit_partial() it afterwards."""
    tmp = stage(Path(out))
    try:
        return tmp, write_files(res, tmp, extra)
    except BaseException:
        discard(tmp)
        raise


def write_all(res: RunResults, out: Path | str, extra: dict | None = None) -> dict:
    """steps.csv, trajectory.npz, summary.json, columns.json into `out`, atomically (the
    folder is replaced only when every file is written); returns the summary."""
    tmp, summary = staged_files(res, out, extra)
    commit(tmp, Path(out))
    return summary


def _jsonable(o):
    if isinstance(o, (np.floating, np.integer)):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    raise TypeError(type(o))
