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

from rabbit.pinocchio_reference import T_INV, build_pinocchio_model, to_relative  # noqa: E402

OFFSET = np.zeros(5)


@pytest.fixture(scope="module")
def pin_model(model):
    return build_pinocchio_model(model.params)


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
