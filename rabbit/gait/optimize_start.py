"""Starting points of the nominal gait optimization: a guessed pose and interior columns,
or a committed gait raised to the target's degree, as free data z = (q-, beta_2..beta_{M-1})."""

from __future__ import annotations

import casadi as ca
import numpy as np

from rabbit_codegen import characterization
from rabbit_codegen.params import ModelParams

from .optimize_target import GaitTarget


def initial_pose(p: ModelParams, step: float, torso: float, hip_height: float) -> np.ndarray:
    """The pre-impact pose with both feet `step` [m] apart and the hip midway at `hip_height`."""
    hip = ca.DM([0.5 * step, hip_height])
    q1, q2 = characterization.leg_inverse_kinematics(ca.DM([0, 0]), hip, 1, p)
    q5, q4 = characterization.leg_inverse_kinematics(ca.DM([step, 0]), hip, 1, p)
    return np.array([float(q1), float(q2), torso, float(q4), float(q5)])


def initial_interior(q_minus: np.ndarray, M: int, swing_lift: float = 0.35) -> np.ndarray:
    """Columns between the post- and pre-impact poses, swing knee bent mid-step."""
    beta0 = np.array([q_minus[3], q_minus[2], q_minus[1], q_minus[0]])
    betaM = q_minus[1:5]
    cols = []
    for k in range(2, M):
        s = k / M
        col = (1 - s) * beta0 + s * betaM
        col[3] += swing_lift * 4 * s * (1 - s)
        cols.append(col)
    return np.array(cols).T


def elevate_degree(beta: np.ndarray, M: int) -> np.ndarray:
    """The same Bezier curves written with degree M >= the current one (exact)."""
    beta = np.asarray(beta, dtype=float)
    while beta.shape[1] - 1 < M:
        n = beta.shape[1] - 1
        out = np.empty((beta.shape[0], n + 2))
        out[:, 0], out[:, -1] = beta[:, 0], beta[:, -1]
        for i in range(1, n + 1):
            a = i / (n + 1)
            out[:, i] = a * beta[:, i - 1] + (1 - a) * beta[:, i]
        beta = out
    return beta


def free_data_vector(beta: np.ndarray) -> np.ndarray:
    """The free data z = (q-, beta_2..beta_{M-1}) of the Bezier coefficients beta."""
    M = beta.shape[1] - 1
    q_minus = np.concatenate([[beta[3, 0]], beta[:, M]])
    return np.concatenate([q_minus, beta[:, 2:M].ravel(order="F")])


def free_start(target: GaitTarget, p: ModelParams) -> np.ndarray:
    """A guessed start for `target`: its step and torso (or defaults), swing knee bent."""
    step = target.step_length or 0.5
    torso = target.torso if target.torso is not None else 1.65
    q = initial_pose(p, step, torso, hip_height=0.74 if step <= 0.6 else 0.70)
    return np.concatenate([q, initial_interior(q, target.M).ravel(order="F")])
