"""Shared figure and axis helpers: colors, a figure on an Agg canvas, legends and the
decorations every time or step axis carries (disturbance, demand changes, fall).

Paper figs. 4, 6, 7: desired black, recommended blue, actual red.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.cm import ScalarMappable
from matplotlib.colors import Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ..results import Run
from .analysis import (
    demand_changes,
    disturbance_window_steps,
    disturbance_window_time,
    fall_of,
    step_start_time,
)

DPI = 120
COLOR_DESIRED = "black"
COLOR_RECOMMENDED = "tab:blue"
COLOR_ACTUAL = "tab:red"
COLOR_SATURATED = "tab:orange"
COLOR_DISTURBANCE = "tab:purple"
SEGMENT_COLORS = colormaps["tab10"]
DEMAND_COLORMAP = colormaps["viridis"]


def figure(width: float, height: float, **kwargs) -> Figure:
    """A constrained-layout figure on its own Agg canvas (no pyplot state)."""
    fig = Figure(figsize=(width, height), dpi=DPI, layout="constrained", **kwargs)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig: Figure, path: Path) -> Path:
    """Write `fig` as an image at `DPI`; returns the path."""
    path = Path(path)
    fig.savefig(path, dpi=DPI)
    return path


def scalar_mappable(norm: Normalize) -> ScalarMappable:
    """A mappable of `DEMAND_COLORMAP` for a colorbar."""
    return ScalarMappable(norm=norm, cmap=DEMAND_COLORMAP)


def legend(
    ax: Axes, extra: list[Artist], outside: bool = False, anchor_x: float = 1.01, **kwargs
) -> None:
    """Legend of the labelled artists plus `extra` handles; `outside`: right of the axes."""
    handles, _ = ax.get_legend_handles_labels()
    if outside:
        kwargs.update(loc="upper left", bbox_to_anchor=(anchor_x, 1.0), borderaxespad=0.0)
    ax.legend(handles=handles + extra, fontsize=8, framealpha=0.85, **kwargs)


def at_least_span(ax: Axes, span: float) -> None:
    """Widen the y-limits to `span` around their middle (a nearly constant signal would
    otherwise show its round-off with an offset), and plain tick labels."""
    lo, hi = ax.get_ylim()
    if hi - lo < span:
        mid = 0.5 * (lo + hi)
        ax.set_ylim(mid - span / 2, mid + span / 2)
    ax.ticklabel_format(axis="y", useOffset=False)


def _fall_label(fall: dict) -> str:
    cause = fall.get("cause", "")
    return "fall" + (f": {cause}" if cause else "")


# ---------------------------------------------------------------- step axes


def shade_disturbance_steps(ax: Axes, run: Run) -> list[Artist]:
    """Shade the disturbed steps on a step axis; returns the legend handles."""
    window = disturbance_window_steps(run)
    if window is None:
        return []
    a, b = window
    ax.axvspan(a - 0.5, b + 0.5, color=COLOR_DISTURBANCE, alpha=0.10, lw=0)
    return [Patch(color=COLOR_DISTURBANCE, alpha=0.25, label=f"disturbance (steps {a}–{b})")]


def mark_changes_steps(ax: Axes, run: Run) -> list[Artist]:
    """Dotted lines before each demand change on a step axis."""
    changes = demand_changes(run)
    for s in changes:
        ax.axvline(s - 0.5, color="0.35", ls=":", lw=1.0)
    if not changes:
        return []
    return [Line2D([], [], color="0.35", ls=":", lw=1.0, label="demand change")]


def mark_fall_steps(ax: Axes, run: Run) -> list[Artist]:
    """A red line at the step of the fall."""
    fall = fall_of(run)
    if fall is None or not isinstance(fall.get("step"), (int, float)):
        return []
    ax.axvline(fall["step"], color="red", lw=1.6, ls="-", alpha=0.8)
    return [Line2D([], [], color="red", lw=1.6, label=f"{_fall_label(fall)} (step {fall['step']})")]


def step_decorations(ax: Axes, run: Run) -> list[Artist]:
    """Disturbance, demand changes and fall on a step axis."""
    return shade_disturbance_steps(ax, run) + mark_changes_steps(ax, run) + mark_fall_steps(ax, run)


# ---------------------------------------------------------------- time axes


def shade_disturbance_time(ax: Axes, run: Run) -> list[Artist]:
    """Shade the disturbance window; darker where a disturbance torque actually acts."""
    window = disturbance_window_time(run)
    handles: list[Artist] = []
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


def mark_changes_time(ax: Axes, run: Run) -> list[Artist]:
    """Dotted lines at the start of each demand change's first step."""
    times = [step_start_time(run, s) for s in demand_changes(run)]
    times = [t for t in times if t is not None]
    for t in times:
        ax.axvline(t, color="0.35", ls=":", lw=1.0)
    if not times:
        return []
    return [Line2D([], [], color="0.35", ls=":", lw=1.0, label="demand change")]


def mark_fall_time(ax: Axes, run: Run) -> list[Artist]:
    """A red line at the time of the fall."""
    fall = fall_of(run)
    if fall is None or not isinstance(fall.get("time"), (int, float)):
        return []
    ax.axvline(fall["time"], color="red", lw=1.6, ls="-", alpha=0.8)
    label = f"{_fall_label(fall)} (t = {fall['time']:.2f} s)"
    return [Line2D([], [], color="red", lw=1.6, label=label)]


def time_decorations(ax: Axes, run: Run) -> list[Artist]:
    """Disturbance, demand changes and fall on a time axis."""
    return shade_disturbance_time(ax, run) + mark_changes_time(ax, run) + mark_fall_time(ax, run)
