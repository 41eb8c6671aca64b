"""Figures of a closed-loop walking run (paper figs. 3-8), drawn from its result files.

The simulation CLI (`python -m rabbit.simulate --out DIR`) writes three files into DIR:

* ``steps.csv``: one row per completed step; columns `STEP_COLUMNS` (required) and
  `OPTIONAL_STEP_COLUMNS` (used when present). ``step`` is the step index (the same index
  as ``trajectory.npz``'s ``step`` and as the disturbance's ``first_step``); ``torso``
  [rad] and ``step_length_c`` [m] are the characterization parameters beta_c at the
  impact; ``saturated`` = 1 when the high level was held at the border of the valid
  region; ``disturbed`` = 1 when a disturbance acted during the step.
* ``trajectory.npz``: arrays at the control rate, `TRAJECTORY_ARRAYS` (required) and
  `OPTIONAL_TRAJECTORY_ARRAYS`; q in the docs/control.md conventions (absolute angles,
  stance foot at the origin during each step, legs relabeled at every impact).
* ``summary.json``: an object; used when present: ``scenario``, ``gait``, ``knobs``,
  ``disturbance`` ({first_step, n_steps, share, amplitude} or null), ``reachable``
  ({speed_min, speed_max}), ``fall`` ({time, step, cause, detail} or null) and
  ``segments`` (a ``demand`` per segment marks a step demand, ``demand_min`` a sinusoid).

A steps.csv with a header and no rows (a fall in the first step) is valid: the figures
that need steps are drawn empty. beta_c with two columns is (torso, step length); with one
column it is the first knob. The disturbance window is the span of the steps marked
``disturbed`` (summary.json's window only when that column is absent); the darker bands
are the samples where ``tau_dist`` is non-zero.

`load_run` reads and checks the three files (a missing or malformed file raises
`ResultFileError` naming the file and the problem); each ``plot_*`` function takes the
loaded `Run` and returns a matplotlib `Figure` (Agg canvas, no pyplot state);
`plot_all` writes every figure as a PNG into the directory and returns the paths.

Demand segments are the maximal runs of steps with the same ``v_desired`` in steps.csv;
a demand with many short runs (a sinusoid) is drawn as a continuous color scale instead.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.collections import LineCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from .run_files import (  # noqa: F401 (the run-file schema and loader, public here too)
    OPTIONAL_STEP_COLUMNS,
    OPTIONAL_TRAJECTORY_ARRAYS,
    STEP_COLUMNS,
    STEPS_FILE,
    SUMMARY_FILE,
    TRAJECTORY_ARRAYS,
    TRAJECTORY_FILE,
    ResultFileError,
    Run,
    load_run,
    load_steps,
    load_summary,
    load_trajectory,
)

DPI = 120
TORQUE_REFERENCE_LIMIT = 150.0  # N m: the actuator limit of the default plant ([plant])
CRITIC_THRESHOLDS = (0.2, 0.35, 0.55, 0.6)  # the rules on psi (eq. 32)
CRITIC_RULES = {
    0.2: "psi < 0.2: alpha restored toward nominal",
    0.35: "0.35 < psi < 0.55, rising: alpha decays",
    0.55: "",
    0.6: "psi > 0.6: alpha = 0.01",
}
"""What each threshold of the critic's rules does (docs/control.md, critic agent)."""
JOINTS = ("stance knee", "stance hip", "swing hip", "swing knee")
LINK_NAMES = ("stance tibia", "stance femur", "torso", "swing femur", "swing tibia")

# paper figs. 4, 6, 7: desired black, recommended blue, actual red
COLOR_DESIRED = "black"
COLOR_RECOMMENDED = "tab:blue"
COLOR_ACTUAL = "tab:red"
COLOR_SATURATED = "tab:orange"
COLOR_DISTURBANCE = "tab:purple"
SEGMENT_COLORS = colormaps["tab10"]
DEMAND_COLORMAP = colormaps["viridis"]


@dataclass(frozen=True)
class Segment:
    """A maximal run of steps with the same desired speed: steps first..last (inclusive)."""

    first: int
    last: int
    v_desired: float


# ---------------------------------------------------------------- derived quantities


