"""torques.png: joint torques u1..u4 over time and per step phase (figs. 5, 8)."""

from __future__ import annotations

import numpy as np
from matplotlib.colors import Normalize
from matplotlib.figure import Figure

from ..results import Run
from .analysis import step_phase, step_slices
from .style import (
    COLOR_DISTURBANCE,
    DEMAND_COLORMAP,
    figure,
    legend,
    scalar_mappable,
    time_decorations,
)

TORQUE_REFERENCE_LIMIT = 150.0  # N m: the actuator limit of the default plant ([plant])
JOINTS = ("stance knee", "stance hip", "swing hip", "swing knee")


def _pulses(x: np.ndarray) -> np.ndarray:
    """x with NaN on its zero stretches (their end samples kept, so pulses have edges)."""
    nonzero = x != 0
    keep = nonzero.copy()
    keep[1:] |= nonzero[:-1]
    keep[:-1] |= nonzero[1:]
    return np.where(keep, x, np.nan)


def plot_torques(run: Run) -> Figure:
    """Joint torques u1..u4 over time (figs. 5, 8), disturbance torques dashed; right, every
    completed step overlaid against its phase (0: start, 1: impact), colored by step."""
    traj = run.trajectory
    t, u = traj["t"], traj["u"]
    tau = traj.get("tau_dist")
    fig = figure(14, 9)
    grid = fig.subplots(4, 2, sharex="col", width_ratios=(2.3, 1))
    phase = step_phase(run)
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
        decorations = time_decorations(ax, run)
        legend(ax, decorations if i == 0 else [], outside=False, loc="upper left")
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
        fig.colorbar(scalar_mappable(norm), ax=grid[:, 1], label="step", fraction=0.05)
    return fig
