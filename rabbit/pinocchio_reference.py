"""RABBIT as a Pinocchio model built from the same model parameters: an independent reference.

Used by tests/unit/test_pinocchio.py (D, G, C dq against CRBA, generalized gravity, RNEA) and by
bench/ (ABA). Pinocchio (`pin` on PyPI) is optional: it is imported when a model is built.

The Pinocchio model is a fixed-base planar tree in the world x-y plane (x forward, y up,
gravity (0, -g, 0)), rooted at the stance foot:

    universe -> j1 stance foot (stance tibia) -> j2 stance knee (stance femur)
             -> j3 hip (torso)  and  j4 hip (swing femur) -> j5 swing knee (swing tibia)

Every joint is revolute about -z, so a positive joint angle turns its body clockwise, like
rabbit's absolute angles. Each body's x axis runs along its link, away from its joint:

* j1 has placement rotation Rz(pi): at r1 = 0 the stance tibia points along -x (the
  backward horizontal), so its absolute angle is q1 = r1.
* j2 at (l_t, 0, 0) and j3 at (l_f, 0, 0) on their parents, no rotation: the stance femur
  and the torso point from their lower to their upper joint, q2 = r1 + r2, q3 = q2 + r3.
* j4 at (l_f, 0, 0) on the stance femur with rotation Rz(pi): the swing femur's x axis
  runs hip -> swing knee, i.e. along -e(q4), direction angle q4 + pi clockwise from -x,
  so q4 + pi = q2 + pi + r4, q4 = q2 + r4; j5 at (l_f, 0, 0), the swing tibia's x axis runs
  swing knee -> foot, along -e(q5): q5 = q4 + r5.

So q_abs = T q_rel + offset with offset = 0 and

    T = [[1,0,0,0,0],[1,1,0,0,0],[1,1,1,0,0],[1,1,0,1,0],[1,1,0,1,1]].

Kinetic and potential energy are the same functions of the motion, so
D_abs = T^-T D_rel T^-1, G_abs = T^-T G_rel, and generalized forces map as
tau_abs = T^-T tau_rel (virtual work). COMs along each body's x axis: stance tibia at
l_t - c_t from the foot, stance femur at l_f - c_f from the knee, torso at c_T from the hip,
swing femur at c_f from the hip, swing tibia at c_t from the swing knee.
"""

from __future__ import annotations

import numpy as np

T_MAP = np.array(
    [
        [1, 0, 0, 0, 0],
        [1, 1, 0, 0, 0],
        [1, 1, 1, 0, 0],
        [1, 1, 0, 1, 0],
        [1, 1, 0, 1, 1],
    ],
    dtype=float,
)
"""q_abs = T_MAP q_rel (offset 0)."""
T_INV = np.linalg.inv(T_MAP)


def _rz(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def build_pinocchio_model(p):
    """pin.Model of the model parameters p (rabbit_codegen.params.ModelParams)."""
    import pinocchio as pin

    lt, lf = p.tibia.length, p.femur.length
    axis = np.array([0.0, 0.0, -1.0])  # clockwise in the x-y plane

    def inertia(link, com_along_x):
        # planar motion about z: only I_zz and the mass enter; I_xx, I_yy are arbitrary > 0
        return pin.Inertia(
            link.mass,
            np.array([com_along_x, 0.0, 0.0]),
            np.diag([link.inertia, link.inertia, link.inertia]),
        )

    model = pin.Model()
    model.gravity.linear = np.array([0.0, -p.gravity, 0.0])
    joints = [  # name, parent joint, placement, link, COM along the body x axis
        ("stance_foot", 0, pin.SE3(_rz(np.pi), np.zeros(3)), p.tibia, lt - p.tibia.com),
        ("stance_knee", 1, pin.SE3(np.eye(3), np.array([lt, 0, 0])), p.femur, lf - p.femur.com),
        ("hip_torso", 2, pin.SE3(np.eye(3), np.array([lf, 0, 0])), p.torso, p.torso.com),
        ("hip_swing", 2, pin.SE3(_rz(np.pi), np.array([lf, 0, 0])), p.femur, p.femur.com),
        ("swing_knee", 4, pin.SE3(np.eye(3), np.array([lf, 0, 0])), p.tibia, p.tibia.com),
    ]
    for name, parent, placement, link, com in joints:
        jid = model.addJoint(parent, pin.JointModelRevoluteUnaligned(axis), placement, name)
        model.appendBodyToJoint(jid, inertia(link, com), pin.SE3.Identity())
    if model.nq != 5 or model.nv != 5:
        raise RuntimeError(f"the Pinocchio model has nq = {model.nq}, nv = {model.nv}; expected 5")
    return model


def to_relative(q_abs) -> np.ndarray:
    """Pinocchio's relative joint angles of absolute angles."""
    return T_INV @ np.asarray(q_abs, dtype=float)


def to_pinocchio(q, dq, tau_abs):
    """(q_rel, v_rel, tau_rel) for absolute angles, rates and generalized forces."""
    return T_INV @ q, T_INV @ dq, T_MAP.T @ tau_abs
