"""Rigid impact of the swing foot on the 7-DOF model, and the leg relabeling (README.md,
Conventions).

Extended coordinates q_e = (q, p_sw): the absolute angles and the position of the foot that
strikes the ground, so every link point is p_sw + (r(q) - foot_sw(q)). Before impact the
stance foot rests at the origin, so dp_sw = J_sw(q) dq. The impact is rigid, instantaneous,
without slip or rebound:

    [D_e  -E^T] [dq_e+]   [D_e dq_e-]
    [E     0  ] [  F  ] = [    0    ],   E = [0_{2x5}  I_2]

F [N s] is the impulse of the ground on the new stance foot. The old stance foot, at
-foot_sw(q) relative to the new one, leaves with velocity -J_sw(q) dq+.
"""

from __future__ import annotations

import casadi as ca

from .constants import RELABEL  # noqa: E402, F401 (re-exported)
from .dynamics import N_DOF, RELATIVE_ANGLES
from .kinematics import link_coms, link_inertias, link_masses, swing_foot
from .params import ModelParams


def extended_mass_matrix(q, p: ModelParams):
    """D_e(q) (7x7) of the unpinned robot in (q, p_sw)."""
    foot = swing_foot(q, p)
    J_foot = ca.jacobian(foot, q)
    De = ca.SX.zeros(N_DOF + 2, N_DOF + 2)
    for i, (m, inertia, com) in enumerate(zip(link_masses(p), link_inertias(p), link_coms(q, p))):
        J = ca.horzcat(ca.jacobian(com, q) - J_foot, ca.SX.eye(2))
        De += m * (J.T @ J)
        De[i, i] += inertia
    if p.reflected_inertia:
        De[:N_DOF, :N_DOF] += p.reflected_inertia * ca.DM(RELATIVE_ANGLES.T @ RELATIVE_ANGLES)
    return De


def impact_map(q, dq, p: ModelParams, stance_velocity=None) -> dict:
    """Post-impact state (relabeled), impulse on the new stance foot, old-stance lift-off velocity.

    Returns q_plus, dq_plus (relabeled), impulse (2, [N s]), liftoff_velocity (2, [m/s]) and
    dq_unrelabeled (the post-impact angular velocities before relabeling).

    stance_velocity: the world velocity (2) of the old stance foot before impact, for a foot
    that slides (None: at rest). It adds to the pre-impact velocity of every point, so
    dp_sw- = J_sw(q) dq + stance_velocity; the post-impact state is the same function of
    dq_e- (the new stance foot stops, the old one leaves at -J_sw(q) dq+).
    """
    De = extended_mass_matrix(q, p)
    J_foot = ca.jacobian(swing_foot(q, p), q)
    E = ca.horzcat(ca.SX.zeros(2, N_DOF), ca.SX.eye(2))
    foot_velocity = J_foot @ dq if stance_velocity is None else J_foot @ dq + stance_velocity
    dqe_minus = ca.vertcat(dq, foot_velocity)
    K = ca.vertcat(ca.horzcat(De, -E.T), ca.horzcat(E, ca.SX.zeros(2, 2)))
    sol = ca.solve(K, ca.vertcat(De @ dqe_minus, ca.SX.zeros(2, 1)))
    dq_post = sol[:N_DOF]
    R = ca.DM(RELABEL)
    return {
        "q_plus": R @ q,
        "dq_plus": R @ dq_post,
        "impulse": sol[N_DOF + 2 :],
        "liftoff_velocity": -J_foot @ dq_post,
        "dq_unrelabeled": dq_post,
    }
