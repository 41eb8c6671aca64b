"""Contact and disturbance pieces for robust walking (issue 19): the stance reaction affine
in the torque, the generalized momentum of the momentum observer, and the sliding
(Coulomb) stance foot.

Stuck stance foot (the pinned model of dynamics.py):

    D(q) ddq + h(q, dq) = B (u + tau_dist),   F = M (p_com'' + (0, g)),

F = (F_x, F_y) the ground reaction on the robot at the stance foot (rabbit_stance_force's
convention: F_x tangential, positive forward; F_y normal, positive pushing up). ddq is affine
in u, p_com'' is affine in ddq, so F = F0 + Fu u exactly, with
Fu = M J_com D^-1 B and F0 the reaction at u = 0 (tau_dist included).

Generalized momentum (De Luca and Mattone, 2003): p = D(q) dq, and along the stuck dynamics
dp/dt = dD/dt dq + D ddq = B (u + tau_dist) + n(q, dq), n = dD/dt dq - h = C^T dq - G.

Sliding stance foot: the 7 coordinates (q, x_f, y_f), the foot at (x_f, y_f) and every
point at (x_f, y_f) + r(q), r the stance-foot-relative position of dynamics.py. The foot
stays on the ground (y_f = 0: the normal force F_n is its multiplier) and Coulomb kinetic
friction gives F_x = -mu s F_n, s = sign(dx_f). With z = (ddq, ddx_f):

    D6(q) z + h6(q, dq) = B6 (u + tau_dist) + e6 F_x     (rows of q and x_f)
    a(q)^T z + h7(q, dq) = F_n - M g + M g               (row of y_f; see sliding_dynamics)

D6 is the mass matrix of the robot free to translate horizontally (symmetric positive
definite), solved once by LDL^T for two right-hand sides.
"""

from __future__ import annotations

import casadi as ca

from . import dynamics
from .constants import N_DOF, RELATIVE_ANGLES, input_matrix
from .kinematics import center_of_mass, link_coms, link_inertias, link_masses
from .linalg import ldl_factor, ldl_substitute
from .params import ModelParams

# ---------------------------------------------------------------- stance reaction affine in u


def stance_reaction_affine(q, dq, tau_dist, p: ModelParams):
    """(F0, Fu): the stuck stance reaction F = F0 + Fu u (2, 2x4) under the forward dynamics.

    With J = dp_com/dq and a = dJ/dt dq: F = M (J ddq + a + (0, g)) and
    ddq = D^-1 (B (u + tau_dist) - h). One LDL^T of D and two solves, Y = D^-1 J^T, give
    Fu = M Y^T B and F0 = M (Y^T (B tau_dist - h) + a + (0, g)).
    """
    B = ca.DM(input_matrix())
    com = center_of_mass(q, p)
    J = ca.jacobian(com, q)
    a = ca.jacobian(J @ dq, q) @ dq
    L, d = ldl_factor(dynamics.mass_matrix(q, p))
    Y = ca.horzcat(*[ldl_substitute(L, d, J[k, :].T) for k in range(2)])
    M = p.total_mass
    F0 = M * (Y.T @ (B @ tau_dist - dynamics.bias(q, dq, p)) + a + ca.vertcat(0, p.gravity))
    Fu = M * (Y.T @ B)
    return F0, Fu


# ---------------------------------------------------------------- generalized momentum


def generalized_momentum(q, dq, p: ModelParams):
    """p = D(q) dq [kg m^2/s]; its sum 1^T p is xi2, the angular momentum about the foot."""
    return dynamics.mass_matrix(q, p) @ dq


def momentum_rate_free(q, dq, p: ModelParams):
    """n(q, dq) = dD/dt dq - h(q, dq) = (d(D dq)/dq) dq - h: dp/dt = B (u + tau_dist) + n."""
    D = dynamics.mass_matrix(q, p)
    return ca.jacobian(D @ dq, q) @ dq - dynamics.bias(q, dq, p)


def slide_direction(q, p: ModelParams):
    """c(q) = D_f[0:5, 5] = M (dx_com/dq)^T [kg m]: the q rows of the floating mass matrix's
    x_f column. With the stance foot accelerating at ddx_f, the q rows of the floating
    dynamics read D ddq + c ddx_f + h = B (u + tau_dist), so the pinned model's momentum
    residual then holds -c ddx_f besides B tau_dist; 1^T c = -M y_com != 0, while 1^T B = 0."""
    return floating_mass_matrix(q, p)[:N_DOF, N_DOF]


# ---------------------------------------------------------------- sliding stance foot


def floating_mass_matrix(q, p: ModelParams):
    """D_f(q) (7x7) of the unpinned robot in (q, x_f, y_f), the stance foot at (x_f, y_f)."""
    Df = ca.SX.zeros(N_DOF + 2, N_DOF + 2)
    for i, (m, inertia, com) in enumerate(zip(link_masses(p), link_inertias(p), link_coms(q, p))):
        J = ca.horzcat(ca.jacobian(com, q), ca.SX.eye(2))
        Df += m * (J.T @ J)
        Df[i, i] += inertia
    if p.reflected_inertia:
        Df[:N_DOF, :N_DOF] += p.reflected_inertia * ca.DM(RELATIVE_ANGLES.T @ RELATIVE_ANGLES)
    return Df


