"""Virtual holonomic constraints y = h0(q) - h_d(sigma(theta), beta) and their Lie derivatives.

h0(q) = (q2, q3, q4, q5), phase theta = q1, sigma = (theta - theta+)/(theta- - theta+),
beta the 4 x (M+1) Bezier coefficients (rows q2..q5). Impact invariance (docs/gaits.md,
"Impact-invariant Bezier VHCs") fixes theta+ = beta[3, M], theta- = beta[3, 0] and the
columns beta_0, beta_1 from the pre-impact pose; the free data of a gait are that pose and
the columns beta_2..beta_{M-1}.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from . import dynamics
from .bezier import bezier_with_derivatives
from .model_calls import model_calls
from .params import ModelParams

MIN_PHASE_SPAN = 1e-6
"""|theta- - theta+| below this [rad] is floored (sign kept): such a gait is invalid anyway
(reason theta_dot_zero), and its generated functions must stay finite."""


def phase_span(theta_plus, theta_minus):
    """theta- - theta+, floored in magnitude at MIN_PHASE_SPAN so no division gives NaN."""
    span = theta_minus - theta_plus
    return ca.if_else(ca.fabs(span) < MIN_PHASE_SPAN, MIN_PHASE_SPAN, span)


def phase_limits(beta):
    """(theta+, theta-) of an impact-invariant beta."""
    M = beta.shape[1] - 1
    return beta[3, M], beta[3, 0]


def desired(theta, beta, *, clip: bool = True):
    """h_d(theta) and its first two derivatives with respect to theta.

    clip: sigma is clipped to [0, 1], h_d held constant outside and its
    derivatives zero there, so that L_f y = d/dt y everywhere.
    """
    theta_plus, theta_minus = phase_limits(beta)
    span = phase_span(theta_plus, theta_minus)
    s = (theta - theta_plus) / span
    if not clip:
        h, dh, ddh = bezier_with_derivatives(beta, s)
        return h, dh / span, ddh / span**2
    inside = ca.logic_and(s >= 0, s <= 1)
    h, dh, ddh = bezier_with_derivatives(beta, ca.fmin(ca.fmax(s, 0), 1))
    return h, inside * dh / span, inside * ddh / span**2


def manifold(theta, beta):
    """q = Phi(theta), Phi'(theta), Phi''(theta) on the constraint manifold."""
    h, dh, ddh = desired(theta, beta, clip=False)
    return ca.vertcat(theta, h), ca.vertcat(1, dh), ca.vertcat(0, ddh)


def outputs(q, beta):
    """y = h0(q) - h_d(theta) (4x1)."""
    return q[1:5] - desired(q[0], beta)[0]


def output_jacobian(q, beta):
    """dy/dq = [-h_d'(theta), I_4] (4x5)."""
    return ca.horzcat(-desired(q[0], beta)[1], ca.SX.eye(4))


def lie_derivatives(q, dq, beta, p: ModelParams) -> dict:
    """y, L_f y, L_f^2 y and L_g L_f y for D ddq + C dq + G = B u (relative degree 2)."""
    y = outputs(q, beta)
    H = output_jacobian(q, beta)
    dy = H @ dq
    calls = model_calls(p)
    D = calls.mass_matrix(q)
    drift = ca.solve(D, -calls.bias(q, dq))
    gain = ca.solve(D, ca.DM(dynamics.input_matrix()))
    Lf2y = ca.jacobian(dy, q) @ dq + H @ drift
    LgLfy = H @ gain
    return {"y": y, "dy": dy, "Lf2y": Lf2y, "LgLfy": LgLfy}


def invariant_coefficients(q_minus, interior, p: ModelParams):
    """Full impact-invariant beta (4 x (M+1)) from the pre-impact pose and the interior columns.

    Corrected eq. 18-19: beta_M = q-_{2..5}; theta+ = q-_5; beta_0 = (q-_4, q-_3, q-_2, q-_1);
    beta_1 = beta_0 + (theta- - theta+)/M * dq+_{2..5} / dq+_1 with
    dq- = (1, M (beta_M - beta_{M-1}) / (theta- - theta+)) and dq+ = R Delta(q-) dq-.
    """
    M = interior.shape[1] + 2
    theta_minus = q_minus[0]
    theta_plus = q_minus[4]
    beta_M = q_minus[1:5]
    beta_Mm1 = interior[:, -1]
    span = phase_span(theta_plus, theta_minus)
    dq_minus = ca.vertcat(1, M * (beta_M - beta_Mm1) / span)
    dq_plus = model_calls(p).impact(q_minus, dq_minus)[1]
    beta_0 = ca.vertcat(q_minus[3], q_minus[2], q_minus[1], q_minus[0])
    beta_1 = beta_0 + span / M * dq_plus[1:5] / dq_plus[0]
    return ca.horzcat(beta_0, beta_1, interior, beta_M)


def free_data(beta) -> tuple:
    """(q-, interior columns) of a full beta: the inverse of invariant_coefficients."""
    M = beta.shape[1] - 1
    if isinstance(beta, np.ndarray):
        return np.concatenate([[beta[3, 0]], beta[:, M]]), beta[:, 2:M]
    return ca.vertcat(beta[3, 0], beta[:, M]), beta[:, 2:M]
