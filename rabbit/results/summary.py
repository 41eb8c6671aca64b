"""A run's results in memory (`RunResults`) and their summary: per demand segment the
settled speed and steps to settle (steps) or lag and rms error (sine), peaks, falls
(`summarize`), and the console table (`format_summary`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

SETTLE_TOL = 0.02
"""A speed has settled when |v - target| <= SETTLE_TOL * target to the segment end."""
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


def _segments(res: RunResults) -> list[tuple[int, int]]:
    n = len(res.steps)
    if res.demand_kind != "steps":
        return [(0, n)] if n else []  # a fall in the first step: no segment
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


def _peak(rows: list[dict], key: str, traj: dict) -> float:
    """The largest of the step rows' `key` (the applied peak torque, over the completed
    steps); rows written before the column existed: the trajectory's largest |u|. The
    commanded peak (`peak_abs_u_cmd`) is the trajectory's largest |u|, the whole run."""
    if rows and all(key in r for r in rows):
        return float(max(r[key] for r in rows))
    return float(np.abs(traj["u"]).max()) if len(traj.get("u", [])) else math.nan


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
        "peak_abs_u": _peak(rows, "peak_abs_u", traj),
        "peak_abs_u_cmd": float(np.abs(traj["u"]).max()) if len(traj.get("u", [])) else math.nan,
        "filter_ticks": int(sum(r.get("filter_ticks", 0) for r in rows)),
        "slide_total": float(sum(r.get("slide", 0.0) for r in rows)),
        "slide_worst": max((r.get("slide", 0.0) for r in rows), default=0.0),
        "jam_ticks": int(sum(r.get("jam_ticks", 0) for r in rows)),
        "flights": int(sum(r.get("flights", 0) for r in rows)),
        "flight_time_worst": max((r.get("flight_time", 0.0) for r in rows), default=0.0),
        "max_lift": max((r.get("max_lift", 0.0) for r in rows), default=0.0),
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
    if mode == "slip" and summary.get("slide_total", 0.0) > 0.0:
        lines.append(
            f"stance foot slid {1e3 * summary['slide_total']:.2f} mm in all, at most "
            f"{1e3 * summary['slide_worst']:.2f} mm in one step ({slips} ticks sliding or "
            f"jammed, {summary.get('jam_ticks', 0)} jammed; slip mode)"
        )
    if mode == "slip" and summary.get("flights", 0):
        lines.append(
            f"stance foot lifted off {summary['flights']} times: at most "
            f"{1e3 * summary['flight_time_worst']:.1f} ms in the air in one step, "
            f"{1e3 * summary['max_lift']:.3f} mm up (hops: it landed each time)"
        )
    if mode != "slip" and (slips or impact_slips) and mode != "strict":  # the slip is the fall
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