def _same(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-6 * max(1.0, abs(a), abs(b))


def demand_segments(run: Run) -> list[Segment]:
    """Maximal runs of consecutive steps with the same desired speed (steps.csv)."""
    steps, v = run.step_index, run.steps["v_desired"]
    segments: list[Segment] = []
    first = 0
    for i in range(1, len(v) + 1):
        if i == len(v) or not _same(v[i], v[first]):
            segments.append(Segment(int(steps[first]), int(steps[i - 1]), float(v[first])))
            first = i
    return segments


def demand_is_piecewise_constant(run: Run) -> bool:
    """True for a step demand (few long segments), false for a sinusoid.

    summary.json decides when it says (``demand.kind``, or its ``segments`` carry one
    ``demand`` each or a ``demand_min``); otherwise a demand is piecewise constant when it
    has at most 12 segments of at least 3 steps on average.
    """
    demand = run.summary.get("demand")
    if isinstance(demand, dict) and demand.get("kind") in ("steps", "sine"):
        return demand["kind"] == "steps"
    segments = run.summary.get("segments")
    if isinstance(segments, list) and segments and all(isinstance(x, dict) for x in segments):
        if all("demand" in x for x in segments):  # rabbit.results: one demand per segment
            return True
        if any("demand_min" in x for x in segments):  # ... a range for a sinusoid
            return False
    n_segments = len(demand_segments(run))
    if n_segments == 0:
        return False
    return n_segments == 1 or (n_segments <= 12 and len(run.step_index) >= 3 * n_segments)


def demand_changes(run: Run) -> list[int]:
    """The first step of each new demand (empty for a continuous demand)."""
    if not demand_is_piecewise_constant(run):
        return []
    return [s.first for s in demand_segments(run)[1:]]


def disturbed_steps(run: Run) -> np.ndarray:
    """Boolean per steps.csv row: a disturbance acted during the step.

    From the ``disturbed`` column when present, else from summary.json's disturbance
    (steps first_step .. first_step + n_steps - 1, unless its amplitude is 0).
    """
    if "disturbed" in run.steps:
        return run.steps["disturbed"] != 0
    dist = run.summary.get("disturbance")
    if not dist or not dist.get("n_steps") or dist.get("amplitude", 1.0) == 0:
        return np.zeros(len(run.step_index), dtype=bool)
    first = dist["first_step"]
    return (run.step_index >= first) & (run.step_index < first + dist["n_steps"])


def disturbance_window_steps(run: Run) -> tuple[int, int] | None:
    """(first, last) disturbed step, inclusive; None without disturbance."""
    mask = disturbed_steps(run)
    if not mask.any():
        return None
    s = run.step_index[mask]
    return int(s.min()), int(s.max())


def disturbance_window_time(run: Run) -> tuple[float, float] | None:
    """(start, end) [s]: from the first disturbed step's start to the last one's impact."""
    window = disturbance_window_steps(run)
    if window is None:
        return None
    rows = (run.step_index >= window[0]) & (run.step_index <= window[1])
    if not rows.any():
        return None
    return float(run.steps["t_start"][rows].min()), float(run.steps["t_impact"][rows].max())


def step_start_time(run: Run, step: int) -> float | None:
    rows = np.flatnonzero(run.step_index == step)
    return float(run.steps["t_start"][rows[0]]) if rows.size else None


def step_slices(step: np.ndarray) -> list[tuple[int, slice]]:
    """(step index, slice of samples) for each maximal run of equal `step` values."""
    step = np.asarray(step)
    if step.size == 0:
        return []
    edges = np.concatenate(([0], np.flatnonzero(np.diff(step) != 0) + 1, [step.size]))
    return [(int(step[a]), slice(int(a), int(b))) for a, b in zip(edges[:-1], edges[1:])]


# ---------------------------------------------------------------- figure helpers


def _figure(width: float, height: float, **kwargs) -> Figure:
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained", **kwargs)
    FigureCanvasAgg(fig)
    return fig


def _shade_disturbance_steps(ax, run: Run) -> list:
    window = disturbance_window_steps(run)
    if window is None:
        return []
    a, b = window
    ax.axvspan(a - 0.5, b + 0.5, color=COLOR_DISTURBANCE, alpha=0.10, lw=0)
    return [Patch(color=COLOR_DISTURBANCE, alpha=0.25, label=f"disturbance (steps {a}–{b})")]


def _mark_changes_steps(ax, run: Run) -> list:
    changes = demand_changes(run)
    for s in changes:
        ax.axvline(s - 0.5, color="0.35", ls=":", lw=1.0)
    if not changes:
        return []
    return [Line2D([], [], color="0.35", ls=":", lw=1.0, label="demand change")]


def _shade_disturbance_time(ax, run: Run) -> list:
    """Shade the disturbance window; darker where a disturbance torque actually acts."""
    window = disturbance_window_time(run)
    handles = []
    if window is not None:
        ax.axvspan(*window, color=COLOR_DISTURBANCE, alpha=0.07, lw=0)
        a, b = disturbance_window_steps(run)
        handles.append(
            Patch(color=COLOR_DISTURBANCE, alpha=0.2, label=f"disturbance window (steps {a}–{b})")
        )
    tau = run.trajectory.get("tau_dist")
    if tau is not None and np.any(tau != 0):
        active = np.any(tau != 0, axis=1)
        ax.fill_between(
            run.trajectory["t"],
            0,
            1,
            where=active,
            transform=ax.get_xaxis_transform(),
            color=COLOR_DISTURBANCE,
            alpha=0.18,
            lw=0,
        )
        handles.append(Patch(color=COLOR_DISTURBANCE, alpha=0.4, label="disturbance acting"))
    return handles


def _mark_changes_time(ax, run: Run) -> list:
    times = [step_start_time(run, s) for s in demand_changes(run)]
    times = [t for t in times if t is not None]
    for t in times:
        ax.axvline(t, color="0.35", ls=":", lw=1.0)
    if not times:
        return []
    return [Line2D([], [], color="0.35", ls=":", lw=1.0, label="demand change")]


def fall_of(run: Run) -> dict | None:
    """summary.json's ``fall`` ({time, step, cause, detail}) when the robot fell."""
    fall = run.summary.get("fall")
    return fall if isinstance(fall, dict) else None


def _fall_label(fall: dict) -> str:
    cause = fall.get("cause", "")
    return "fall" + (f": {cause}" if cause else "")


def _mark_fall_time(ax, run: Run) -> list:
    fall = fall_of(run)
    if fall is None or not isinstance(fall.get("time"), (int, float)):
        return []
    ax.axvline(fall["time"], color="red", lw=1.6, ls="-", alpha=0.8)
    label = f"{_fall_label(fall)} (t = {fall['time']:.2f} s)"
    return [Line2D([], [], color="red", lw=1.6, label=label)]


def _mark_fall_steps(ax, run: Run) -> list:
    fall = fall_of(run)
    if fall is None or not isinstance(fall.get("step"), (int, float)):
        return []
    ax.axvline(fall["step"], color="red", lw=1.6, ls="-", alpha=0.8)
    return [Line2D([], [], color="red", lw=1.6, label=f"{_fall_label(fall)} (step {fall['step']})")]


def _time_decorations(ax, run: Run) -> list:
    return _shade_disturbance_time(ax, run) + _mark_changes_time(ax, run) + _mark_fall_time(ax, run)


def _legend(ax, extra: list, outside: bool = False, anchor_x: float = 1.01, **kwargs) -> None:
    """Legend of the labelled artists plus `extra` handles; `outside`: right of the axes."""
    handles, _ = ax.get_legend_handles_labels()
    if outside:
        kwargs.update(loc="upper left", bbox_to_anchor=(anchor_x, 1.0), borderaxespad=0.0)
    ax.legend(handles=handles + extra, fontsize=8, framealpha=0.85, **kwargs)


# ---------------------------------------------------------------- figures


def _arrow_and_impact(ax, xy: np.ndarray, color) -> None:
    """Direction of travel at mid-step and the pre-impact point (x) of one orbit."""
    if len(xy) < 4:
        return
    m = len(xy) // 2
    ax.annotate(
        "",
        xy=xy[m + 1],
        xytext=xy[m - 1],
        arrowprops={"arrowstyle": "-|>", "color": color, "lw": 1.4, "mutation_scale": 14},
        zorder=4,
    )
    ax.plot(*xy[-1], marker="x", ms=7, mew=1.8, color=color, zorder=5)


def plot_phase_portraits(run: Run) -> Figure:
    """q1..q5 against their velocities, one orbit per step (paper fig. 3), with the
    direction of travel (arrow) and the pre-impact point (x) of the highlighted orbits.

    Step demand: one color per demand segment, thin lines for its steps, a thick line for
    its last step (the orbit just before the next change). Continuous demand: each step
    colored by its desired speed (colorbar), the last step of the run in black.
    """
    traj = run.trajectory
    q, dq = traj["q"], traj["dq"]
    slices = step_slices(traj["step"])
    v_of_step = dict(zip(run.step_index.tolist(), run.steps["v_desired"].tolist()))
    fig = _figure(15, 8.5)
    grid = fig.subplots(2, 3)
    axes = list(grid.ravel()[:5])
    legend_ax = grid.ravel()[5]
    legend_ax.axis("off")
    piecewise = demand_is_piecewise_constant(run)
    handles: list = []
    if piecewise:
        segments = demand_segments(run)

        def segment_of(step: int) -> int:
            for k, seg in enumerate(segments):
                if step <= seg.last:
                    return k
            return len(segments) - 1

        last_steps = {seg.last for seg in segments}
        for k, seg in enumerate(segments):
            handles.append(
                Line2D(
                    [],
                    [],
                    color=SEGMENT_COLORS(k % 10),
                    lw=2.4,
                    label=f"{seg.v_desired:.2f} m/s demand, steps {seg.first}–{seg.last}",
                )
            )
        handles.append(Line2D([], [], color="0.5", lw=0.7, alpha=0.5, label="thin: each step"))
        handles.append(Line2D([], [], color="0.3", lw=2.4, label="thick: the segment's last step"))
        for j, ax in enumerate(axes):
            thin, thin_colors, thick = [], [], []
            for step, sl in slices:
                xy = np.column_stack([q[sl, j], dq[sl, j]])
                color = SEGMENT_COLORS(segment_of(step) % 10)
                if step in last_steps:
                    thick.append((xy, color))
                else:
                    thin.append(xy)
                    thin_colors.append(color)
            ax.add_collection(LineCollection(thin, colors=thin_colors, lw=0.7, alpha=0.35))
            lines, line_colors = [a for a, _ in thick], [c for _, c in thick]
            ax.add_collection(LineCollection(lines, colors=line_colors, lw=2.4, zorder=3))
            for xy, color in thick:
                _arrow_and_impact(ax, xy, color)
    else:
        values = np.array([v_of_step.get(step, np.nan) for step, _ in slices])
        if "v_desired" in traj:  # steps past the table (an unfinished last step)
            for i, (_, sl) in enumerate(slices):
                if not np.isfinite(values[i]):
                    values[i] = float(np.mean(traj["v_desired"][sl]))
        finite = values[np.isfinite(values)]
        norm = Normalize(finite.min(), finite.max()) if finite.size else Normalize(0, 1)
        colors = [DEMAND_COLORMAP(norm(v)) if np.isfinite(v) else "0.6" for v in values]
        for j, ax in enumerate(axes):
            lines = [np.column_stack([q[sl, j], dq[sl, j]]) for _, sl in slices]
            ax.add_collection(LineCollection(lines[:-1], colors=colors[:-1], lw=0.7, alpha=0.6))
            ax.add_collection(LineCollection(lines[-1:], colors="black", lw=2.0, zorder=3))
            if lines:
                _arrow_and_impact(ax, lines[-1], "black")
        fig.colorbar(
            _scalar_mappable(norm), ax=axes, label="desired speed of the step [m/s]", shrink=0.9
        )
        handles.append(Line2D([], [], color="black", lw=2.0, label=f"last step ({slices[-1][0]})"))
    handles.append(
        Line2D([], [], ls="none", marker="x", color="0.2", mew=1.8, label="pre-impact state")
    )
    handles.append(Line2D([], [], ls="none", marker=">", color="0.2", label="direction of travel"))
    for j, ax in enumerate(axes):
        ax.autoscale_view()
        ax.set_xlabel(f"$q_{j + 1}$ ({LINK_NAMES[j]}) [rad]")
        ax.set_ylabel(f"$\\dot q_{j + 1}$ [rad/s]")
        ax.set_title(f"$q_{j + 1}$: {LINK_NAMES[j]}")
        ax.grid(True, alpha=0.3)
    legend_ax.legend(handles=handles, loc="center", fontsize=9, title="orbits")
    fig.suptitle(f"Phase portraits, one orbit per step (stance frame) — {run.title}")
    return fig


def _scalar_mappable(norm: Normalize) -> ScalarMappable:
    return ScalarMappable(norm=norm, cmap=DEMAND_COLORMAP)


def _reachable_band(ax, run: Run) -> list:
    """summary.json's reachable speed range with the run's knobs: its bounds near the data
    as dashed lines (a bound far from the data is only named in the legend)."""
    reach = run.summary.get("reachable")
    if not isinstance(reach, dict):
        return []
    lo, hi = reach.get("speed_min"), reach.get("speed_max")
    if not all(isinstance(v, (int, float)) and math.isfinite(v) for v in (lo, hi)):
        return []
    data = np.concatenate([run.steps[c] for c in ("v_desired", "v_recommended", "v_actual")])
    data = data[np.isfinite(data)]
    if data.size:
        span = max(float(data.max() - data.min()), 0.1)
        near = (float(data.min()) - 0.3 * span, float(data.max()) + 0.3 * span)
        for bound in (lo, hi):
            if near[0] <= bound <= near[1]:
                ax.axhline(bound, color="0.45", lw=1.0, ls=(0, (6, 3)))
    label = f"reachable with these knobs: {lo:.2f}–{hi:.2f} m/s"
    return [Line2D([], [], color="0.45", lw=1.0, ls=(0, (6, 3)), label=label)]


def plot_speed(run: Run) -> Figure:
    """Desired, recommended (model's F(beta)) and actual average speed per step (figs. 4, 6, 7);
    below, the tracking errors."""
    s = run.steps
    k = run.step_index
    fig = _figure(12, 6.5)
    top, bottom = fig.subplots(2, 1, sharex=True, height_ratios=(3, 1.3))
    piecewise = demand_is_piecewise_constant(run)
    top.plot(
        k,
        s["v_desired"],
        color=COLOR_DESIRED,
        lw=1.6,
        drawstyle="steps-mid" if piecewise else "default",
        label="desired",
    )
    top.plot(
        k,
        s["v_actual"],
        color=COLOR_ACTUAL,
        lw=0.9,
        marker="o",
        ms=4,
        mfc="none",
        zorder=3,
        label="actual (step length / step time)",
    )
    top.plot(  # above the actual speed, dashed: where both agree the blue still shows
        k,
        s["v_recommended"],
        color=COLOR_RECOMMENDED,
        lw=1.4,
        ls="--",
        marker=".",
        ms=3,
        zorder=4,
        label="recommended $\\bar v = F(\\beta)$",
    )
    if "saturated" in s and np.any(s["saturated"] != 0):
        sat = s["saturated"] != 0
        top.plot(
            k[sat],
            s["v_recommended"][sat],
            ls="none",
            marker="x",
            ms=7,
            mew=1.6,
            color=COLOR_SATURATED,
            label=f"saturated at the valid border ({sat.sum()} steps)",
        )
        for ax in (top, bottom):
            for step in k[sat]:
                ax.axvspan(step - 0.5, step + 0.5, color=COLOR_SATURATED, alpha=0.08, lw=0)
    extra = _reachable_band(top, run)
    if "saturated" in s and np.any(s["saturated"] != 0):
        extra.append(
            Patch(color=COLOR_SATURATED, alpha=0.2, lw=0, label="step held at the border (shaded)")
        )
    extra += _shade_disturbance_steps(top, run) + _mark_changes_steps(top, run)
    extra += _mark_fall_steps(top, run)
    _shade_disturbance_steps(bottom, run)
    _mark_changes_steps(bottom, run)
    _mark_fall_steps(bottom, run)
    if len(k) == 0:
        top.text(0.5, 0.5, "no completed step", transform=top.transAxes, ha="center")
    _legend(top, extra, outside=True)
    top.set_ylabel("average speed of the step [m/s]")
    top.grid(True, alpha=0.3)
    top.set_title(f"Speed per step — {run.title}")

    err_actual = s["v_actual"] - s["v_desired"]
    err_rec = s["v_recommended"] - s["v_desired"]
    bottom.axhline(0.0, color="0.3", lw=0.8)
    bottom.plot(
        k, err_rec, color=COLOR_RECOMMENDED, lw=1.0, marker=".", ms=3, label="recommended − desired"
    )
    bottom.plot(
        k,
        err_actual,
        color=COLOR_ACTUAL,
        lw=0.9,
        marker="o",
        ms=3,
        mfc="none",
        label="actual − desired",
    )
    finite = np.isfinite(err_actual)
    rms = float(np.sqrt(np.mean(err_actual[finite] ** 2))) if finite.any() else math.nan
    rms_entry = Line2D([], [], ls="none", label=f"RMS(actual − desired) = {rms:.3f} m/s")
    _legend(bottom, [rms_entry], outside=True)
    bottom.set_xlabel("step")
    bottom.set_ylabel("error [m/s]")
    bottom.grid(True, alpha=0.3)
    return fig


def _beta_c_columns(run: Run) -> dict[str, int]:
    """Which column of trajectory beta_c holds which knob (2 columns: torso, step length)."""
    beta = run.trajectory.get("beta_c")
    if beta is None:
        return {}
    if beta.shape[1] == 2:
        return {"torso": 0, "step_length": 1}
    return {run.knobs[0]: 0}


def _at_least_span(ax, span: float) -> None:
    """Widen the y-limits to `span` around their middle (a nearly constant signal would
    otherwise show its round-off with an offset), and plain tick labels."""
    lo, hi = ax.get_ylim()
    if hi - lo < span:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - span / 2, mid + span / 2)
    ax.ticklabel_format(axis="y", useOffset=False)


