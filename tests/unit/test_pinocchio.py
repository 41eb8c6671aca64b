"""D(q), G(q) and C(q, dq) dq against Pinocchio, built programmatically from the same TOML.

The Pinocchio model and the map between its relative joint angles and the SPEC's absolute
angles (q_abs = T q_rel; D_abs = T^-T D_rel T^-1, G_abs = T^-T G_rel) are derived in the
docstring of rabbit/pinocchio_reference.py; the first test checks the map itself.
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
