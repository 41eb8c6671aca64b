"""Planar kinematics of the five-link biped in absolute link angles (conventions: README.md).

q = (q1..q5): stance tibia, stance femur, torso, swing femur, swing tibia; each angle is
that of the vector from the link's lower joint to its upper joint, clockwise from the
backward horizontal, so a link of length l at angle a spans l * e(a), e(a) = (-cos a, sin a).
The stance foot is the origin.
"""

from __future__ import annotations

import casadi as ca

from .params import ModelParams


def link_direction(angle):
    """e(a) = (-cos a, sin a): unit vector from a link's lower to its upper joint."""
    return ca.vertcat(-ca.cos(angle), ca.sin(angle))


def joint_positions(q, p: ModelParams) -> dict:
    """Stance knee, hip, head, swing knee and swing foot (each 2x1), stance foot at 0."""
    knee_st = p.tibia.length * link_direction(q[0])
    hip = knee_st + p.femur.length * link_direction(q[1])
    head = hip + p.torso.length * link_direction(q[2])
    knee_sw = hip - p.femur.length * link_direction(q[3])
    foot_sw = knee_sw - p.tibia.length * link_direction(q[4])
    return {"knee_st": knee_st, "hip": hip, "head": head, "knee_sw": knee_sw, "foot_sw": foot_sw}


def link_coms(q, p: ModelParams) -> list:
    """COM of each link in the order of q (stance tibia .. swing tibia)."""
    j = joint_positions(q, p)
    return [
        j["knee_st"] - p.tibia.com * link_direction(q[0]),
        j["hip"] - p.femur.com * link_direction(q[1]),
        j["hip"] + p.torso.com * link_direction(q[2]),
        j["hip"] - p.femur.com * link_direction(q[3]),
        j["knee_sw"] - p.tibia.com * link_direction(q[4]),
    ]


def link_masses(p: ModelParams) -> list[float]:
    return [p.tibia.mass, p.femur.mass, p.torso.mass, p.femur.mass, p.tibia.mass]


def link_inertias(p: ModelParams) -> list[float]:
    return [p.tibia.inertia, p.femur.inertia, p.torso.inertia, p.femur.inertia, p.tibia.inertia]


def center_of_mass(q, p: ModelParams):
    """Whole-body COM (2x1)."""
    total = 0
    for m, c in zip(link_masses(p), link_coms(q, p)):
        total = total + m * c
    return total / p.total_mass


def swing_foot(q, p: ModelParams):
    """Swing-foot position (2x1); its y is the guard (impact at y = 0 moving down)."""
    return joint_positions(q, p)["foot_sw"]


def point_velocity(position, q, dq):
    """d/dt of a point given as an expression of q: J(q) dq."""
    return ca.jacobian(position, q) @ dq
