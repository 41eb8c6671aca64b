"""speed.png: desired, recommended and actual average speed per step (figs. 4, 6, 7)."""

from __future__ import annotations

import math

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ..results import Run
from .analysis import demand_is_piecewise_constant
from .style import (
    COLOR_ACTUAL,
    COLOR_DESIRED,
    COLOR_RECOMMENDED,
    COLOR_SATURATED,
    figure,
    legend,
    step_decorations,
)


def _reachable_band(ax: Axes, run: Run) -> list[Artist]:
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
    fig = figure(12, 6.5)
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
    extra += step_decorations(top, run)
    step_decorations(bottom, run)
    if len(k) == 0:
        top.text(0.5, 0.5, "no completed step", transform=top.transAxes, ha="center")
    legend(top, extra, outside=True)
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
    legend(bottom, [rms_entry], outside=True)
    bottom.set_xlabel("step")
    bottom.set_ylabel("error [m/s]")
    bottom.grid(True, alpha=0.3)
    return fig
