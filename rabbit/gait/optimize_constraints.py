"""The constraints of the nominal gait NLP (rabbit.gait.optimize_problem).

`gait_rows`: the hard NLP's rows (speed target, contact validity with margins on the
optimizer's grid, torque, shape), each with its bounds and group name; `elastic_nlp`: the
same rows with every soft group relaxed at a price (always feasible); `phase1_rows`: the
rows of the start search (a shape with a periodic orbit, no square roots).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from rabbit_codegen import vhc, zero_dynamics
from rabbit_codegen.model_calls import model_calls
from rabbit_codegen.params import ModelParams

from . import optimize_robust
from .optimize_target import GaitTarget

ZETA_START = 20.0
"""Least zeta on the speed nodes of a phase-1 start."""
HARD_GROUPS = ("guard", "torso", "step")
"""Groups the elastic NLP never relaxes."""
GROUP_SCALES = {
    "speed": 0.05,
    "delta2": 0.05,
    "W_minus": 10.0,
    "zeta": 10.0,
    "clearance": 0.01,
    "clearance_mid": 0.01,
    "normal_force": 50.0,
    "friction": 50.0,
    "robust_normal_force": 50.0,
    "robust_friction": 50.0,
    "robust_torque_normal_force": 50.0,
    "robust_torque_friction": 50.0,
    "impulse": 1.0,
    "impulse_friction": 1.0,
    "liftoff": 0.05,
    "transversal": 0.05,
    "torque": 50.0,
    "phase_span": 0.1,
    "hip_height": 0.02,
    "knee": 0.05,
    "shape": 0.1,
}
"""Scale of one unit of slack per group in the elastic NLP (default 0.1)."""


class Rows:
    """Constraint rows with their bounds and group names, in the order added."""

    def __init__(self) -> None:
        self.g: list = []
        self.lbg: list[float] = []
        self.ubg: list[float] = []
        self.groups: list[str] = []

    def add(self, expr, lo: float, hi: float, name: str = "") -> None:
        """Append the entries of `expr`, each bounded by [lo, hi], to group `name`."""
        self.g.append(ca.vec(expr))
        n = self.g[-1].shape[0]
        self.lbg.extend([lo] * n)
        self.ubg.extend([hi] * n)
        self.groups.extend([name or f"g{len(self.g)}"] * n)

    def expr(self):
        """All rows as one column."""
        return ca.vertcat(*self.g)


def _grid_indices(prof: dict, N: int) -> tuple[list[int], list[int]]:
    """The profile nodes strictly inside the step and those in its middle half."""
    sig = _sigma(prof)
    interior_idx = [j for j in range(N + 1) if 0 < sig[j] < 1]
    mid_idx = [j for j in range(N + 1) if 0.25 <= sig[j] <= 0.75]
    return interior_idx, mid_idx


def _sigma(prof: dict) -> np.ndarray:
    return (
        np.asarray(prof["sigma"]).ravel()
        if not isinstance(prof["sigma"], ca.DM)
        else np.array(prof["sigma"]).ravel()
    )


def gait_rows(
    target: GaitTarget, p: ModelParams, nodes, q_minus, beta, hzd: dict, prof: dict
) -> tuple[Rows, int]:
    """The hard NLP's rows and the index of its speed row."""
    M, N = target.M, target.nodes
    ph = prof["hzd"]
    rows = Rows()
    add = rows.add
    hip, foot = model_calls(p).joints(q_minus)
    add(foot[1], 0, 0, "guard")
    add(hip[1], target.min_hip_height, math.inf, "hip_height")
    add(hzd["speed"], target.speed, target.speed, "speed")
    speed_index = len(rows.lbg) - 1
    if target.torso is not None:
        add(q_minus[2], target.torso, target.torso, "torso")
    elif target.torso_range is not None:
        add(q_minus[2], *target.torso_range, "torso_range")
    if target.step_length is not None:
        add(foot[0], target.step_length, target.step_length, "step")
    else:
        add(foot[0], 0.25, 0.9, "step")
    add(hzd["delta2"], 0.01, target.delta2_max, "delta2")
    add(ph["W_minus"], 1.0, math.inf, "W_minus")
    add(ph["zeta"], 5.0, math.inf, "zeta")
    interior_idx, mid_idx = _grid_indices(prof, N)
    fy, fx = prof["fy"], prof["fx"]
    add(prof["foot_y"][interior_idx], 0.0, math.inf, "clearance")
    add(
        prof["foot_y"][mid_idx],
        target.min_clearance_mid + target.clearance_margin,
        math.inf,
        "clearance_mid",
    )
    add(fy, target.min_normal_force + target.force_margin, math.inf, "normal_force")
    mu = target.mu - target.mu_margin
    mu_stance = min(mu, target.stance_friction_max or mu)
    add(mu_stance * fy - fx, 0, math.inf, "friction")
    add(mu_stance * fy + fx, 0, math.inf, "friction")
    if target.robust_speed > 0:
        # Off the orbit, on the manifold: a speed (1 + e) times the orbit's is zeta times
        # (1 + e)^2. The reaction is affine in zeta (q'' is), and the cone is linear in
        # the reaction, so holding it at both ends holds it over the whole interval.
        sig_row = ca.DM(_sigma(prof)).T
        for factor in ((1 + target.robust_speed) ** 2, (1 - target.robust_speed) ** 2):
            _, _, rfx, rfy, _ = nodes.orbit.map(N + 1)(sig_row, beta, factor * ph["zeta"].T)
            add(rfy, target.min_normal_force, math.inf, "robust_normal_force")
            add(mu * rfy - rfx, 0, math.inf, "robust_friction")
            add(mu * rfy + rfx, 0, math.inf, "robust_friction")
    if target.robust_torque > 0:  # u + d, d in a box: exact worst case (optimize_robust)
        optimize_robust.add_rows(rows, target, p, beta, prof, _sigma(prof))
    imp = ph["impulse"]
    add(imp[1], 0.0, math.inf, "impulse")
    add(mu * imp[1] - imp[0], 0, math.inf, "impulse_friction")
    add(mu * imp[1] + imp[0], 0, math.inf, "impulse_friction")
    add(ph["liftoff"][1], 0.02, math.inf, "liftoff")
    add(ph["foot_vy"], -math.inf, -0.05, "transversal")
    add(prof["torque"], -target.torque_limit, target.torque_limit, "torque")
    theta_plus, theta_minus = vhc.phase_limits(beta)
    add(theta_minus - theta_plus, 0.1, math.inf, "phase_span")
    for k in range(M + 1):
        theta_k = theta_plus + k / M * (theta_minus - theta_plus)
        add(theta_k - beta[0, k], target.knee_bend_min, math.inf, "knee")
        add(beta[3, k] - beta[2, k], target.knee_bend_min, math.inf, "knee")
    width = ca.DM(
        [target.leg_deviation, target.torso_deviation, target.leg_deviation, target.leg_deviation]
    )
    for k in range(1, M):
        deviation = beta[:, k] - ((1 - k / M) * beta[:, 0] + (k / M) * beta[:, M])
        add(deviation + width, 0, math.inf, "shape")
        add(width - deviation, 0, math.inf, "shape")
    return rows, speed_index