def _step_axis(run: Run) -> np.ndarray:
    """Every sample's place on the step axis of speed.png: step k spans k - 0.5 .. k + 0.5
    (its start to its impact); samples of an unfinished step are NaN (not drawn)."""
    return run.trajectory["step"] - 0.5 + _step_phase(run)


def _step_decorations(ax, run: Run) -> list:
    return (
        _shade_disturbance_steps(ax, run) + _mark_changes_steps(ax, run) + _mark_fall_steps(ax, run)
    )


def plot_characterization(run: Run) -> Figure:
    """The characterization parameters beta_c against the step (figs. 4, 6 right; the axis of
    speed.png): the pace knob of a family, the torso angle (with its forward lean in degrees)
    and the step length (commanded when it is a knob, measured always)."""
    traj, s = run.trajectory, run.steps
    columns = _beta_c_columns(run)
    pace = traj.get("pace")
    has_pace = pace is not None and np.isfinite(pace).any()
    fig = _figure(12, 9.5 if has_pace else 6.5)
    axes = fig.subplots(3 if has_pace else 2, 1, sharex=True)
    ax_torso, ax_len = axes[-2], axes[-1]
    if has_pace:
        _plot_pace(axes[0], run)
    if "torso" in columns:
        ax_torso.plot(
            _step_axis(run),
            traj["beta_c"][:, columns["torso"]],
            color="tab:green",
            lw=1.4,
            label="$\\beta_c$ torso angle (control rate)",
        )
    ax_torso.plot(
        s["step"] + 0.5,
        s["torso"],
        ls="none",
        marker="o",
        ms=3.5,
        mfc="none",
        color="darkgreen",
        label="at each impact (steps.csv)",
    )
    extra = _step_decorations(ax_torso, run)
    _legend(ax_torso, extra, outside=True, anchor_x=1.1)  # beside the lean axis
    ax_torso.set_ylabel("torso angle [rad]")
    lean = ax_torso.secondary_yaxis(
        "right",
        functions=(lambda r: np.degrees(r - np.pi / 2), lambda d: np.radians(d) + np.pi / 2),
    )
    lean.set_ylabel("forward lean [deg]")
    ax_torso.grid(True, alpha=0.3)
    knob_text = (
        "a knob: commanded $\\beta_c$ and measured"
        if "step_length" in run.knobs
        else "not a knob: measured only"
    )
    (axes[0] if has_pace else ax_torso).set_title(
        f"Characterization parameters $\\beta_c$ — {run.title}"
    )

    if "step_length" in run.knobs:
        if "step_length" in columns:
            ax_len.plot(
                _step_axis(run),
                traj["beta_c"][:, columns["step_length"]],
                color="tab:brown",
                lw=1.4,
                label="$\\beta_c$ step length (control rate)",
            )
        if "step_length_c" in s:
            ax_len.plot(
                s["step"] + 0.5,
                s["step_length_c"],
                ls="none",
                marker="o",
                ms=3.5,
                mfc="none",
                color="saddlebrown",
                label="$\\beta_c$ at each impact",
            )
    ax_len.plot(
        s["step"] + 0.5,
        s["step_length"],
        ls="none",
        marker="x",
        ms=4,
        color="0.25",
        label="measured (swing-foot x at impact)",
    )
    _step_decorations(ax_len, run)
    _legend(ax_len, [], outside=True)
    _at_least_span(ax_len, 0.01)
    _at_least_span(ax_torso, 0.02)
    ax_len.set_ylabel("step length [m]")
    ax_len.set_xlabel("step (as in speed.png: step k spans k - 0.5 .. k + 0.5, impacts at k + 0.5)")
    ax_len.set_title(f"Step length ({knob_text})", fontsize=10)
    ax_len.grid(True, alpha=0.3)
    return fig


