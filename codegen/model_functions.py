"""The model's functions for rabbit_model.c: dynamics, kinematics, energy, impact map."""

from __future__ import annotations

import casadi as ca

from . import dynamics, impact, kinematics, robust_functions
from .emit import CModule
from .linalg import ldl_solve
from .params import ModelParams

Q_DOC = (
    "absolute link angles q1..q5 [rad] "
    "(stance tibia, stance femur, torso, swing femur, swing tibia)"
)
DQ_DOC = "angular velocities dq1..dq5 [rad/s]"
U_DOC = "joint torques u1..u4 [N m] (stance knee, stance hip, swing hip, swing knee)"
PORT_DOCS = {"q": Q_DOC, "dq": DQ_DOC, "u": U_DOC}


# Chunk sizes of the batched forward dynamics (rabbit_forward_dynamics_batch<K>). The
# runtime covers N states with chunks of the largest size, then of the smaller, then single
# calls; 256 keeps the Python cost per chunk (one ctypes call) below 1 % of the C.
BATCH_CHUNKS = (256, 16)


def _batch_kernel(p: ModelParams) -> ca.Function:
    """ddq of one state for the batch: the dynamics of rabbit_forward_dynamics, LDL^T solve."""
    q, dq = ca.SX.sym("q", 5), ca.SX.sym("dq", 5)
    u, tau = ca.SX.sym("u", 4), ca.SX.sym("tau_dist", 4)
    rhs = ca.DM(dynamics.input_matrix()) @ (u + tau) - dynamics.bias(q, dq, p)
    ddq = ldl_solve(dynamics.mass_matrix(q, p), rhs)
    return ca.Function(
        "rabbit_forward_dynamics_ldl",
        [q, dq, u, tau],
        [ddq],
        ["q", "dq", "u", "tau_dist"],
        ["ddq"],
        {"cse": True},
    )


def _add_forward_dynamics_batch(mod: CModule, kernel: ca.Function, chunk: int) -> None:
    """The kernel over `chunk` states: one serial CasADi map, i.e. one C loop."""
    mapped = kernel.map(chunk, "serial")
    names = ("Q", "DQ", "U", "TAU")
    sym = [ca.MX.sym(n, kernel.size1_in(i), chunk) for i, n in enumerate(names)]
    f = ca.Function(f"rabbit_forward_dynamics_batch{chunk}", sym, [mapped(*sym)], names, ["DDQ"])
    col = f"column k is state k: the memory of a row-major ({chunk}, 5) array"
    mod.add_function(
        f,
        f"rabbit_forward_dynamics on {chunk} states: column k of DDQ is the ddq of "
        "(Q[:, k], DQ[:, k], U[:, k], TAU[:, k]), solved by LDL^T (D is symmetric positive "
        "definite) where rabbit_forward_dynamics uses QR: equal to rounding (about 1e-14 "
        "relative), 20 % fewer operations.",
        [
            f"q of {chunk} states [rad]; {col}",
            f"dq of {chunk} states [rad/s]; {col}",
            f"u of {chunk} states [N m]; column k is state k",
            f"tau_dist of {chunk} states [N m]; column k is state k (a null arg[3]: zero)",
        ],
        [f"ddq of {chunk} states [rad/s^2]; {col}"],
    )


def build_model_module(p: ModelParams) -> CModule:
    q = ca.SX.sym("q", 5)
    dq = ca.SX.sym("dq", 5)
    ddq = ca.SX.sym("ddq", 5)
    u = ca.SX.sym("u", 4)
    tau = ca.SX.sym("tau_dist", 4)
    mod = CModule(
        "rabbit_model", f"Model '{p.name}': single-support dynamics, kinematics, impact.", __name__
    )
    qi = ("q", q, Q_DOC)
    dqi = ("dq", dq, DQ_DOC)

    mod.add(
        "rabbit_mass_matrix",
        "D(q), the single-support inertia matrix.",
        [qi],
        [("D", dynamics.mass_matrix(q, p), "D [kg m^2], symmetric positive definite")],
    )
    mod.add(
        "rabbit_coriolis_matrix",
        "C(q, dq) from the Christoffel symbols (dD/dt - 2C skew).",
        [qi, dqi],
        [("C", dynamics.coriolis_matrix(q, dq, p), "C [kg m^2/s]")],
    )
    mod.add(
        "rabbit_gravity_vector",
        "G(q) = dV/dq.",
        [qi],
        [("G", dynamics.gravity_vector(q, p), "G [N m]")],
    )
    mod.add(
        "rabbit_bias",
        "h(q, dq) = C(q, dq) dq + G(q).",
        [qi, dqi],
        [("h", dynamics.bias(q, dq, p), "h [N m]")],
    )
    mod.add(
        "rabbit_forward_dynamics",
        "ddq = D^-1 (B (u + tau_dist) - C dq - G).",
        [
            qi,
            dqi,
            ("u", u, U_DOC),
            ("tau_dist", tau, "joint disturbance torques [N m], order of u"),
        ],
        [("ddq", dynamics.forward_dynamics(q, dq, u, tau, p), "angular accelerations [rad/s^2]")],
    )
    kernel = _batch_kernel(p)
    for chunk in BATCH_CHUNKS:
        _add_forward_dynamics_batch(mod, kernel, chunk)
    mod.add(
        "rabbit_stance_force",
        "Stance-foot ground reaction M (p_com'' + (0, g)).",
        [qi, dqi, ("ddq", ddq, "angular accelerations [rad/s^2]")],
        [("F", dynamics.stance_reaction_force(q, dq, ddq, p), "(F_x, F_y) [N], F_y > 0 pushes up")],
    )
    joints = kinematics.joint_positions(q, p)
    mod.add(
        "rabbit_kinematics",
        "Joint positions and whole-body COM, stance foot at the origin.",
        [qi],
        [
            (
                "points",
                ca.horzcat(*[joints[k] for k in ("knee_st", "hip", "head", "knee_sw", "foot_sw")]),
                "columns knee_st, hip, head, knee_sw, foot_sw; rows x, y [m]",
            ),
            ("com", kinematics.center_of_mass(q, p), "whole-body COM (x, y) [m]"),
        ],
    )
    foot = kinematics.swing_foot(q, p)
    mod.add(
        "rabbit_swing_foot",
        "Swing-foot position and velocity (the guard is y = 0, dy < 0).",
        [qi, dqi],
        [
            ("p", foot, "(x, y) [m]"),
            ("v", kinematics.point_velocity(foot, q, dq), "(dx, dy) [m/s]"),
        ],
    )
    mod.add(
        "rabbit_energy",
        "Kinetic and potential energy and the momentum xi2 = 1^T D dq.",
        [qi, dqi],
        [
            ("T", dynamics.kinetic_energy(q, dq, p), "kinetic energy [J]"),
            ("V", dynamics.potential_energy(q, p), "potential energy [J], zero at ground level"),
            (
                "xi2",
                dynamics.angular_momentum_about_stance_foot(q, dq, p),
                "1^T D dq [kg m^2/s]: angular momentum about the stance foot, clockwise positive",
            ),
        ],
    )
    imp = impact.impact_map(q, dq, p)
    mod.add(
        "rabbit_impact_map",
        "Rigid impact on the 7-DOF model, then relabeling q+ = R q-.",
        [
            ("q", q, "pre-impact angles [rad] (swing foot on the ground)"),
            ("dq", dq, "pre-impact velocities [rad/s]"),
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
    robust_functions.add_model_functions(mod, p, PORT_DOCS)
    return mod
