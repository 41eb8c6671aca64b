"""characterization.png: the characterization parameters beta_c per step (figs. 4, 6 right)."""

from __future__ import annotations

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from ..results import Run
from .analysis import step_phase
from .style import at_least_span, figure, legend, step_decorations


def _at_impacts(ax, steps: dict, column: str, color: str, label: str) -> None:
    """steps.csv's `column` at each impact (open circles, mid-step on the step axis)."""
    ax.plot(
        steps["step"] + 0.5,
        steps[column],
        ls="none",
        marker="o",
        ms=3.5,
        mfc="none",
        color=color,
        label=label,
    )


def _beta_c_columns(run: Run) -> dict[str, int]:
    """Which column of trajectory beta_c holds which knob (2 columns: torso, step length)."""
    beta = run.trajectory.get("beta_c")
    if beta is None:
        return {}
    if beta.shape[1] == 2:
        return {"torso": 0, "step_length": 1}
    return {run.knobs[0]: 0}


def _step_axis(run: Run) -> np.ndarray:
    """Every sample's place on the step axis of speed.png: step k spans k - 0.5 .. k + 0.5
    (its start to its impact); samples of an unfinished step are NaN (not drawn)."""
    return run.trajectory["step"] - 0.5 + step_phase(run)


def plot_characterization(run: Run) -> Figure:
    """The characterization parameters beta_c against the step (figs. 4, 6 right; the axis of
    speed.png): the pace knob of a family, the torso angle (with its forward lean in degrees)
    and the step length (commanded when it is a knob, measured always)."""
    traj, s = run.trajectory, run.steps
    columns = _beta_c_columns(run)
    pace = traj.get("pace")
    has_pace = pace is not None and np.isfinite(pace).any()
    fig = figure(12, 9.5 if has_pace else 6.5)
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
    _at_impacts(ax_torso, s, "torso", "darkgreen", "at each impact (steps.csv)")
    extra = step_decorations(ax_torso, run)
    legend(ax_torso, extra, outside=True, anchor_x=1.1)  # beside the lean axis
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
            _at_impacts(ax_len, s, "step_length_c", "saddlebrown", "$\\beta_c$ at each impact")
    ax_len.plot(
        s["step"] + 0.5,
        s["step_length"],
        ls="none",
        marker="x",
        ms=4,
        color="0.25",
        label="measured (swing-foot x at impact)",
    )
    step_decorations(ax_len, run)
    legend(ax_len, [], outside=True)
    at_least_span(ax_len, 0.01)
    at_least_span(ax_torso, 0.02)
    ax_len.set_ylabel("step length [m]")
    ax_len.set_xlabel("step (as in speed.png: step k spans k - 0.5 .. k + 0.5, impacts at k + 0.5)")
    ax_len.set_title(f"Step length ({knob_text})", fontsize=10)
    ax_len.grid(True, alpha=0.3)
    return fig


def _plot_pace(ax: Axes, run: Run) -> None:
    """The gait-family knob: pace [m/s] (F at zero offsets equals the pace at every member)."""
    traj, s = run.trajectory, run.steps
    ax.plot(
        _step_axis(run), traj["pace"], color="tab:purple", lw=1.4, label="pace knob (control rate)"
    )
    if "pace" in s:
        _at_impacts(ax, s, "pace", "indigo", "at each impact (steps.csv)")
    extra = step_decorations(ax, run)
    legend(ax, extra, outside=True, anchor_x=1.1)
    at_least_span(ax, 0.02)
    ax.set_ylabel("pace [m/s]")
    ax.grid(True, alpha=0.3)
