"""Single-support dynamics: structure of D and C, forward dynamics, energy, kinematics.

Independent references: the numpy kinematics of conftest (written from SPEC section 3),
finite differences, and the power balance of the equations of motion.
"""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest
from conftest import (
    LINKS,
    POINTS,
    angular_momentum_ccw,
    de,
    e,
    jacobian,
    kinetic_energy,
    link_inertias,
    link_masses,
    link_states,
    point_coefficients,
    position,
    random_configuration,
    random_velocity,
    relative_angles,
    velocity,
)
from scipy.integrate import solve_ivp

from rabbit_codegen import dynamics as sym_dynamics

N_SAMPLES = 20


def scale_tol(tol: float, *arrays) -> float:
    """tol relative to the magnitude of the quantities compared (at least 1)."""
    return tol * max(1.0, *(float(np.max(np.abs(a))) for a in arrays))


# ---------------------------------------------------------------- mass matrix and gravity


def test_mass_matrix_symmetric_positive_definite(any_model):
    rng = np.random.default_rng(1)
    for _ in range(N_SAMPLES):
        q = rng.uniform(-np.pi, np.pi, 5)
        D = any_model.mass_matrix(q)
        assert D.shape == (5, 5)
        np.testing.assert_allclose(D, D.T, rtol=0, atol=1e-14 * np.max(np.abs(D)))
        eig = np.linalg.eigvalsh(0.5 * (D + D.T))
        assert eig.min() > 0, f"D(q) not positive definite at q={q}: eigenvalues {eig}"


