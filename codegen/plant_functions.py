"""The plant's model functions with the link parameters as a runtime input (rabbit_plant.c).

`rabbit_plant_<f>(..., params)` is `rabbit_<f>(...)` of the model whose 12 link values are
`params` (PLANT_PARAM_NAMES order: torso, femur, tibia, each length, mass, inertia, com);
gravity and the actuators stay those of the model file. The closed loop uses them to walk a
plant other than the controller's model (random parameter perturbations, rabbit.study
mismatch) without generating a model per trial. The expressions are the very builders of
rabbit_model.c (dynamics, kinematics, impact) evaluated at a ModelParams whose link fields
are CasADi symbols.
"""

from __future__ import annotations

import dataclasses

import casadi as ca

from . import dynamics, impact, kinematics, robust_functions
from .emit import CModule
from .model_functions import DQ_DOC, PORT_DOCS, Q_DOC, U_DOC
from .params import (
    LINK_KEYS,
    N_PLANT_PARAMS,
    PLANT_LINKS,
    Link,
    ModelParams,
)

PARAMS_DOC = (
    "link parameters: torso, femur, tibia, each (length [m], mass [kg], inertia [kg m^2] "
    "about its COM, com [m] from the joint nearer the hip)"
)


def symbolic_params(p: ModelParams, params) -> ModelParams:
    """p with its link fields replaced by the entries of the 12-vector `params`."""
    links = {
        link: Link(*[params[4 * i + j] for j in range(len(LINK_KEYS))])
        for i, link in enumerate(PLANT_LINKS)
    }
    return dataclasses.replace(p, **links)


def build_plant_module(p: ModelParams) -> CModule:
    q = ca.SX.sym("q", 5)
    dq = ca.SX.sym("dq", 5)
    ddq = ca.SX.sym("ddq", 5)
    u = ca.SX.sym("u", 4)
    tau = ca.SX.sym("tau_dist", 4)
    params = ca.SX.sym("params", N_PLANT_PARAMS)
    ps = symbolic_params(p, params)
    mod = CModule(
        "rabbit_plant",
        f"Model '{p.name}' with runtime link parameters: the plant functions of a perturbed "
        "model (gravity and actuators of the model file).",
        __name__,
    )
    qi = ("q", q, Q_DOC)
    dqi = ("dq", dq, DQ_DOC)
    pi = ("params", params, PARAMS_DOC)
    mod.add(
        "rabbit_plant_forward_dynamics",
        "rabbit_forward_dynamics of the model with link parameters params.",
        [
            qi,
            dqi,
            ("u", u, U_DOC),
            ("tau_dist", tau, "joint disturbance torques [N m], order of u"),
            pi,
        ],
        [("ddq", dynamics.forward_dynamics(q, dq, u, tau, ps), "angular accelerations [rad/s^2]")],
    )
    mod.add(
        "rabbit_plant_stance_force",
        "rabbit_stance_force of the model with link parameters params.",
        [qi, dqi, ("ddq", ddq, "angular accelerations [rad/s^2]"), pi],
        [
            (
                "F",
                dynamics.stance_reaction_force(q, dq, ddq, ps),
                "(F_x, F_y) [N], F_y > 0 pushes up",
            )
        ],
    )
    joints = kinematics.joint_positions(q, ps)
    mod.add(
        "rabbit_plant_kinematics",
        "rabbit_kinematics of the model with link parameters params.",
        [qi, pi],
        [
            (
                "points",
                ca.horzcat(*[joints[k] for k in ("knee_st", "hip", "head", "knee_sw", "foot_sw")]),
                "columns knee_st, hip, head, knee_sw, foot_sw; rows x, y [m]",
            ),
            ("com", kinematics.center_of_mass(q, ps), "whole-body COM (x, y) [m]"),
        ],
    )
    foot = kinematics.swing_foot(q, ps)
    mod.add(
        "rabbit_plant_swing_foot",
        "rabbit_swing_foot of the model with link parameters params.",
        [qi, dqi, pi],
        [
            ("p", foot, "(x, y) [m]"),
            ("v", kinematics.point_velocity(foot, q, dq), "(dx, dy) [m/s]"),
        ],
    )
    imp = impact.impact_map(q, dq, ps)
    mod.add(
        "rabbit_plant_impact_map",
        "rabbit_impact_map of the model with link parameters params.",
        [
            ("q", q, "pre-impact angles [rad] (swing foot on the ground)"),
            ("dq", dq, "pre-impact velocities [rad/s]"),
            pi,
        ],
        [
            ("q_plus", imp["q_plus"], "post-impact angles, relabeled [rad]"),
            ("dq_plus", imp["dq_plus"], "post-impact velocities, relabeled [rad/s]"),
            ("impulse", imp["impulse"], "ground impulse on the new stance foot (x, y) [N s]"),
            (
                "liftoff",
                imp["liftoff_velocity"],
                "old stance foot velocity after impact (x, y) [m/s]",
            ),
        ],
    )
    robust_functions.add_plant_functions(mod, ps, PORT_DOCS, pi)
    return mod