def floating_bias(q, dq, p: ModelParams):
    """h_f = C_f dq_f + G_f (7) at dx_f = dy_f = 0.

    D_f depends on q only (translation invariance), and the velocity-product terms in the
    foot velocities cancel (d^2 p_com / dq_i dq_j is symmetric), so h_f does not depend on
    (dx_f, dy_f): a foot gliding at constant velocity is an inertial frame.
    """
    Df = floating_mass_matrix(q, p)
    dqf = ca.vertcat(dq, ca.SX.zeros(2))
    coriolis = ca.jacobian(Df @ dqf, q) @ dq - 0.5 * ca.vertcat(
        ca.gradient(dqf.T @ Df @ dqf, q), ca.SX.zeros(2)
    )
    gravity = ca.vertcat(dynamics.gravity_vector(q, p), 0, p.total_mass * p.gravity)
    return coriolis + gravity


def sliding_dynamics(q, dq, u, tau_dist, mu_s, p: ModelParams):
    """(ddq, ddx_f, F, kn): the stance foot sliding on y = 0 with F_x = -mu_s F_n.

    mu_s = mu * s, s = sign(dx_f) (the integrator's choice). Rows 1..6 of the 7-DOF equations
    with ddy_f = 0: D6 z + h6 = B6 (u + tau_dist) - mu_s F_n e6, so z = z0 + F_n w with
    z0 = D6^-1 (B6 (u + tau_dist) - h6), w = -mu_s D6^-1 e6; row 7, a^T z + h7 = F_n, gives
    F_n = (a^T z0 + h7) / (1 + mu_s c), c = a^T D6^-1 e6. F = (-mu_s F_n, F_n) in
    rabbit_stance_force's axes.

    kn = (1 + mu_s c) / S, S = D_f[6, 6] - a^T D6^-1 a > 0 (block inverse of D_f), is
    G_nn - mu_s G_nt with G = (D_f^-1)[5:, 5:] the foot's inverse inertia (Delassus): the
    upward acceleration of a free foot per newton of normal force that comes with its
    friction -mu_s F_n. kn > 0: the slide has exactly one solution. kn <= 0 is Painleve's
    paradox (rigid Coulomb contact with no solution or two): F_n above is then not physical.
    """
    Df = floating_mass_matrix(q, p)
    hf = floating_bias(q, dq, p)
    D6 = Df[:6, :6]
    a = Df[6, :6].T
    tau = ca.DM(input_matrix()) @ (u + tau_dist)
    L, d = ldl_factor(D6)
    z0 = ldl_substitute(L, d, ca.vertcat(tau, 0) - hf[:6])
    w1 = ldl_substitute(L, d, ca.vertcat(ca.SX.zeros(N_DOF), 1))  # D6^-1 e6
    den = 1 + mu_s * (a.T @ w1)
    Fn = (a.T @ z0 + hf[6]) / den
    z = z0 - (mu_s * Fn) * w1
    schur = Df[6, 6] - a.T @ ldl_substitute(L, d, a)
    return z[:N_DOF], z[N_DOF], ca.vertcat(-mu_s * Fn, Fn), den / schur


# ---------------------------------------------------------------- stance foot in the air


def flight_dynamics(q, dq, u, tau_dist, p: ModelParams):
    """(ddq, dd_f): both feet off the ground, D_f z = (B (u + tau_dist), 0, 0) - h_f with
    z = (ddq, ddx_f, ddy_f) (floating_mass_matrix, floating_bias: h_f does not depend on the
    foot's velocity). One LDL^T of the 7x7 D_f."""
    Df = floating_mass_matrix(q, p)
    tau = ca.vertcat(ca.DM(input_matrix()) @ (u + tau_dist), 0, 0)
    z = ldl_substitute(*ldl_factor(Df), tau - floating_bias(q, dq, p))
    return z[:N_DOF], z[N_DOF:]


def foot_inverse_inertia(q, p: ModelParams):
    """(Y, G): the columns of D_f^-1 for (x_f, y_f), Y = (D_f^-1)[0:5, 5:7] (5x2) and the
    foot's inverse inertia (Delassus matrix) G = (D_f^-1)[5:7, 5:7] (2x2, symmetric positive
    definite). An impulse P = (P_x, P_y) on the stance foot changes dq by Y P and the foot's
    velocity by G P: a landing that stops the foot takes P = -G^-1 v_f-."""
    L, d = ldl_factor(floating_mass_matrix(q, p))
    cols = ca.horzcat(*[ldl_substitute(L, d, ca.DM.eye(N_DOF + 2)[:, N_DOF + k]) for k in range(2)])
    return cols[:N_DOF, :], cols[N_DOF:, :]