def _plot_pace(ax, run: Run) -> None:
    """The gait-family knob: pace [m/s] (F at zero offsets equals the pace at every member)."""
    traj, s = run.trajectory, run.steps
    ax.plot(
        _step_axis(run), traj["pace"], color="tab:purple", lw=1.4, label="pace knob (control rate)"
    )
    if "pace" in s:
        ax.plot(
            s["step"] + 0.5,
            s["pace"],
            ls="none",
            marker="o",
            ms=3.5,
            mfc="none",
            color="indigo",
            label="at each impact (steps.csv)",
        )
    extra = _step_decorations(ax, run)
    _legend(ax, extra, outside=True, anchor_x=1.1)
    _at_least_span(ax, 0.02)
    ax.set_ylabel("pace [m/s]")
    ax.grid(True, alpha=0.3)


def _pulses(x: np.ndarray) -> np.ndarray:
    """x with NaN on its zero stretches (their end samples kept, so pulses have edges)."""
    nonzero = x != 0
    keep = nonzero.copy()
    keep[1:] |= nonzero[:-1]
    keep[:-1] |= nonzero[1:]
    return np.where(keep, x, np.nan)


def _step_phase(run: Run) -> np.ndarray:
    """Share of its step (0 at the step's start, 1 at its impact) of every sample."""
    traj = run.trajectory
    t, step = traj["t"], traj["step"]
    phase = np.full(len(t), np.nan)
    starts = dict(zip(run.steps["step"].tolist(), run.steps["t_start"].tolist()))
    ends = dict(zip(run.steps["step"].tolist(), run.steps["t_impact"].tolist()))
    for k, sl in step_slices(step):
        if k in starts and ends[k] > starts[k]:
            phase[sl] = (t[sl] - starts[k]) / (ends[k] - starts[k])
    return phase