def elastic_nlp(rows: Rows, g, z, z_ref, cost) -> tuple[dict, int]:
    """The elastic NLP of the hard one (rows `rows`, their column `g`, variables z, parameter
    z_ref, cost) and its number of slacks: every soft row may be violated at a price rho
    (the NLP's first parameter) per scaled unit, so it is always feasible."""
    groups = rows.groups
    scale = np.array([GROUP_SCALES.get(name, 0.1) for name in groups])
    soft = np.array([name not in HARD_GROUPS for name in groups])
    n_soft = int(soft.sum())
    slack = ca.MX.sym("s", 2 * n_soft)
    rho = ca.MX.sym("rho")
    # sparse: each slack enters one row, so the Jacobian's slack columns colour into few
    # directions (a dense matrix of zeros made every row depend on every slack)
    rows_soft = np.flatnonzero(soft)
    pattern = ca.Sparsity.triplet(len(groups), n_soft, rows_soft.tolist(), list(range(n_soft)))
    spread = ca.DM(pattern, scale[soft].tolist())
    relaxed = g + ca.mtimes(spread, slack[:n_soft] - slack[n_soft:])
    nlp = {
        "x": ca.vertcat(z, slack),
        "p": ca.vertcat(rho, z_ref),
        "f": cost + rho * ca.sum1(slack),
        "g": relaxed,
    }
    return nlp, 2 * n_soft


def phase1_rows(
    target: GaitTarget, p: ModelParams, q_minus, beta, hzd: dict, prof: dict
) -> tuple[list, list[float], list[float]]:
    """Phase 1's rows and bounds: the guard, the torso and step targets, an orbit with
    dtheta/dt > 0 throughout (zeta >= ZETA_START), clearance mid-step, bent knees."""
    M = target.M
    _, foot = model_calls(p).joints(q_minus)
    _, mid_idx = _grid_indices(prof, target.nodes)
    theta_plus, theta_minus = vhc.phase_limits(beta)
    g1 = [
        foot[1],
        q_minus[2] - (target.torso if target.torso is not None else q_minus[2]),
        foot[0] - (target.step_length if target.step_length is not None else foot[0]),
        hzd["delta2"],
        hzd["W_minus"],
        hzd["zeta"],
        prof["foot_y"][mid_idx].T,
    ]
    lb1 = (
        [0, 0, 0, 0.01, 1.0]
        + [ZETA_START] * (zero_dynamics.SPEED_NODES + 1)
        + [0.02] * len(mid_idx)
    )
    ub1 = (
        [0, 0, 0, target.delta2_max, math.inf]
        + [math.inf] * (zero_dynamics.SPEED_NODES + 1)
        + [math.inf] * len(mid_idx)
    )
    for k in range(M + 1):
        theta_k = theta_plus + k / M * (theta_minus - theta_plus)
        g1 += [theta_k - beta[0, k], beta[3, k] - beta[2, k]]
        lb1 += [target.knee_bend_min] * 2
        ub1 += [math.inf] * 2
    g1.append(theta_minus - theta_plus)
    lb1.append(0.1)
    ub1.append(math.inf)
    return g1, lb1, ub1
