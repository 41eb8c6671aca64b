"""Lagrangian single-support dynamics D(q) ddq + C(q, dq) dq + G(q) = B (u + tau_dist).

Absolute angles make B = (d phi / d q)^T constant, with phi the relative joint angles
(conventions: README.md), and its left annihilator 1^T.
"""

from __future__ import annotations

import casadi as ca

from .constants import N_ACT, N_DOF, RELATIVE_ANGLES, input_matrix  # noqa: F401 (re-exported)
from .kinematics import center_of_mass, link_coms, link_inertias, link_masses
from .params import ModelParams


def mass_matrix(q, p: ModelParams):
    """D(q) = sum_i m_i J_i^T J_i + diag(I_i) + J_r N^2 (dphi/dq)^T (dphi/dq)."""
    D = ca.SX.zeros(N_DOF, N_DOF)
    for m, inertia, com, i in zip(link_masses(p), link_inertias(p), link_coms(q, p), range(N_DOF)):
        J = ca.jacobian(com, q)
        D += m * (J.T @ J)
        D[i, i] += inertia
    if p.reflected_inertia:
        D += p.reflected_inertia * ca.DM(RELATIVE_ANGLES.T @ RELATIVE_ANGLES)
    return D


def kinetic_energy(q, dq, p: ModelParams):
    return 0.5 * dq.T @ mass_matrix(q, p) @ dq


def potential_energy(q, p: ModelParams):
    return p.total_mass * p.gravity * center_of_mass(q, p)[1]


def gravity_vector(q, p: ModelParams):
    """G(q) = dV/dq."""
    return ca.gradient(potential_energy(q, p), q)


def coriolis_matrix(q, dq, p: ModelParams):
    """C(q, dq) from the Christoffel symbols of D, so that dD/dt - 2C is skew-symmetric."""
    D = mass_matrix(q, p)
    C = ca.SX.zeros(N_DOF, N_DOF)
    dD = [ca.jacobian(D[:, j], q) for j in range(N_DOF)]  # dD[j][k, i] = dD_kj / dq_i
    for k in range(N_DOF):
        for j in range(N_DOF):
            c = 0
            for i in range(N_DOF):
                c += 0.5 * (dD[j][k, i] + dD[i][k, j] - dD[j][i, k]) * dq[i]
            C[k, j] = c
    return C


def coriolis_vector(q, dq, p: ModelParams):
    """C(q, dq) dq = (dD/dq . dq) dq - 1/2 d(dq^T D dq)/dq."""
    D = mass_matrix(q, p)
    return ca.jacobian(D @ dq, q) @ dq - 0.5 * ca.gradient(dq.T @ D @ dq, q)


def bias(q, dq, p: ModelParams):
    """C(q, dq) dq + G(q)."""
    return coriolis_vector(q, dq, p) + gravity_vector(q, p)


def forward_dynamics(q, dq, u, tau_dist, p: ModelParams):
    """ddq = D^-1 (B (u + tau_dist) - C dq - G); tau_dist are joint torques [N m]."""
    rhs = ca.DM(input_matrix()) @ (u + tau_dist) - bias(q, dq, p)
    return ca.solve(mass_matrix(q, p), rhs)


def stance_reaction_force(q, dq, ddq, p: ModelParams):
    """Ground reaction on the stance foot: M_tot (p_com'' + (0, g)), Newton for the whole robot."""
    com = center_of_mass(q, p)
    velocity = ca.jacobian(com, q) @ dq
    acceleration = ca.jacobian(velocity, q) @ dq + ca.jacobian(velocity, dq) @ ddq
    return p.total_mass * (acceleration + ca.vertcat(0, p.gravity))


def angular_momentum_about_stance_foot(q, dq, p: ModelParams):
    """xi2 = 1^T D(q) dq: the angular momentum about the stance foot."""
    return ca.DM.ones(1, N_DOF) @ mass_matrix(q, p) @ dq