def plot_torques(run: Run) -> Figure:
    """Joint torques u1..u4 over time (figs. 5, 8), disturbance torques dashed; right, every
    completed step overlaid against its phase (0: start, 1: impact), colored by step."""
    traj = run.trajectory
    t, u = traj["t"], traj["u"]
    tau = traj.get("tau_dist")
    fig = _figure(14, 9)
    grid = fig.subplots(4, 2, sharex="col", width_ratios=(2.3, 1))
    phase = _step_phase(run)
    step = traj["step"]
    done = [k for k, _ in step_slices(step) if np.isfinite(phase[step == k]).all()]
    norm = Normalize(min(done, default=0), max(done, default=1))
    limit_label = (
        f"±{TORQUE_REFERENCE_LIMIT:.0f} N m: the plant's actuator limit ([plant] torque_limit)"
    )
    for i, (ax, ax_s) in enumerate(grid):
        peak = float(np.max(np.abs(u[:, i])))
        ax.plot(t, u[:, i], color=f"C{i}", lw=0.6, label=f"$u_{i + 1}$ (peak |u| = {peak:.0f} N m)")
        if tau is not None and np.any(tau[:, i] != 0):
            ax.plot(
                t,
                _pulses(tau[:, i]),
                color=COLOR_DISTURBANCE,
                lw=1.0,
                ls="--",
                label="disturbance torque",
            )
        if peak > 0.5 * TORQUE_REFERENCE_LIMIT:
            for a in (ax, ax_s):
                for sign in (-1, 1):
                    a.axhline(sign * TORQUE_REFERENCE_LIMIT, color="0.4", lw=0.8, ls="-.")
            ax.plot([], [], color="0.4", lw=0.8, ls="-.", label=limit_label)
        ax.axhline(0, color="0.3", lw=0.5)
        decorations = _time_decorations(ax, run)
        _legend(ax, decorations if i == 0 else [], outside=False, loc="upper left")
        ax.set_ylabel(f"$u_{i + 1}$ {JOINTS[i]}\n[N m]")
        ax.grid(True, alpha=0.3)
        for k, sl in step_slices(step):
            if k in done:
                ax_s.plot(phase[sl], u[sl, i], color=DEMAND_COLORMAP(norm(k)), lw=0.6, alpha=0.8)
        ax_s.axhline(0, color="0.3", lw=0.5)
        ax_s.set_xlim(0, 1)
        ax_s.grid(True, alpha=0.3)
    grid[-1, 0].set_xlabel("time [s]")
    grid[-1, 1].set_xlabel("phase of the step (0: start, 1: impact)")
    grid[0, 0].set_title(f"Joint torques — {run.title}")
    grid[0, 1].set_title("every step, overlaid (color: step index)")
    if done:
        fig.colorbar(_scalar_mappable(norm), ax=grid[:, 1], label="step", fraction=0.05)
    return fig


