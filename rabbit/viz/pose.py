"""The robot's points from the generated kinematics (`rabbit.Model`), in the world frame,
and how a pose is drawn.

`Model.kinematics(q)` gives knee_st, hip, head, knee_sw and foot_sw relative to the
stance foot (docs/control.md). The trajectory's q is relative to the current stance foot,
and the legs swap at every impact; the world x of the stance foot is the
``stance_foot_x`` array when recorded, otherwise it is accumulated over the steps
(`reconstruct_stance_foot_x`): the new stance foot lands where the swing foot was at the
last sample before the step index changes.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np
from matplotlib.artist import Artist
from matplotlib.axes import Axes

from ..model import Model

POINTS = ("stance_foot", "knee_st", "hip", "head", "knee_sw", "foot_sw")
"""Rows of `joint_points`: the stance foot (the origin), then `Model.kinematics`' keys."""
STANCE_FOOT, KNEE_ST, HIP, HEAD, KNEE_SW, FOOT_SW = range(len(POINTS))
STANCE_LEG = [STANCE_FOOT, KNEE_ST, HIP]
SWING_LEG = [HIP, KNEE_SW, FOOT_SW]
TORSO = [HIP, HEAD]

STANCE_COLOR = "tab:blue"
SWING_COLOR = "tab:red"
TORSO_COLOR = "0.15"


def load_model(summary: Mapping, model: str | Path | Model | None = None) -> Model:
    """`model` (a Model, a built-in name or a TOML file), else summary.json's ``model``,
    else "rabbit"."""
    if isinstance(model, Model):
        return model
    name = model if model is not None else summary.get("model", "rabbit")
    if not isinstance(name, (str, Path)):
        name = "rabbit"
    return Model.load(name)


def joint_points(q: np.ndarray, model: Model) -> np.ndarray:
    """Points (..., 6, 2) of the robot relative to its stance foot, for q of shape (..., 5),
    in `POINTS` order, from the generated kinematics (one call per pose)."""
    q = np.asarray(q, dtype=float)
    flat = q.reshape(-1, 5)
    pts = np.zeros((len(flat), len(POINTS), 2))
    for i, qi in enumerate(flat):
        kin = model.kinematics(qi)
        for j, name in enumerate(POINTS[1:], start=1):
            pts[i, j] = kin[name]
    return pts.reshape(q.shape[:-1] + pts.shape[1:])


def swing_foot_x(q: np.ndarray, model: Model) -> np.ndarray:
    """x of the swing foot relative to the stance foot (the step length at impact)."""
    return joint_points(q, model)[..., FOOT_SW, 0]


def hip_velocity_x(q: np.ndarray, dq: np.ndarray, model: Model) -> np.ndarray:
    """Forward velocity of the hip [m/s] from the generated `Model.swing_foot`.

    With the swing leg folded back along the stance leg (q4 = q2 + pi, q5 = q1 + pi) the
    swing foot is at hip + (hip - stance foot) = 2 hip, and its velocity is twice the
    hip's: exact, for any q (both legs have the same links).
    """
    q = np.asarray(q, dtype=float)
    dq = np.asarray(dq, dtype=float)
    folded_q = np.concatenate([q[..., :3], q[..., 1::-1] + np.pi], axis=-1).reshape(-1, 5)
    folded_dq = np.concatenate([dq[..., :3], dq[..., 1::-1]], axis=-1).reshape(-1, 5)
    v = np.array([model.swing_foot(a, b)[1][0] for a, b in zip(folded_q, folded_dq)])
    return 0.5 * v.reshape(q.shape[:-1])


def reconstruct_stance_foot_x(
    step: np.ndarray,
    q: np.ndarray,
    model: Model,
    x0: float = 0.0,
    step_lengths: Mapping[int, float] | None = None,
) -> np.ndarray:
    """World x of the stance foot at each sample, accumulated over the steps.

    At each sample i where the step index changes, the new stance foot is the old one plus
    the swing-foot x of sample i - 1 (the last pose before the impact). That pose is up to
    one sample before the impact, so each step comes out short by the swing foot's travel
    in that time (a few mm at 1 ms); `step_lengths` (step index -> step length, as in
    steps.csv) replaces it by the exact length for the steps it names.
    """
    step = np.asarray(step)
    q = np.asarray(q, dtype=float)
    x = np.full(step.shape, float(x0))
    for i in np.flatnonzero(np.diff(step) != 0) + 1:
        length = None if step_lengths is None else step_lengths.get(int(step[i - 1]))
        if length is None or not np.isfinite(length):
            length = swing_foot_x(q[i - 1], model)
        x[i:] += length
    return x


def stance_foot_x(
    trajectory: Mapping[str, np.ndarray],
    model: Model,
    step_lengths: Mapping[int, float] | None = None,
) -> np.ndarray:
    """The recorded ``stance_foot_x`` if present, else `reconstruct_stance_foot_x`."""
    if "stance_foot_x" in trajectory:
        return np.asarray(trajectory["stance_foot_x"], dtype=float)
    return reconstruct_stance_foot_x(
        trajectory["step"], trajectory["q"], model, step_lengths=step_lengths
    )


def world_points(
    trajectory: Mapping[str, np.ndarray],
    model: Model,
    step_lengths: Mapping[int, float] | None = None,
) -> np.ndarray:
    """Points (n, 6, 2) of the robot in the world frame (see `joint_points`)."""
    pts = joint_points(trajectory["q"], model)
    pts[..., 0] += stance_foot_x(trajectory, model, step_lengths)[:, None]
    return pts


def step_lengths_of(steps: Mapping[str, np.ndarray] | None) -> dict[int, float] | None:
    """step index -> step length from a loaded steps.csv (None without one)."""
    if not steps or "step_length" not in steps:
        return None
    return dict(zip(steps["step"].tolist(), steps["step_length"].tolist()))


# ---------------------------------------------------------------- drawing


def draw_ground(ax: Axes, x_min: float, x_max: float, footholds: np.ndarray) -> None:
    """The ground line, the soil below it and the footholds (triangles)."""
    ax.axhline(0.0, color="0.3", lw=1.2, zorder=1)
    ax.fill_between([x_min, x_max], -0.2, 0.0, color="0.88", zorder=0, lw=0)
    ax.plot(
        footholds, np.zeros_like(footholds), ls="none", marker="^", ms=5, color="0.45", zorder=1
    )


def draw_pose(
    ax: Axes, points: np.ndarray, alpha: float = 1.0, lw: float = 3.0, joints: bool = True
) -> list[Artist]:
    """Draw one pose (6 world points, `joint_points` order); returns the artists."""
    artists = []
    for idx, color in ((STANCE_LEG, STANCE_COLOR), (SWING_LEG, SWING_COLOR), (TORSO, TORSO_COLOR)):
        (line,) = ax.plot(
            points[idx, 0],
            points[idx, 1],
            color=color,
            lw=lw,
            alpha=alpha,
            solid_capstyle="round",
            zorder=3,
        )
        artists.append(line)
    if joints:
        (dots,) = ax.plot(
            points[:, 0],
            points[:, 1],
            ls="none",
            marker="o",
            ms=lw + 1.5,
            color="black",
            alpha=alpha,
            zorder=4,
        )
        artists.append(dots)
    return artists
