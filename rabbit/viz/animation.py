"""Stick-figure animation (GIF) and stroboscopic snapshots of a walking run.

Reads DIR/trajectory.npz (required), DIR/steps.csv and DIR/summary.json (used when
present; see rabbit.results for the formats). The robot is drawn from the generated
kinematics of the run's model (`rabbit.viz.pose`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..model import Model
from ..results import (
    STEPS_FILE,
    SUMMARY_FILE,
    TRAJECTORY_FILE,
    Run,
    load_steps,
    load_summary,
    load_trajectory,
)
from .analysis import step_slices
from .pose import (
    FOOT_SW,
    HIP,
    STANCE_COLOR,
    STANCE_LEG,
    SWING_COLOR,
    SWING_LEG,
    TORSO,
    TORSO_COLOR,
    draw_ground,
    draw_pose,
    hip_velocity_x,
    joint_points,
    load_model,
    stance_foot_x,
    step_lengths_of,
    world_points,
)
from .style import DPI, figure

ANIMATION_FILE = "animation.gif"
SNAPSHOTS_FILE = "snapshots.png"
DEFAULT_STEPS = 6  # steps animated by default (around the first demand change)
MAX_FRAMES = 900  # refuse longer GIFs (30 s at 30 fps): they grow past ~5 MB


def _load_optional(out_dir: Path) -> tuple[dict, dict | None, dict]:
    """(trajectory, steps or None, summary or {}): steps.csv and summary.json may be
    absent, but a present file must be well formed."""
    traj = load_trajectory(out_dir / TRAJECTORY_FILE)
    steps = load_steps(out_dir / STEPS_FILE) if (out_dir / STEPS_FILE).exists() else None
    summary = load_summary(out_dir / SUMMARY_FILE) if (out_dir / SUMMARY_FILE).exists() else {}
    return traj, steps, summary


def _default_steps(
    step: np.ndarray, steps_table: dict | None = None, count: int = DEFAULT_STEPS
) -> tuple[int, int]:
    """The steps to animate by default (inclusive range): around the first change of the
    demand when the run has one (2 steps before it, `count` - 2 from it on), so the gait is
    seen changing; else `count` consecutive steps around the middle of the run."""
    values = np.unique(step)
    first = 0
    if steps_table is not None and "v_desired" in steps_table and len(steps_table["step"]) > 1:
        v = np.asarray(steps_table["v_desired"], dtype=float)
        changed = np.flatnonzero(np.abs(np.diff(v)) > 1e-9)
        if changed.size:
            change_step = int(steps_table["step"][changed[0] + 1])
            first = int(np.searchsorted(values, change_step)) - 2
    if first <= 0:
        first = len(values) // 2 - count // 2
    a = min(max(0, first), max(len(values) - count, 0))
    b = min(len(values), a + count) - 1
    return int(values[a]), int(values[b])


def _step_mask(step: np.ndarray, steps: tuple[int, int]) -> np.ndarray:
    """The samples of steps first..last (inclusive); ValueError when there are none."""
    first, last = steps
    if first > last:
        raise ValueError(f"steps=({first}, {last}): the first step is after the last")
    mask = (step >= first) & (step <= last)
    if mask.sum() < 2:
        present = f"{int(step.min())}..{int(step.max())}"
        raise ValueError(f"steps=({first}, {last}): no samples; the trajectory has steps {present}")
    return mask


def gif_frame_interval(fps: int) -> float:
    """Real-time sampling interval [s] of a GIF written at `fps`.

    GIF delays are whole centiseconds (PillowWriter passes int(1000/fps) ms, Pillow
    truncates to cs), so poses are sampled at that delay to play back in real time.
    """
    if not 1 <= fps <= 50:
        raise ValueError(f"fps must be in 1..50 (GIF frame delays are whole 1/100 s), got {fps}")
    return (int(1000 / fps) // 10) / 100.0


def plot_snapshots(
    run: Run | None = None,
    step: int | None = None,
    interval: float = 0.05,
    *,
    trajectory: Mapping[str, np.ndarray] | None = None,
    model: Model | None = None,
) -> Figure:
    """Stroboscopic view of one step: poses every `interval` seconds overlaid, alpha
    growing with time, plus the hip and swing-foot paths. Default: the middle step.

    Takes a loaded `Run` (rabbit.results.load_run) or a bare `trajectory` dict; the
    step's length, duration and speed come from steps.csv when the run has it. `model`:
    the kinematics (default: summary.json's model, else "rabbit")."""
    if run is None and trajectory is None:
        raise ValueError("plot_snapshots needs a run or a trajectory")
    traj = trajectory if trajectory is not None else run.trajectory
    model = load_model(run.summary if run is not None else {}, model)
    slices = dict(step_slices(traj["step"]))
    if step is None:
        complete = list(slices)[:-1] or list(slices)  # the last one may be unfinished
        step = complete[len(complete) // 2]
    if step not in slices:
        raise ValueError(
            f"step {step} is not in the trajectory (steps {min(slices)}..{max(slices)})"
        )
    sl = slices[step]
    t = traj["t"][sl]
    lengths = step_lengths_of(run.steps) if run is not None else None
    x0 = float(stance_foot_x(traj, model, lengths)[sl][0])
    pts = joint_points(traj["q"][sl], model)
    pts[..., 0] += x0
    times = np.arange(t[0], t[-1] + 1e-9, interval)
    idx = np.unique(np.append(np.searchsorted(t, times).clip(0, len(t) - 1), len(t) - 1))

    xs = pts[..., 0]
    x_min, x_max = xs.min() - 0.25, xs.max() + 0.25
    y_min, y_max = -0.08, pts[..., 1].max() + 0.1
    aspect = (x_max - x_min) / (y_max - y_min)
    fig = figure(float(np.clip(5.5 * aspect + 3.0, 7.0, 16.0)), 6.5)
    ax = fig.subplots()
    draw_ground(ax, x_min, x_max, np.array([x0, x0 + pts[-1, FOOT_SW, 0]]))
    for k, i in enumerate(idx):
        a = 0.15 + 0.85 * k / max(1, len(idx) - 1)
        draw_pose(ax, pts[i], alpha=a, lw=2.4, joints=True)
    ax.plot(pts[:, HIP, 0], pts[:, HIP, 1], color="0.3", lw=0.9, ls="--", label="hip path")
    ax.plot(
        pts[:, FOOT_SW, 0],
        pts[:, FOOT_SW, 1],
        color=SWING_COLOR,
        lw=0.9,
        ls=":",
        label="swing-foot path",
    )
    ax.plot([], [], color=STANCE_COLOR, lw=2.4, label="stance leg")
    ax.plot([], [], color=SWING_COLOR, lw=2.4, label="swing leg")
    ax.plot([], [], color=TORSO_COLOR, lw=2.4, label="torso")
    t0, t1, length = t[0], t[-1], pts[-1, FOOT_SW, 0] - x0  # up to a sample short
    rows = np.flatnonzero(run.steps["step"] == step) if run is not None and run.steps else []
    if len(rows):
        r = rows[0]
        t0, t1 = run.steps["t_start"][r], run.steps["t_impact"][r]
        length = run.steps["step_length"][r]
    speed = length / (t1 - t0) if t1 > t0 else float("nan")
    ax.set_title(
        f"Step {step}: poses every {1000 * interval:.0f} ms (faint → opaque)\n"
        f"t = {t0:.2f}–{t1:.2f} s, step length {length:.3f} m, average speed {speed:.2f} m/s",
        fontsize=10,
    )
    if run is not None:
        fig.suptitle(run.title, fontsize=10)
    ax.set_xlim(x_min, x_max)
    ax.set_ylim(y_min, y_max)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0)
    return fig


def snapshots(
    out_dir: Path, step: int | None = None, interval: float = 0.05, path: Path | None = None
) -> Path:
    """Write the stroboscopic view of one step (`plot_snapshots`) to DIR/snapshots.png."""
    out_dir = Path(out_dir)
    traj, steps_table, summary = _load_optional(out_dir)
    run = Run(out_dir, steps_table or {}, traj, summary)
    fig = plot_snapshots(run, step, interval, model=load_model(summary))
    path = Path(path) if path is not None else out_dir / SNAPSHOTS_FILE
    fig.savefig(path, dpi=DPI)
    return path


def animate(
    out_dir: Path,
    steps: tuple[int, int] | None = None,
    fps: int = 30,
    path: Path | None = None,
    *,
    model: str | Path | Model | None = None,
    dpi: int = 100,
) -> Path:
    """Write a real-time stick-figure GIF of steps `steps` = (first, last), inclusive.

    Default: DEFAULT_STEPS steps around the first demand change (else the middle of the
    run), written to DIR/animation.gif. Ground with footholds, stance leg (blue), swing
    leg (red), torso, joints as dots, the camera following the hip, and a text with time,
    step, hip speed, the step's average speed and the demand. `model` overrides summary.json's model
    (default "rabbit") for the kinematics.
    """
    out_dir = Path(out_dir)
    traj, steps_table, summary = _load_optional(out_dir)
    kinematics = load_model(summary, model)
    dt_frame = gif_frame_interval(fps)
    step_of = traj["step"]
    if steps is None:
        steps = _default_steps(step_of, steps_table)
    mask = _step_mask(step_of, steps)

    t_all = traj["t"]
    sel = np.flatnonzero(mask)
    t = t_all[sel]
    frame_times = np.arange(t[0], t[-1] + 1e-9, dt_frame)
    if len(frame_times) > MAX_FRAMES:
        raise ValueError(
            f"steps={steps} last {t[-1] - t[0]:.1f} s = {len(frame_times)} frames at {fps} fps "
            f"(at most {MAX_FRAMES}); choose fewer steps"
        )
    frames = sel[np.searchsorted(t, frame_times).clip(0, len(t) - 1)]
    lengths = step_lengths_of(steps_table)
    pts = world_points(traj, kinematics, lengths)
    v_hip = hip_velocity_x(traj["q"][frames], traj["dq"][frames], kinematics)
    v_step = {}
    if steps_table is not None:
        v_step = dict(zip(steps_table["step"].tolist(), steps_table["v_actual"].tolist()))
    v_des = traj.get("v_desired")
    tau = traj.get("tau_dist")
    footholds = np.unique(np.round(stance_foot_x(traj, kinematics, lengths)[sel], 9))
    footholds = np.append(footholds, pts[sel[-1], FOOT_SW, 0])

    height = float(pts[sel][..., 1].max()) + 0.32  # room above the head for the text box
    fig = figure(8, 4.5)
    fig.set_dpi(dpi)
    fig.set_layout_engine("none")
    box = (0.01, 0.01, 0.98, 0.92)  # axes in figure fractions
    ax = fig.add_axes(box)
    # equal aspect: the x span that fills the axes box for the y span
    half_width = 0.5 * (height + 0.12) * (box[2] * 8) / (box[3] * 4.5)
    ax.set_aspect("equal")
    ax.set_ylim(-0.12, height)
    x_lo = pts[sel][..., 0].min() - half_width
    x_hi = pts[sel][..., 0].max() + half_width
    draw_ground(ax, x_lo, x_hi, footholds)
    # no axes (their ticks move with the camera and cost most of a frame): a ruler on the
    # ground instead, ticks every 0.25 m and labels every metre
    ax.set_axis_off()
    marks = np.arange(np.floor(x_lo * 4) / 4, x_hi + 0.25, 0.25)
    big = np.isclose(marks, np.round(marks))
    tick_x = np.repeat(marks, 3)
    tick_y = np.tile([0.0, -0.03, np.nan], len(marks))
    tick_y[1::3] = np.where(big, -0.05, -0.025)
    ax.plot(tick_x, tick_y, color="0.35", lw=0.8, zorder=1)
    for x in marks[big]:
        ax.text(
            x, -0.065, f"{x:.0f} m", ha="center", va="top", fontsize=7, color="0.3", clip_on=True
        )
    name = summary.get("scenario", out_dir.name) if summary else out_dir.name
    fig.suptitle(f"{name}: steps {steps[0]}–{steps[1]} (real time)", fontsize=10, y=0.985)
    lines = draw_pose(ax, pts[frames[0]], lw=3.0)
    legend = [
        Line2D([], [], color=STANCE_COLOR, lw=3, label="stance leg"),
        Line2D([], [], color=SWING_COLOR, lw=3, label="swing leg"),
        Line2D([], [], color=TORSO_COLOR, lw=3, label="torso"),
        Line2D([], [], color="0.4", lw=0.8, ls="--", label="hip, last 1 s"),
    ]
    ax.legend(handles=legend, loc="upper right", fontsize=7, framealpha=0.85)
    (trail,) = ax.plot([], [], color="0.4", lw=0.8, ls="--", zorder=2)
    text = ax.text(
        0.01,
        0.97,
        "",
        transform=ax.transAxes,
        va="top",
        family="monospace",
        fontsize=8,
        bbox=dict(fc="white", ec="0.7", alpha=0.85),
    )
    trail_samples = int(round(1.0 / max(np.median(np.diff(t)), 1e-6))) if len(t) > 1 else 1

    def update(i: int, v: float) -> None:
        p = pts[i]
        for line, idx in zip(lines[:3], (STANCE_LEG, SWING_LEG, TORSO)):
            line.set_data(p[idx, 0], p[idx, 1])
        lines[3].set_data(p[:, 0], p[:, 1])
        a = max(sel[0], i - trail_samples)
        trail.set_data(pts[a : i + 1, HIP, 0], pts[a : i + 1, HIP, 1])
        hip_x = p[HIP, 0]
        ax.set_xlim(hip_x - half_width, hip_x + half_width)
        k = int(step_of[i])
        info = f"t = {t_all[i]:7.3f} s   step {k}\nv_hip = {v:5.2f} m/s"
        if k in v_step:
            info += f"   step avg {v_step[k]:4.2f} m/s"
        if v_des is not None:
            info += f"   demand {v_des[i]:4.2f} m/s"
        if tau is not None and np.any(tau[i] != 0):
            info += "\nDISTURBANCE " + " ".join(f"{x:+.0f}" for x in tau[i]) + " N m"
        text.set_text(info)

    path = Path(path) if path is not None else out_dir / ANIMATION_FILE
    writer = PillowWriter(fps=fps)
    with writer.saving(fig, path, dpi):  # one draw per frame (FuncAnimation draws twice)
        for i, v in zip(frames, v_hip):
            update(int(i), float(v))
            writer.grab_frame()
    return path


__all__ = [
    "ANIMATION_FILE",
    "SNAPSHOTS_FILE",
    "animate",
    "gif_frame_interval",
    "plot_snapshots",
    "snapshots",
]
