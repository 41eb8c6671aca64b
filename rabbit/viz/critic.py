"""critic.png: the critic psi, the gains alpha and the output error over time (figs. 3, 7)."""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..results import Run
from .style import figure, legend, time_decorations

CRITIC_THRESHOLDS = (0.2, 0.35, 0.55, 0.6)  # the rules on psi (eq. 32)
CRITIC_RULES = {
    0.2: "psi < 0.2: alpha restored toward nominal",
    0.35: "0.35 < psi < 0.55, rising: alpha decays",
    0.55: "",
    0.6: "psi > 0.6: alpha = 0.01",
}
"""What each threshold of the critic's rules does (docs/control.md, critic agent)."""


def plot_critic(run: Run) -> Figure:
    """Critic psi with its rule thresholds, the gains alpha1, alpha2 and, when recorded,
    the output error ||(y, dy)||, over time (fig. 3 right, fig. 7 right)."""
    traj, s = run.trajectory, run.steps
    t = traj["t"]
    has_y = "y_norm" in traj
    fig = figure(12, 8 if has_y else 6)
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
    extra = time_decorations(ax_psi, run)
    extra.append(Line2D([], [], color="0.5", lw=0.7, ls="--", label="rule thresholds (eq. 32)"))
    legend(ax_psi, extra, outside=True)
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
    time_decorations(ax_alpha, run)
    legend(ax_alpha, [], outside=True)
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
        time_decorations(ax_y, run)
        legend(ax_y, [], outside=True)
        ax_y.set_ylabel("VHC error [rad, rad/s]")
        ax_y.grid(True, which="both", alpha=0.25)
    axes[-1].set_xlabel("time [s]")
    return fig
