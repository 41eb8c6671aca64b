"""Rigid impact and relabeling, checked against momentum balances computed in numpy.

Pre-impact states have the swing foot on the ground ahead of the stance foot, moving down.
The post-impact motion is described by the relabeled state (q+, dq+) with the new stance
foot (the old swing foot, at p_sw = foot_sw(q-)) at rest. The physical velocity of every
link after the impact is therefore that of the relabeled, pinned chain: link i of the old
labelling is link 4 - i of the new one (stance tibia <-> swing tibia, ...), and the old
stance foot is the new swing foot.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import (
    angular_momentum_ccw,
    kinetic_energy,
    link_masses,
    link_states,
    position,
    velocity,
)

N_SAMPLES = 25
REVERSED = list(range(4, -1, -1))


def pre_impact_states(model, n=N_SAMPLES, seed=0):
    """(q, dq) with foot_sw(q) = (x > 0, 0) and a downward swing-foot velocity."""
    p = model.params
    rng = np.random.default_rng(seed)
    states = []
    while len(states) < n:
        q = np.empty(5)
        q[0] = 1.9 + rng.uniform(-0.15, 0.15)
        q[1] = 1.9 + rng.uniform(-0.15, 0.15)
        q[2] = 1.6 + rng.uniform(-0.2, 0.2)
        q[3] = np.pi - q[1] + rng.uniform(-0.1, 0.1)
        knee_sw_y = position(p, "knee_sw", q)[1]
        if abs(knee_sw_y) >= p.tibia.length:
            continue
        q[4] = np.arcsin(knee_sw_y / p.tibia.length)  # the swing foot is on the ground
        foot = position(p, "foot_sw", q)
        if foot[0] <= 0.05:
            continue
        dq = rng.uniform(-2.0, 2.0, 5)
        vy = velocity(p, "foot_sw", q, dq)[1]
        if abs(vy) < 0.05:
            continue
        if vy > 0:
            dq = -dq
        states.append((q, dq))
    return states


def post_impact_link_states(model, q, result):
    """Physical link COM positions/velocities after impact, in the OLD labelling.

    Computed from the relabeled state with the new stance foot pinned at p_sw = foot_sw(q).
    """
    p = model.params
    p_sw = position(p, "foot_sw", q)
    r_new, v_new = link_states(p, result.q_plus, result.dq_plus, base_position=p_sw)
    return r_new[REVERSED], v_new[REVERSED], result.dq_plus[REVERSED]


def test_pre_impact_states_are_on_the_guard(model):
    for q, dq in pre_impact_states(model):
        pos, vel = model.swing_foot(q, dq)
        assert abs(pos[1]) < 1e-14 and pos[0] > 0 and vel[1] < 0


def test_relabeling_is_its_own_inverse(model):
    R = model.relabel_matrix
    np.testing.assert_array_equal(R @ R, np.eye(5))
    rng = np.random.default_rng(1)
    for _ in range(10):
        x = rng.normal(size=5)
        np.testing.assert_array_equal(model.relabel(model.relabel(x)), x)
        np.testing.assert_array_equal(model.relabel(x), x[::-1])  # (q5, q4, q3, q2, q1)


def test_relabeled_configuration_is_the_same_robot(model):
    """Placing the relabeled chain at the new stance foot reproduces every joint."""
    p = model.params
    for q, dq in pre_impact_states(model):
        result = model.impact_map(q, dq)
        np.testing.assert_array_equal(result.q_plus, model.relabel(q))
        p_sw = position(p, "foot_sw", q)
        old = model.kinematics(q)
        new = {k: v + p_sw for k, v in model.kinematics(result.q_plus).items()}
        np.testing.assert_allclose(new["knee_st"], old["knee_sw"], atol=1e-14)
        np.testing.assert_allclose(new["hip"], old["hip"], atol=1e-14)
        np.testing.assert_allclose(new["head"], old["head"], atol=1e-14)
        np.testing.assert_allclose(new["knee_sw"], old["knee_st"], atol=1e-14)
        np.testing.assert_allclose(new["foot_sw"], [0.0, 0.0], atol=1e-14)  # old stance foot
        np.testing.assert_allclose(new["com"], old["com"], atol=1e-14)
        r_before, _ = link_states(p, q, dq)
        r_after, _, _ = post_impact_link_states(model, q, result)
        np.testing.assert_allclose(r_after, r_before, atol=1e-14)


def test_new_stance_foot_at_rest_after_impact(model):
    """In the un-relabeled frame the old stance foot moves with the reported lift-off
    velocity; the new stance foot (old swing foot) must then be at rest, and every link must
    move as the relabeled chain pinned at the new stance foot says."""
    p = model.params
    R = model.relabel_matrix
    for q, dq in pre_impact_states(model):
        result = model.impact_map(q, dq)
        dq_post = R @ result.dq_plus  # un-relabeled post-impact velocities
        new_stance_velocity = result.liftoff_velocity + velocity(p, "foot_sw", q, dq_post)
        scale = np.abs(velocity(p, "foot_sw", q, dq)).max()
        np.testing.assert_allclose(new_stance_velocity, 0.0, atol=1e-12 * scale)
        _, v_old_frame = link_states(p, q, dq_post, base_velocity=result.liftoff_velocity)
        _, v_new_frame, _ = post_impact_link_states(model, q, result)
        np.testing.assert_allclose(v_old_frame, v_new_frame, atol=1e-12 * scale)


def test_liftoff_velocity_is_relabeled_swing_foot_velocity(model):
    p = model.params
    for q, dq in pre_impact_states(model):
        result = model.impact_map(q, dq)
        pos, vel = model.swing_foot(result.q_plus, result.dq_plus)
        np.testing.assert_allclose(pos, -position(p, "foot_sw", q), atol=1e-14)
        np.testing.assert_allclose(result.liftoff_velocity, vel, rtol=0, atol=1e-13)


def test_angular_momentum_about_impact_point_conserved(model):
    """Only the ground impulse at p_sw acts: H about p_sw is the same before and after."""
    p = model.params
    for q, dq in pre_impact_states(model):
        result = model.impact_map(q, dq)
        p_sw = position(p, "foot_sw", q)
        r, v_minus = link_states(p, q, dq)
        r_plus, v_plus, dq_post = post_impact_link_states(model, q, result)
        H_minus = angular_momentum_ccw(p, r, v_minus, dq, about=p_sw)
        H_plus = angular_momentum_ccw(p, r_plus, v_plus, dq_post, about=p_sw)
        assert H_plus == pytest.approx(H_minus, rel=1e-12, abs=1e-12)
        # the generated xi2 (clockwise, about the new stance foot) says the same
        assert model.angular_momentum(result.q_plus, result.dq_plus) == pytest.approx(
            -H_minus, rel=1e-12, abs=1e-12
        )


def test_joint_angular_momenta_conserved(model):
    """The part of the robot beyond each joint (seen from the impacting foot) receives only
    the joint's impulse, so its angular momentum about that joint is conserved. With the
    total about p_sw and the linear momentum balance, these fix the impact completely."""
    p = model.params
    subchains = {  # joint: links beyond it, away from the swing foot
        "knee_sw": [0, 1, 2, 3],
        "hip (swing femur)": [0, 1, 2],
        "hip (torso)": [2],
        "hip (stance femur)": [0, 1],
        "knee_st": [0],
    }
    for q, dq in pre_impact_states(model):
        result = model.impact_map(q, dq)
        kin = model.kinematics(q)
        r, v_minus = link_states(p, q, dq)
        r_plus, v_plus, dq_post = post_impact_link_states(model, q, result)
        for joint, links in subchains.items():
            about = kin[joint.split()[0]]
            H_minus = angular_momentum_ccw(p, r, v_minus, dq, about, links)
            H_plus = angular_momentum_ccw(p, r_plus, v_plus, dq_post, about, links)
            assert H_plus == pytest.approx(H_minus, rel=1e-11, abs=1e-11), joint


def test_impulse_equals_change_of_linear_momentum(model):
    p = model.params
    m = link_masses(p)
    for q, dq in pre_impact_states(model):
        result = model.impact_map(q, dq)
        _, v_minus = link_states(p, q, dq)
        _, v_plus, _ = post_impact_link_states(model, q, result)
        change = m @ (v_plus - v_minus)
        np.testing.assert_allclose(
            result.impulse, change, rtol=0, atol=1e-12 * max(1.0, np.abs(m @ v_minus).max())
        )


def test_kinetic_energy_does_not_increase(model):
    p = model.params
    for q, dq in pre_impact_states(model):
        result = model.impact_map(q, dq)
        T_minus, V_minus = model.energy(q, dq)
        T_plus, V_plus = model.energy(result.q_plus, result.dq_plus)
        _, v_minus = link_states(p, q, dq)
        _, v_plus, dq_post = post_impact_link_states(model, q, result)
        assert T_minus == pytest.approx(kinetic_energy(p, v_minus, dq), rel=1e-13)
        assert T_plus == pytest.approx(kinetic_energy(p, v_plus, dq_post), rel=1e-12)
        assert T_plus <= T_minus * (1 + 1e-12), (T_minus, T_plus)
        # the impact takes no time: the robot does not move, its potential energy is kept
        # (V is measured from the ground, and both feet are on it)
        assert V_plus == pytest.approx(V_minus, rel=1e-13)


def test_impact_map_is_linear_in_the_pre_impact_velocity(model):
    """At a fixed configuration the rigid impact is a linear map of dq-."""
    for q, dq in pre_impact_states(model, n=5):
        a = model.impact_map(q, dq)
        b = model.impact_map(q, 2.5 * dq)
        c = model.impact_map(q, dq + 2.5 * dq)
        np.testing.assert_allclose(b.dq_plus, 2.5 * a.dq_plus, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(c.dq_plus, a.dq_plus + b.dq_plus, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(c.impulse, a.impulse + b.impulse, rtol=1e-12, atol=1e-12)
