"""The model as CasADi Functions, so it can be evaluated at expressions (e.g. q = Phi(theta)).

The builders in dynamics, kinematics and impact differentiate with respect to q and need
a purely symbolic q; layers above them call these Functions instead.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca

from . import dynamics, impact, kinematics
from .params import ModelParams


@dataclass(frozen=True)
class ModelCalls:
    mass_matrix: ca.Function  # q -> D
    gravity: ca.Function  # q -> G
    bias: ca.Function  # q, dq -> C dq + G
    stance_force: ca.Function  # q, dq, ddq -> F
    swing_foot: ca.Function  # q, dq -> p, v
    joints: ca.Function  # q -> hip, foot_sw
    impact: ca.Function  # q, dq -> q_plus, dq_plus, impulse, liftoff


@cache
def model_calls(p: ModelParams) -> ModelCalls:
    q = ca.SX.sym("q", 5)
    dq = ca.SX.sym("dq", 5)
    ddq = ca.SX.sym("ddq", 5)
    foot = kinematics.swing_foot(q, p)
    joints = kinematics.joint_positions(q, p)
    imp = impact.impact_map(q, dq, p)
    return ModelCalls(
        ca.Function("D", [q], [dynamics.mass_matrix(q, p)]),
        ca.Function("G", [q], [dynamics.gravity_vector(q, p)]),
        ca.Function("h", [q, dq], [dynamics.bias(q, dq, p)]),
        ca.Function("grf", [q, dq, ddq], [dynamics.stance_reaction_force(q, dq, ddq, p)]),
        ca.Function("foot", [q, dq], [foot, kinematics.point_velocity(foot, q, dq)]),
        ca.Function("joints", [q], [joints["hip"], joints["foot_sw"]]),
        ca.Function(
            "impact",
            [q, dq],
            [imp["q_plus"], imp["dq_plus"], imp["impulse"], imp["liftoff_velocity"]],
        ),
    )