def test_mass_matrix_and_gravity_match_numpy_reference(any_model):
    """D = sum m J^T J + diag(I), G = g sum m dy_com/dq, from the SPEC's kinematics."""
    p = any_model.params
    m, inertia = link_masses(p), link_inertias(p)
    rng = np.random.default_rng(2)
    for _ in range(N_SAMPLES):
        q = rng.uniform(-np.pi, np.pi, 5)
        D_ref = np.diag(inertia).astype(float)
        G_ref = np.zeros(5)
        for i, link in enumerate(LINKS):
            J = jacobian(p, link, q)
            D_ref += m[i] * J.T @ J
            G_ref += m[i] * p.gravity * J[1]
        np.testing.assert_allclose(any_model.mass_matrix(q), D_ref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(
            any_model.gravity_vector(q), G_ref, rtol=0, atol=scale_tol(1e-12, G_ref)
        )


def test_rotor_inertia_option_adds_reflected_inertia_on_relative_angles(model):
    """include_rotor_inertia adds J_r N^2 (dphi/dq)^T (dphi/dq) to D (symbolic layer).

    Evaluated on codegen's CasADi expressions: generating and compiling a third model would
    only repeat what the uniform model already exercises.
    """
    p = model.params
    p_rotor = dataclasses.replace(p, include_rotor_inertia=True)
    reflected = p.rotor_inertia * p.gear_ratio**2
    assert p.reflected_inertia == 0 and p_rotor.reflected_inertia == reflected > 0
    qs, dqs = ca.SX.sym("q", 5), ca.SX.sym("dq", 5)
    f = ca.Function(
        "f",
        [qs, dqs],
        [
            sym_dynamics.mass_matrix(qs, p_rotor) - sym_dynamics.mass_matrix(qs, p),
            sym_dynamics.coriolis_matrix(qs, dqs, p_rotor)
            - sym_dynamics.coriolis_matrix(qs, dqs, p),
            sym_dynamics.gravity_vector(qs, p_rotor) - sym_dynamics.gravity_vector(qs, p),
        ],
    )
    dphi_dq = np.array(
        [relative_angles(np.eye(5)[k]) - relative_angles(np.zeros(5)) for k in range(5)]
    ).T
    rng = np.random.default_rng(3)
    for _ in range(5):
        dD, dC, dG = (np.array(x) for x in f(random_configuration(rng), random_velocity(rng)))
        np.testing.assert_allclose(dD, reflected * dphi_dq.T @ dphi_dq, rtol=0, atol=1e-12)
        # the added inertia is constant in q: no velocity product or gravity terms
        np.testing.assert_allclose(dC, 0, atol=1e-12)
        np.testing.assert_allclose(dG, 0, atol=1e-12)


# ---------------------------------------------------------------- Coriolis matrix


def _dD_dt_symbolic(p, q, dq) -> np.ndarray:
    """dD/dt = sum_i dD/dq_i dq_i, from the symbolic jacobian of codegen's D(q)."""
    qs = ca.SX.sym("q", 5)
    D = sym_dynamics.mass_matrix(qs, p)
    dD = ca.Function("dD", [qs], [ca.jacobian(ca.vec(D), qs)])
    return np.array(dD(q) @ dq).reshape(5, 5, order="F")


def _dD_dt_finite_difference(model, q, dq, h=1e-3) -> np.ndarray:
    """4th-order central difference of the compiled D along dq: d/ds D(q + s dq) at s = 0.

    Truncation error h^4/30 |d^5 D/ds^5| ~ 3e-14 |D| |dq|^5 for trigonometric entries,
    round-off ~ (3/2) eps |D| / h ~ 3e-13 |D|: 1e-9 |D| (1 + |dq|)^5 bounds both with margin.
    """
    f = model.mass_matrix
    return (-f(q + 2 * h * dq) + 8 * f(q + h * dq) - 8 * f(q - h * dq) + f(q - 2 * h * dq)) / (
        12 * h
    )


def test_dDdt_minus_2C_is_skew_symmetric(any_model):
    rng = np.random.default_rng(4)
    for _ in range(N_SAMPLES):
        q, dq = rng.uniform(-np.pi, np.pi, 5), random_velocity(rng, 3.0)
        C = any_model.coriolis_matrix(q, dq)
        D = any_model.mass_matrix(q)
        # exact derivative (symbolic)
        N = _dD_dt_symbolic(any_model.params, q, dq) - 2 * C
        np.testing.assert_allclose(N + N.T, 0, atol=scale_tol(1e-12, D) * (1 + np.abs(dq).max()))
        # and independently of CasADi: a finite difference of the compiled D
        dD_fd = _dD_dt_finite_difference(any_model, q, dq)
        N_fd = dD_fd - 2 * C
        tol = 1e-9 * np.max(np.abs(D)) * (1 + np.abs(dq).max()) ** 5
        np.testing.assert_allclose(N_fd + N_fd.T, 0, atol=tol)


def test_coriolis_matrix_consistent_with_bias_and_gravity(any_model):
    """bias = C dq + G, with C dq = dD/dt dq - 1/2 d(dq^T D dq)/dq (Lagrange)."""
    rng = np.random.default_rng(5)
    for _ in range(N_SAMPLES):
        q, dq = random_configuration(rng), random_velocity(rng, 3.0)
        C = any_model.coriolis_matrix(q, dq)
        G = any_model.gravity_vector(q)
        h = any_model.bias(q, dq)
        np.testing.assert_allclose(h, C @ dq + G, rtol=0, atol=scale_tol(1e-12, h))
        # Lagrange's C dq from derivatives of the compiled D (central differences in q)
        # error ~ eps^2 |D'''| |dq|^2 + eps_machine |D| |dq|^2 / eps ~ 1e-9 (1 + |dq|^2)
        eps = 1e-6
        D = any_model.mass_matrix
        grad_T = np.array(
            [0.5 * dq @ (D(q + eps * ek) - D(q - eps * ek)) @ dq / (2 * eps) for ek in np.eye(5)]
        )
        dDdt = _dD_dt_symbolic(any_model.params, q, dq)
        np.testing.assert_allclose(C @ dq, dDdt @ dq - grad_T, rtol=0, atol=1e-7 * (1 + dq @ dq))


# ---------------------------------------------------------------- input matrix, forward dynamics


def test_input_matrix_is_transpose_of_relative_angle_jacobian(model):
    """B = (d phi / d q)^T, phi from SPEC section 3, and 1^T B = 0."""
    B = model.input_matrix
    assert B.shape == (5, 4)
    dphi_dq = np.array(
        [relative_angles(np.eye(5)[k]) - relative_angles(np.zeros(5)) for k in range(5)]
    ).T
    np.testing.assert_array_equal(B, dphi_dq.T)
    np.testing.assert_array_equal(np.ones(5) @ B, np.zeros(4))


def test_forward_dynamics_satisfies_equations_of_motion(any_model):
    B = any_model.input_matrix
    rng = np.random.default_rng(6)
    for _ in range(N_SAMPLES):
        q, dq = rng.uniform(-np.pi, np.pi, 5), random_velocity(rng, 3.0)
        u, tau = rng.uniform(-150, 150, 4), rng.uniform(-20, 20, 4)
        ddq = any_model.forward_dynamics(q, dq, u, tau)
        lhs = any_model.mass_matrix(q) @ ddq + any_model.coriolis_matrix(q, dq) @ dq
        lhs += any_model.gravity_vector(q)
        rhs = B @ (u + tau)
        np.testing.assert_allclose(lhs, rhs, rtol=0, atol=scale_tol(1e-11, rhs, lhs))
        # defaults: u = tau_dist = 0
        ddq0 = any_model.forward_dynamics(q, dq)
        np.testing.assert_allclose(
            any_model.mass_matrix(q) @ ddq0 + any_model.bias(q, dq), 0, atol=1e-10
        )
        # tau_dist enters exactly like u
        np.testing.assert_allclose(
            any_model.forward_dynamics(q, dq, u + tau), ddq, rtol=0, atol=scale_tol(1e-12, ddq)
        )


def test_stance_force_is_total_mass_times_com_acceleration_plus_gravity(model):
    """F = M (p_com'' + (0, g)), p_com'' from the numpy kinematics.

    Each point is sum_k A_k e(q_k), so its acceleration is
    sum_k A_k (e'(q_k) ddq_k - e(q_k) dq_k^2).
    """
    p = model.params
    m = link_masses(p)
    coeff = point_coefficients(p)
    rng = np.random.default_rng(7)
    for _ in range(N_SAMPLES):
        q, dq = random_configuration(rng), random_velocity(rng, 3.0)
        ddq = model.forward_dynamics(q, dq, rng.uniform(-50, 50, 4))
        acc = (
            sum(
                m[i] * coeff[link] @ (de(q) * ddq[:, None] - e(q) * (dq**2)[:, None])
                for i, link in enumerate(LINKS)
            )
            / m.sum()
        )
        expected = p.total_mass * (acc + np.array([0.0, p.gravity]))
        force = model.stance_force(q, dq, ddq)
        np.testing.assert_allclose(force, expected, rtol=0, atol=scale_tol(1e-12, expected))


# ---------------------------------------------------------------- kinematics, energy, momentum


def test_kinematics_follow_spec_formulas(any_model):
    p = any_model.params
    m = link_masses(p)
    rng = np.random.default_rng(8)
    for _ in range(N_SAMPLES):
        q = rng.uniform(-np.pi, np.pi, 5)
        kin = any_model.kinematics(q)
        for name in POINTS:
            np.testing.assert_allclose(kin[name], position(p, name, q), rtol=0, atol=1e-14)
        com = sum(m[i] * position(p, link, q) for i, link in enumerate(LINKS)) / m.sum()
        np.testing.assert_allclose(kin["com"], com, rtol=0, atol=1e-14)


def test_vertical_links_have_angle_half_pi(model):
    """SPEC section 3: a vertical link has q = pi/2; standing straight puts the hip at l_t+l_f."""
    p = model.params
    kin = model.kinematics(np.full(5, np.pi / 2))
    np.testing.assert_allclose(kin["hip"], [0.0, p.tibia.length + p.femur.length], atol=1e-15)
    np.testing.assert_allclose(
        kin["head"], [0.0, p.tibia.length + p.femur.length + p.torso.length], atol=1e-15
    )
    np.testing.assert_allclose(kin["foot_sw"], [0.0, 0.0], atol=1e-15)
    # a stance tibia with q1 > pi/2 leans forward: the knee is ahead of the foot
    assert model.kinematics(np.array([2.0, 2.0, 1.6, 1.2, 1.2]))["knee_st"][0] > 0


def test_swing_foot_position_and_velocity(any_model):
    p = any_model.params
    rng = np.random.default_rng(9)
    for _ in range(N_SAMPLES):
        q, dq = rng.uniform(-np.pi, np.pi, 5), random_velocity(rng, 3.0)
        pos, vel = any_model.swing_foot(q, dq)
        np.testing.assert_allclose(pos, position(p, "foot_sw", q), rtol=0, atol=1e-14)
        np.testing.assert_allclose(vel, velocity(p, "foot_sw", q, dq), rtol=0, atol=1e-13)
        h = 1e-6  # central difference: error ~ h^2 |x'''| + eps / h ~ 1e-10
        fd = (any_model.swing_foot(q + h * dq, dq)[0] - any_model.swing_foot(q - h * dq, dq)[0]) / (
            2 * h
        )
        np.testing.assert_allclose(vel, fd, rtol=0, atol=1e-8 * (1 + np.abs(dq).max()))


def test_energy_and_angular_momentum_match_numpy_reference(any_model):
    p = any_model.params
    m = link_masses(p)
    rng = np.random.default_rng(10)
    for _ in range(N_SAMPLES):
        q, dq = random_configuration(rng), random_velocity(rng, 3.0)
        r, v = link_states(p, q, dq)
        T, V = any_model.energy(q, dq)
        assert T == pytest.approx(kinetic_energy(p, v, dq), rel=1e-13, abs=1e-13)
        assert V == pytest.approx(p.gravity * float(m @ r[:, 1]), rel=1e-13)
        np.testing.assert_allclose(T, 0.5 * dq @ any_model.mass_matrix(q) @ dq, rtol=1e-13)
        # xi2 is clockwise positive: minus the counter-clockwise angular momentum
        H = angular_momentum_ccw(p, r, v, dq, about=np.zeros(2))
        assert any_model.angular_momentum(q, dq) == pytest.approx(-H, rel=1e-12, abs=1e-12)


# ---------------------------------------------------------------- energy along trajectories


def _integrate(model, q0, dq0, u, tau, t_end=0.5):
    def rhs(_t, x):
        return np.concatenate([x[5:], model.forward_dynamics(x[:5], x[5:], u, tau)])

    sol = solve_ivp(
        rhs,
        (0.0, t_end),
        np.concatenate([q0, dq0]),
        method="DOP853",
        rtol=1e-13,
        atol=1e-13,
        t_eval=np.linspace(0.0, t_end, 101),
    )
    assert sol.success, sol.message
    return sol


def test_energy_conserved_without_input(any_model):
    """u = 0: T + V is constant along a 0.5 s single-support motion (to 1e-8 relative)."""
    m = any_model
    q0 = np.array([1.8, 2.0, 1.55, 1.3, 1.1])
    dq0 = np.array([0.9, -0.4, 0.3, 1.2, -0.7])
    sol = _integrate(m, q0, dq0, np.zeros(4), np.zeros(4))
    E = np.array([sum(m.energy(x[:5], x[5:])) for x in sol.y.T])
    T = np.array([m.energy(x[:5], x[5:])[0] for x in sol.y.T])
    assert T.max() - T.min() > 10.0, "the motion must exchange energy for the test to mean much"
    drift = np.max(np.abs(E - E[0])) / abs(E[0])
    assert drift < 1e-8, f"{m.params.name}: relative energy drift {drift:.2e}"


def test_work_of_constant_torques_equals_energy_change(model):
    """Constant u, tau: d(T+V)/dt = (u+tau) . dphi/dt, so T + V - (u+tau) . phi is constant."""
    rng = np.random.default_rng(11)
    q0, dq0 = random_configuration(rng), random_velocity(rng)
    u, tau = rng.uniform(-30, 30, 4), rng.uniform(-5, 5, 4)
    sol = _integrate(model, q0, dq0, u, tau)
    W = np.array([(u + tau) @ relative_angles(x[:5]) for x in sol.y.T])
    E = np.array([sum(model.energy(x[:5], x[5:])) for x in sol.y.T])
    assert np.max(np.abs(W - W[0])) > 1.0, "the torques must do work for the test to mean much"
    drift = np.max(np.abs((E - W) - (E[0] - W[0]))) / abs(E[0])
    assert drift < 1e-8, f"energy balance violated by {drift:.2e} (relative)"
