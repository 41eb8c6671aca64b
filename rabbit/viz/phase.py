"""phase_portraits.png: q1..q5 against their velocities, one orbit per step (paper fig. 3)."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import LineCollection
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..results import Run
from .analysis import demand_is_piecewise_constant, demand_segments, step_slices
from .style import DEMAND_COLORMAP, SEGMENT_COLORS, figure, scalar_mappable

LINK_NAMES = ("stance tibia", "stance femur", "torso", "swing femur", "swing tibia")


def _arrow_and_impact(ax: Axes, xy: np.ndarray, color) -> None:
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


def _segment_orbits(run: Run, axes: list[Axes], slices: list[tuple[int, slice]]) -> list:
    """Step demand: one color per segment, thin lines for its steps, thick for its last."""
    q, dq = run.trajectory["q"], run.trajectory["dq"]
    segments = demand_segments(run)

    def segment_of(step: int) -> int:
        for k, seg in enumerate(segments):
            if step <= seg.last:
                return k
        return len(segments) - 1

    handles: list = []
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
    return handles


def _continuous_orbits(
    run: Run, fig: Figure, axes: list[Axes], slices: list[tuple[int, slice]]
) -> list:
    """Continuous demand: each step colored by its desired speed, the last step black."""
    traj = run.trajectory
    q, dq = traj["q"], traj["dq"]
    v_of_step = dict(zip(run.step_index.tolist(), run.steps["v_desired"].tolist()))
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
        scalar_mappable(norm), ax=axes, label="desired speed of the step [m/s]", shrink=0.9
    )
    return [Line2D([], [], color="black", lw=2.0, label=f"last step ({slices[-1][0]})")]


def plot_phase_portraits(run: Run) -> Figure:
    """q1..q5 against their velocities, one orbit per step (paper fig. 3), with the
    direction of travel (arrow) and the pre-impact point (x) of the highlighted orbits.

    Step demand: one color per demand segment, thin lines for its steps, a thick line for
    its last step (the orbit just before the next change). Continuous demand: each step
    colored by its desired speed (colorbar), the last step of the run in black.
    """
    slices = step_slices(run.trajectory["step"])
    fig = figure(15, 8.5)
    grid = fig.subplots(2, 3)
    axes = list(grid.ravel()[:5])
    legend_ax = grid.ravel()[5]
    legend_ax.axis("off")
    if demand_is_piecewise_constant(run):
        handles = _segment_orbits(run, axes, slices)
    else:
        handles = _continuous_orbits(run, fig, axes, slices)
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
