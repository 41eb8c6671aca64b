"""D(q), G(q) and C(q, dq) dq against Pinocchio, built programmatically from the same TOML.

The Pinocchio model is a fixed-base planar tree in the world x-y plane (x forward, y up,
gravity (0, -g, 0)), rooted at the stance foot:

    universe -> j1 stance foot (stance tibia) -> j2 stance knee (stance femur)
             -> j3 hip (torso)  and  j4 hip (swing femur) -> j5 swing knee (swing tibia)

Every joint is revolute about -z, so a positive joint angle turns its body clockwise, like
the SPEC's angles. Each body's x axis runs along its link, away from its joint:

* j1 has placement rotation Rz(pi): at r1 = 0 the stance tibia points along -x (the
  backward horizontal), so its absolute SPEC angle is q1 = r1.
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
import pytest

pin = pytest.importorskip("pinocchio")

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
OFFSET = np.zeros(5)
T_INV = np.linalg.inv(T_MAP)


def _rz(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def build_pinocchio_model(p) -> pin.Model:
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
    assert model.nq == model.nv == 5
    return model


@pytest.fixture(scope="module")
def pin_model(model):
    return build_pinocchio_model(model.params)


def to_relative(q_abs) -> np.ndarray:
    return T_INV @ (np.asarray(q_abs, dtype=float) - OFFSET)


def test_angle_map_reproduces_spec_kinematics(model, pin_model):
    """The map is right if Pinocchio puts the joints where SPEC section 3 does."""
    data = pin_model.createData()
    rng = np.random.default_rng(0)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 5)
        pin.forwardKinematics(pin_model, data, to_relative(q))
        kin = model.kinematics(q)
        got = {
            "knee_st": data.oMi[2].translation[:2],
            "hip": data.oMi[3].translation[:2],
            "knee_sw": data.oMi[5].translation[:2],
        }
        for name, value in got.items():
            np.testing.assert_allclose(value, kin[name], atol=1e-14, err_msg=name)
        com = pin.centerOfMass(pin_model, data, to_relative(q))
        np.testing.assert_allclose(com[:2], kin["com"], atol=1e-14)


def test_mass_matrix_and_gravity_match_pinocchio(model, pin_model):
    data = pin_model.createData()
    rng = np.random.default_rng(1)
    for _ in range(30):
        q = rng.uniform(-np.pi, np.pi, 5)
        r = to_relative(q)
        M = pin.crba(pin_model, data, r)
        M = np.triu(M) + np.triu(M, 1).T  # crba fills the upper triangle
        D_pin = T_INV.T @ M @ T_INV
        G_pin = T_INV.T @ pin.computeGeneralizedGravity(pin_model, data, r)
        np.testing.assert_allclose(model.mass_matrix(q), D_pin, rtol=0, atol=1e-10)
        np.testing.assert_allclose(model.gravity_vector(q), G_pin, rtol=0, atol=1e-10)


def test_bias_matches_pinocchio_rnea(model, pin_model):
    """C(q, dq) dq + G(q) = T^-T rnea(q_rel, dq_rel, 0), dq_rel = T^-1 dq."""
    data = pin_model.createData()
    rng = np.random.default_rng(2)
    for _ in range(30):
        q, dq = rng.uniform(-np.pi, np.pi, 5), rng.uniform(-3, 3, 5)
        h_pin = T_INV.T @ pin.rnea(pin_model, data, to_relative(q), T_INV @ dq, np.zeros(5))
        np.testing.assert_allclose(model.bias(q, dq), h_pin, rtol=0, atol=1e-10)