def plot_critic(run: Run) -> Figure:
    """Critic psi with its rule thresholds, the gains alpha1, alpha2 and, when recorded,
    the output error ||(y, dy)||, over time (fig. 3 right, fig. 7 right)."""
    traj, s = run.trajectory, run.steps
    t = traj["t"]
    has_y = "y_norm" in traj
    fig = _figure(12, 8 if has_y else 6)
    axes = fig.subplots(3 if has_y else 2, 1, sharex=True)
    ax_psi, ax_alpha = axes[0], axes[1]
    ax_psi.plot(t, traj["psi"], color="tab:blue", lw=1.0, label="$\\psi$")
    for level in CRITIC_THRESHOLDS:
        ax_psi.axhline(level, color="0.5", lw=0.7, ls="--", alpha=0.6)
        ax_psi.text(
            1.002,
            level,
            CRITIC_RULES[level],
            transform=ax_psi.get_yaxis_transform(),
            fontsize=7,
            color="0.4",
            va="center",
        )
    if np.nanmax(np.abs(traj["psi"]), initial=0.0) < 1e-3:
        ax_psi.text(
            0.5,
            0.5,
            "psi stayed at 0: the low level tracked its constraints within the critic's dead "
            "band, so alpha kept its nominal value",
            transform=ax_psi.transAxes,
            ha="center",
            fontsize=9,
            color="0.35",
        )
    extra = _time_decorations(ax_psi, run)
    extra.append(Line2D([], [], color="0.5", lw=0.7, ls="--", label="rule thresholds (eq. 32)"))
    _legend(ax_psi, extra, outside=True)
    ax_psi.set_ylabel("critic $\\psi$ [-]")
    ax_psi.set_ylim(-0.03, 1.03)
    ax_psi.grid(True, alpha=0.3)
    ax_psi.set_title(f"Critic agent — {run.title}")

    if "alpha" in traj and np.array_equal(traj["alpha"][:, 0], traj["alpha"][:, 1]):
        ax_alpha.plot(
            t,
            traj["alpha"][:, 0],
            color="tab:green",
            lw=1.4,
            label="$\\alpha_1 = \\alpha_2$ (the critic scales both alike)",
        )
    elif "alpha" in traj:
        ax_alpha.plot(t, traj["alpha"][:, 0], color="tab:green", lw=1.4, label="$\\alpha_1$")
        ax_alpha.plot(
            t, traj["alpha"][:, 1], color="tab:olive", lw=1.4, ls="--", label="$\\alpha_2$"
        )
    else:  # per step only: held over each step
        ax_alpha.step(
            s["t_impact"],
            s["alpha1"],
            where="post",
            color="tab:green",
            label="$\\alpha_1$ (at impacts)",
        )
        ax_alpha.step(
            s["t_impact"],
            s["alpha2"],
            where="post",
            color="tab:olive",
            ls="--",
            label="$\\alpha_2$ (at impacts)",
        )
    _time_decorations(ax_alpha, run)
    _legend(ax_alpha, [], outside=True)
    ax_alpha.set_ylabel("high-level gains $\\alpha$ [1/s]")
    ax_alpha.set_ylim(bottom=0)
    ax_alpha.grid(True, alpha=0.3)

    if has_y:
        ax_y = axes[2]
        y = np.where(traj["y_norm"] > 0, traj["y_norm"], np.nan)
        ax_y.semilogy(t, y, color="tab:red", lw=0.7, label="$\\|(y, \\dot y)\\|$")
        finite = y[np.isfinite(y)]
        if finite.size:  # an exact start (||e|| ~ 1e-15) would squash the scale
            ax_y.set_ylim(bottom=max(float(np.percentile(finite, 0.5)) / 3, finite.max() * 1e-9))
        _time_decorations(ax_y, run)
        _legend(ax_y, [], outside=True)
        ax_y.set_ylabel("VHC error [rad, rad/s]")
        ax_y.grid(True, which="both", alpha=0.25)
    axes[-1].set_xlabel("time [s]")
    return fig


