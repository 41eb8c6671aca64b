"""The NLP rows and the fine-grid check of contact robust to a torque box (CasADi, build
time; the option and its exact worst case: rabbit.gait.robust_torque).

At a node of the orbit the reaction under u + d is F + Fu(q) d, with F the orbit's reaction
and Fu = M J_com D^-1 B (rabbit_codegen.contact.stance_reaction_affine, which depends on q
only), so each contact row a . d + b >= 0 holds over the box [lo, hi]^4 iff
b + c sum(a) - r |a|_1 >= 0 (c, r the box's centre and half-width). |a_i| is smoothed to
sqrt(a_i^2 + EPS^2) >= |a_i|, which only tightens the row (by at most 4 r EPS).
"""

from __future__ import annotations

from functools import cache

import casadi as ca
import numpy as np

from rabbit_codegen import contact, vhc, zero_dynamics
from rabbit_codegen.params import ModelParams

from .robust_torque import SEGMENTS, box_bounds, worst_shift

EPS = 1e-4
"""Smoothing of |a| in the NLP [N/(N m)]: at a 100 N m box the rows are tightened <= 0.04 N."""


@cache
def _fu_node(M: int, p: ModelParams) -> ca.Function:
    """(sigma, beta) -> Fu (2 x 4) at the manifold pose of phase sigma."""
    qs = ca.SX.sym("q", 5)
    _, Fu = contact.stance_reaction_affine(qs, ca.SX.zeros(5), ca.SX.zeros(4), p)
    fu = ca.Function("fu", [qs], [ca.vec(Fu)])
    s = ca.SX.sym("sigma")
    beta = ca.SX.sym("beta", 4, M + 1)
    theta_plus, theta_minus = vhc.phase_limits(beta)
    q, _, _ = vhc.manifold(theta_plus + s * (theta_minus - theta_plus), beta)
    return ca.Function("fu_node", [s, beta], [fu(q)])


def _window_nodes(sigma: np.ndarray, window) -> list[int]:
    return [j for j, s in enumerate(sigma) if window[0] - 1e-12 <= s <= window[1] + 1e-12]


def worst_rows(target, p: ModelParams, beta, sigma: np.ndarray, fx, fy, mu: float, fmin: float):
    """(worst F_n - fmin, worst mu F_y - F_x, worst mu F_y + F_x) over the box, at the nodes
    of `sigma` (a row vector of phases) inside the target's window; fx, fy: the orbit's
    reaction on the same nodes (MX rows)."""
    idx = _window_nodes(sigma, target.robust_torque_window)
    sign = target.robust_torque_sign
    lo, hi = box_bounds(target.robust_torque, sign)
    fu = _fu_node(target.M, p).map(len(idx))(ca.DM(sigma[idx]).T, beta)  # 8 x n
    fux = fu[0::2, :]  # dF_x/du_j, j = 0..3
    fuy = fu[1::2, :]
    fx, fy = fx[idx], fy[idx]
    out = []
    for b, a in ((fy - fmin, fuy), (mu * fy - fx, mu * fuy - fux), (mu * fy + fx, mu * fuy + fux)):
        a_sum = ca.sum1(a)
        l1 = ca.sqrt(a_sum**2 + EPS**2) if sign in SEGMENTS else ca.sum1(ca.sqrt(a**2 + EPS**2))
        out.append(b + worst_shift(a_sum, l1, lo, hi, sign))
    return out


def add_rows(rows, target, p: ModelParams, beta, prof: dict, sigma: np.ndarray) -> None:
    """The NLP's rows: normal force >= min + force_margin and the cone at mu - mu_margin,
    for every d in the box, at the optimizer's nodes inside the window."""
    mu = target.mu - target.mu_margin
    fmin = target.min_normal_force + target.force_margin
    fn, f1, f2 = worst_rows(target, p, beta, sigma, prof["fx"], prof["fy"], mu, fmin)
    rows.add(fn, 0.0, np.inf, "robust_torque_normal_force")
    rows.add(f1, 0.0, np.inf, "robust_torque_friction")
    rows.add(f2, 0.0, np.inf, "robust_torque_friction")


@cache
def _check_function(target_key: tuple, M: int, p: ModelParams) -> ca.Function:
    d_max, sign, window, mu, fmin = target_key

    class _T:  # the fields worst_rows reads
        robust_torque, robust_torque_sign, robust_torque_window = d_max, sign, window

    _T.M = M
    B = ca.MX.sym("beta", 4, M + 1)
    nodes = zero_dynamics.node_functions(M, p)
    prof = zero_dynamics.orbit_profile(B, nodes, zero_dynamics.MARGIN_NODES)
    sigma = np.array(prof["sigma"]).ravel()
    fn, f1, f2 = worst_rows(_T, p, B, sigma, prof["fx"], prof["fy"], mu, fmin)
    return ca.Function("robust_check", [B], [ca.mmin(fn), ca.mmin(ca.fmin(f1, f2))])


def check(beta: np.ndarray, target, p: ModelParams) -> tuple[float, float]:
    """(worst F_n - F_min, worst friction row) [N] on the 65-node check at the full mu and
    F_min: both >= 0 when the gait holds contact for every d in the box."""
    key = (
        float(target.robust_torque),
        target.robust_torque_sign,
        tuple(target.robust_torque_window),
        float(target.mu),
        float(target.min_normal_force),
    )
    fn, fr = _check_function(key, beta.shape[1] - 1, p)(beta)
    return float(fn), float(fr)