FIGURES: dict[str, Callable[[Run], Figure]] = {
    "phase_portraits.png": plot_phase_portraits,
    "speed.png": plot_speed,
    "characterization.png": plot_characterization,
    "torques.png": plot_torques,
    "critic.png": plot_critic,
}


def save_figure(fig: Figure, path: Path) -> Path:
    path = Path(path)
    fig.savefig(path, dpi=DPI)
    return path


def plot_all(out_dir: Path) -> list[Path]:
    """Read a run's result files in out_dir and write every figure there as PNG.

    Returns the paths: `FIGURES` in order, then snapshots.png (rabbit.animation).
    """
    from .animation import SNAPSHOTS_FILE, plot_snapshots

    out_dir = Path(out_dir)
    run = load_run(out_dir)
    paths = [save_figure(make(run), out_dir / name) for name, make in FIGURES.items()]
    paths.append(save_figure(plot_snapshots(run), out_dir / SNAPSHOTS_FILE))
    return paths


__all__ = [
    "FIGURES",
    "ResultFileError",
    "Run",
    "Segment",
    "demand_changes",
    "demand_is_piecewise_constant",
    "demand_segments",
    "disturbance_window_steps",
    "disturbance_window_time",
    "disturbed_steps",
    "fall_of",
    "load_run",
    "load_steps",
    "load_summary",
    "load_trajectory",
    "plot_all",
    "plot_characterization",
    "plot_critic",
    "plot_phase_portraits",
    "plot_speed",
    "plot_torques",
    "save_figure",
    "step_slices",
]
