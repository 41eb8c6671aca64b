"""Robust-walking kernels (issue 19): the stance reaction affine in u, the generalized
momentum of the disturbance observer, and the sliding (Coulomb) stance foot.

Independent references: the stuck forward dynamics and stance force (tested in
test_dynamics against the numpy kinematics of conftest), finite differences along
trajectories, Newton's law for the whole robot and the energy balance written with the
numpy kinematics of conftest (not with codegen's floating model).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import (
    LINKS,
    angular_momentum_ccw,
    de,
    e,
    jacobian,
    kinetic_energy,
    link_masses,
    link_states,
    point_coefficients,
    position,
    random_configuration,
    random_velocity,
    relative_angles,
)
from scipy.integrate import solve_ivp

N_SAMPLES = 200


def _rel(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(1.0, np.max(np.abs(b))))


@pytest.fixture(scope="module")
def fns(model):
    lib = model.library
    names = (
        "rabbit_stance_reaction_affine",
        "rabbit_momentum",
        "rabbit_momentum_rate_free",
        "rabbit_sliding_dynamics",
    )
    return {n[len("rabbit_") :]: lib[n] for n in names}


def _com_acceleration(p, q, dq, ddq) -> np.ndarray:
    """p_com'' from the numpy kinematics: each point is sum_k A_k e(q_k)."""
    m, coeff = link_masses(p), point_coefficients(p)
    acc = sum(
        m[i] * coeff[link] @ (de(q) * ddq[:, None] - e(q) * (dq**2)[:, None])
        for i, link in enumerate(LINKS)
    )
    return acc / m.sum()


def _com_jacobian(p, q) -> np.ndarray:
    m = link_masses(p)
    return sum(m[i] * jacobian(p, link, q) for i, link in enumerate(LINKS)) / m.sum()


# ---------------------------------------------------------------- 1. stance reaction affine in u


def test_stance_reaction_is_affine_in_u_and_equals_the_stance_force(model, fns):
    """F0 + Fu u == rabbit_stance_force(q, dq, rabbit_forward_dynamics(q, dq, u, tau))."""
    rng = np.random.default_rng(190)
    worst = 0.0
    for _ in range(N_SAMPLES):
        q, dq = random_configuration(rng), random_velocity(rng, 3.0)
        u, tau = rng.uniform(-150, 150, 4), rng.uniform(-100, 100, 4)
        F0, Fu = fns["stance_reaction_affine"](q, dq, tau)
        Fu = np.asarray(Fu).reshape(2, 4)
        want = model.stance_force(q, dq, model.forward_dynamics(q, dq, u, tau))
        worst = max(worst, _rel(F0 + Fu @ u, want))
        # F0 is the reaction at u = 0, with the disturbance
        zero = model.stance_force(q, dq, model.forward_dynamics(q, dq, np.zeros(4), tau))
        worst = max(worst, _rel(F0, zero))
    assert worst <= 1e-10, worst


def test_stance_reaction_affine_axes_are_those_of_the_stance_force(model, fns):
    """Standing still, straight: F = (0, M g); F_y grows with a torque that lifts the COM."""
    p = model.params
    q = np.full(5, np.pi / 2)
    F0, _ = fns["stance_reaction_affine"](q, np.zeros(5), np.zeros(4))
    np.testing.assert_allclose(F0, [0.0, p.total_mass * p.gravity], atol=1e-10)


# ---------------------------------------------------------------- 2. generalized momentum


def test_momentum_is_D_dq_and_sums_to_xi2(model, fns):
    rng = np.random.default_rng(191)
    for _ in range(20):
        q, dq = random_configuration(rng), random_velocity(rng, 3.0)
        (pm,) = fns["momentum"](q, dq)
        n, p2, _ = fns["momentum_rate_free"](q, dq)
        np.testing.assert_allclose(pm, model.mass_matrix(q) @ dq, rtol=0, atol=1e-13)
        np.testing.assert_array_equal(pm, p2)
        assert pm.sum() == pytest.approx(model.angular_momentum(q, dq), rel=1e-13, abs=1e-13)
        # n = C^T dq - G with the Christoffel C (dD/dt = C + C^T)
        C, G = model.coriolis_matrix(q, dq), model.gravity_vector(q)
        assert _rel(n, C.T @ dq - G) <= 1e-12


def _trajectory(model, u, tau, t_end=0.4, seed=192):
    rng = np.random.default_rng(seed)
    q0, dq0 = random_configuration(rng), random_velocity(rng)

    def rhs(_t, x):
        return np.concatenate([x[5:], model.forward_dynamics(x[:5], x[5:], u, tau)])

    sol = solve_ivp(
        rhs, (0.0, t_end), np.concatenate([q0, dq0]), "DOP853", rtol=1e-12, atol=1e-12,
        dense_output=True,
    )  # fmt: skip
    assert sol.success, sol.message
    return sol


def test_momentum_rate_along_a_trajectory(model, fns):
    """dp/dt (central differences of p along a simulated motion) == B (u + tau) + n."""
    B = model.input_matrix
    rng = np.random.default_rng(193)
    u, tau = rng.uniform(-60, 60, 4), rng.uniform(-30, 30, 4)
    sol = _trajectory(model, u, tau)

    def p_at(t):
        x = sol.sol(t)
        return fns["momentum"](x[:5], x[5:])[0]

    h, worst, scale = 1e-4, 0.0, 0.0
    for t in np.linspace(0.01, 0.39, 39):
        x = sol.sol(t)
        n, _, _ = fns["momentum_rate_free"](x[:5], x[5:])
        fd = (-p_at(t + 2 * h) + 8 * p_at(t + h) - 8 * p_at(t - h) + p_at(t - 2 * h)) / (12 * h)
        want = B @ (u + tau) + n
        worst, scale = max(worst, np.abs(fd - want).max()), max(scale, np.abs(want).max())
    # dense-output interpolation error ~1e-11, amplified by 1/h in the difference
    assert worst <= 1e-5 * scale, (worst, scale)


def joint_torques_from_r(r, c) -> np.ndarray:
    """The mapping the doc of rabbit_momentum_rate_free states: r = B d + c a solved for d
    (a = 1^T r / 1^T c, then B^+ of the rest), written out."""
    rb = r - (r.sum() / c.sum()) * c
    return np.array([-rb[0], -(rb[0] + rb[1]), -(rb[3] + rb[4]), -rb[4]])


def test_momentum_observer_converges_at_the_rate_of_its_gain(model, fns):
    """r = K_O (p - p0 - int(B u + n + r)) obeys dr/dt = K_O (B tau - r): along a motion
    under constant u and an unknown constant tau, r = B tau (1 - exp(-K_O t)), and B^+ r
    (numpy's pinv, and the doc's closed form) is the joint-torque disturbance."""
    B = model.input_matrix
    K = 40.0
    rng = np.random.default_rng(194)
    q0, dq0 = random_configuration(rng), random_velocity(rng)
    u, tau = rng.uniform(-60, 60, 4), rng.uniform(-40, 40, 4)
    p0 = fns["momentum"](q0, dq0)[0]

    def rhs(_t, x):
        q, dq, integral = x[:5], x[5:10], x[10:]
        n, pm, _ = fns["momentum_rate_free"](q, dq)
        r = K * (pm - p0 - integral)
        ddq = model.forward_dynamics(q, dq, u, tau)
        return np.concatenate([dq, ddq, B @ u + n + r])

    ts = np.linspace(0.0, 0.3, 31)
    x0 = np.concatenate([q0, dq0, np.zeros(5)])
    sol = solve_ivp(rhs, (0, 0.3), x0, "DOP853", rtol=1e-11, atol=1e-11, t_eval=ts)
    assert sol.success
    worst = 0.0
    for t, x in zip(sol.t, sol.y.T):
        _, pm, c = fns["momentum_rate_free"](x[:5], x[5:10])
        r = K * (pm - p0 - x[10:])
        want = B @ tau * (1 - np.exp(-K * t))
        worst = max(worst, np.abs(r - want).max())
        np.testing.assert_allclose(np.linalg.pinv(B) @ r, joint_torques_from_r(r, c), atol=1e-9)
    assert worst <= 1e-6 * np.abs(B @ tau).max(), worst
    d_end = joint_torques_from_r(r, c)
    np.testing.assert_allclose(d_end, tau * (1 - np.exp(-K * 0.3)), rtol=1e-6)
    # the relabeling at impact: R B d = B (d4, d3, d2, d1)
    d = rng.standard_normal(4)
    np.testing.assert_array_equal(model.relabel_matrix @ B @ d, B @ d[::-1])


def test_slide_direction_is_M_times_the_com_jacobian(model, fns):
    """c = M dx_com/dq: central differences of the numpy COM (conftest's kinematics)."""
    p = model.params
    m, coeff = link_masses(p), point_coefficients(p)

    def x_com(q):
        return sum(m[i] * (coeff[link] @ e(q))[0] for i, link in enumerate(LINKS)) / m.sum()

    rng = np.random.default_rng(195)
    for _ in range(10):
        q = random_configuration(rng)
        c = fns["momentum_rate_free"](q, np.zeros(5))[2]
        fd = np.array([(x_com(q + h) - x_com(q - h)) / 2e-6 for h in 1e-6 * np.eye(5)])
        assert _rel(c, m.sum() * fd) <= 1e-8


def test_the_observer_separates_a_slide_from_a_joint_disturbance(model, fns):
    """Along the sliding dynamics (rabbit_sliding_dynamics: any foot velocity, friction of
    either sign) the pinned model's momentum residual dp/dt - B u - n is B tau - c ddx_f;
    the doc's mapping recovers tau from it exactly, where B^+ alone (1^T r dropped) does not.
    (The velocity terms in dx_f cancel: dc/dq = M d^2 x_com/dq^2 is symmetric.)"""
    B = model.input_matrix
    rng = np.random.default_rng(196)
    worst, plain = 0.0, 0.0
    for _ in range(50):
        q, dq = random_configuration(rng), random_velocity(rng, 3.0)
        u, tau = rng.uniform(-80, 80, 4), rng.uniform(-100, 100, 4)
        mu_s = rng.choice([-1.0, 1.0]) * rng.uniform(0.1, 0.9)
        ddq, ddxf, _, _ = fns["sliding_dynamics"](q, dq, u, tau, np.array([mu_s]))
        n, _, c = fns["momentum_rate_free"](q, dq)
        C, G = model.coriolis_matrix(q, dq), model.gravity_vector(q)
        # dp/dt = dD/dt dq + D ddq = n + h + D ddq (h = C dq + G), less B u + n
        r = C @ dq + G + model.mass_matrix(q) @ ddq - B @ u
        np.testing.assert_allclose(r, B @ tau - c * float(ddxf[0]), atol=1e-9 * np.abs(r).max())
        worst = max(worst, np.abs(joint_torques_from_r(r, c) - tau).max())
        plain = max(plain, np.abs(np.linalg.pinv(B) @ r - tau).max())
    assert worst <= 1e-9 * 100, worst
    assert plain > 1.0, plain  # the slide's part would be taken for joint torque


# ---------------------------------------------------------------- 3. sliding stance foot


def _slide(fns, q, dq, u, tau, mu_s):
    ddq, ddxf, F, _ = fns["sliding_dynamics"](q, dq, u, tau, np.array([mu_s]))
    return ddq, float(ddxf[0]), F


def _kn(fns, q, mu_s) -> float:
    z = np.zeros(5)
    return float(fns["sliding_dynamics"](q, z, z[:4], z[:4], np.array([mu_s]))[3][0])


def test_sliding_at_the_stuck_friction_is_the_stuck_motion(model, fns):
    """mu_s = -F_x / F_y of the stuck reaction: the sliding model gives ddx_f = 0, the stuck
    ddq and the stuck reaction. With s = -sign(F_x required) (the direction the foot would
    go), mu below the ratio slides that way (ddx_f s > 0: consistent), mu above it would
    slide against itself (ddx_f s < 0: the stuck solution holds), wherever the slide is
    well posed (kn > 0 over the range of mu; kn is affine in mu_s)."""
    rng = np.random.default_rng(195)
    worst, tested, posed = 0.0, 0, 0
    for _ in range(N_SAMPLES):
        q, dq = random_configuration(rng), random_velocity(rng, 2.0)
        u, tau = rng.uniform(-150, 150, 4), rng.uniform(-50, 50, 4)
        ddq = model.forward_dynamics(q, dq, u, tau)
        F = model.stance_force(q, dq, ddq)
        if F[1] <= 1.0:
            continue  # lifting off: no friction question
        tested += 1
        ratio = -F[0] / F[1]
        s_ddq, s_ddx, s_F = _slide(fns, q, dq, u, tau, ratio)
        worst = max(worst, _rel(s_ddq, ddq), abs(s_ddx) / max(1.0, np.abs(ddq).max()))
        worst = max(worst, _rel(s_F, F))
        s = -np.sign(F[0])
        mu = abs(ratio)
        if min(_kn(fns, q, 0.5 * mu * s), _kn(fns, q, 1.5 * mu * s)) <= 0:
            continue  # Painleve: no unique slide to compare with (test_painleve_indicator)
        posed += 1
        assert _slide(fns, q, dq, u, tau, 0.5 * mu * s)[1] * s > 0
        assert _slide(fns, q, dq, u, tau, 1.5 * mu * s)[1] * s < 0
    assert tested > N_SAMPLES // 2 and posed > tested // 2, (tested, posed)
    assert worst <= 1e-10, worst


def test_painleve_indicator_is_the_foot_inverse_inertia(model, fns):
    """kn = G_nn - mu_s G_nt, G = the lower-right 2x2 of D_f^-1, D_f the floating mass matrix
    built here from the numpy kinematics: sum m [J_i I]^T [J_i I] + diag(I_i)."""
    p = model.params
    m, inertia = link_masses(p), np.array([p.tibia.inertia, p.femur.inertia, p.torso.inertia,
                                            p.femur.inertia, p.tibia.inertia])  # fmt: skip
    rng = np.random.default_rng(199)
    worst = 0.0
    for _ in range(50):
        q, mu_s = random_configuration(rng), rng.uniform(-1.5, 1.5)
        Df = np.zeros((7, 7))
        for i, link in enumerate(LINKS):
            J = np.hstack([jacobian(p, link, q), np.eye(2)])
            Df += m[i] * J.T @ J
            Df[i, i] += inertia[i]
        G = np.linalg.inv(Df)[5:, 5:]
        worst = max(worst, abs(_kn(fns, q, mu_s) - (G[1, 1] - mu_s * G[1, 0])) / G[1, 1])
    assert worst <= 1e-11, worst


def test_sliding_dynamics_obey_newton_and_the_joint_equations(model, fns):
    """Independent of codegen's floating model: whole-body Newton with the numpy COM,
    M (p_com'' + (ddx_f, 0) + (0, g)) = (-mu_s F_n, F_n), and the angular equations in the
    frame of the accelerating foot, D ddq + C dq + G + M J_com^T (ddx_f, 0) = B (u + tau)."""
    p = model.params
    M, B = p.total_mass, model.input_matrix
    rng = np.random.default_rng(196)
    worst_newton = worst_joint = 0.0
    for _ in range(N_SAMPLES):
        q, dq = random_configuration(rng), random_velocity(rng, 2.0)
        u, tau = rng.uniform(-150, 150, 4), rng.uniform(-50, 50, 4)
        mu_s = rng.uniform(-1.0, 1.0)
        ddq, ddxf, F = _slide(fns, q, dq, u, tau, mu_s)
        assert F[0] == pytest.approx(-mu_s * F[1], rel=1e-14, abs=1e-12)
        acc = _com_acceleration(p, q, dq, ddq) + np.array([ddxf, p.gravity])
        worst_newton = max(worst_newton, _rel(M * acc, F))
        lhs = model.mass_matrix(q) @ ddq + model.bias(q, dq)
        lhs += M * _com_jacobian(p, q).T @ np.array([ddxf, 0.0])
        worst_joint = max(worst_joint, _rel(lhs, B @ (u + tau)))
    assert worst_newton <= 1e-11 and worst_joint <= 1e-11, (worst_newton, worst_joint)


def _energy(p, q, dq, dxf) -> float:
    """T + V of the robot whose stance foot moves at (dx_f, 0) (numpy kinematics)."""
    r, v = link_states(p, q, dq, base_velocity=(dxf, 0.0))
    return kinetic_energy(p, v, dq) + p.gravity * float(link_masses(p) @ r[:, 1])


def _rk4_slide(fns, x0, u, tau, mu_s, dt, n):
    """RK4 on (q, dq, x_f, dx_f); returns the states and the normal force at each."""

    def f(x):
        ddq, ddxf, F = _slide(fns, x[:5], x[5:10], u, tau, mu_s)
        return np.concatenate([x[5:10], ddq, [x[11], ddxf]]), F[1]

    xs, fn = [x0], [f(x0)[1]]
    x = x0
    for _ in range(n):
        k1 = f(x)[0]
        k2 = f(x + 0.5 * dt * k1)[0]
        k3 = f(x + 0.5 * dt * k2)[0]
        k4 = f(x + dt * k3)[0]
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        xs.append(x)
        fn.append(f(x)[1])
    return np.array(xs), np.array(fn)


@pytest.mark.parametrize("torques", ["none", "constant"])
def test_energy_balance_while_sliding(model, fns, torques):
    """d(T + V)/dt = (u + tau) . dphi/dt - mu F_n |dx_f| (Coulomb friction dissipates;
    F_t dx_f = -mu F_n |dx_f|): with u = tau = 0 the energy decreases at exactly that rate.
    Checked over a 24 ms RK4 slide (dt = 0.1 ms): the energy change equals the integral of
    the power (Simpson), and the energy never increases without torques."""
    p = model.params
    mu = 0.7
    rng = np.random.default_rng(197)
    q0, dq0 = random_configuration(rng), random_velocity(rng, 1.0)
    if torques == "none":
        u, tau = np.zeros(4), np.zeros(4)
    else:
        u, tau = rng.uniform(-40, 40, 4), rng.uniform(-10, 10, 4)
    x0 = np.concatenate([q0, dq0, [0.0, 0.8]])  # the foot slides forward: s = +1
    dt, n = 1e-4, 240
    xs, fn = _rk4_slide(fns, x0, u, tau, mu, dt, n)
    assert np.all(xs[:, 11] > 0) and np.all(fn > 0), "the slide must go on the whole time"
    E = np.array([_energy(p, x[:5], x[5:10], x[11]) for x in xs])
    dphi = np.array([relative_angles(x[5:10]) for x in xs])  # phi is linear in q
    power = dphi @ (u + tau) - mu * fn * np.abs(xs[:, 11])
    work = dt / 3 * (power[0] + power[-1] + 4 * power[1:-1:2].sum() + 2 * power[2:-1:2].sum())
    dissipated = dt / 3 * np.sum((mu * fn * xs[:, 11])[[0, -1]]) + dt / 3 * (
        4 * (mu * fn * xs[:, 11])[1:-1:2].sum() + 2 * (mu * fn * xs[:, 11])[2:-1:2].sum()
    )
    assert dissipated > 0.2, "the slide must dissipate for the test to mean much"
    assert abs((E[-1] - E[0]) - work) <= 1e-6 * dissipated, (E[-1] - E[0], work)
    if torques == "none":
        assert np.all(np.diff(E) < 0)


def test_frictionless_slide_conserves_horizontal_momentum(model, fns):
    """mu = 0: no horizontal force, so M (dx_f + dx_com/dt relative) is constant."""
    p = model.params
    rng = np.random.default_rng(198)
    q0, dq0 = random_configuration(rng), random_velocity(rng, 1.0)
    u, tau = rng.uniform(-40, 40, 4), np.zeros(4)
    xs, fn = _rk4_slide(fns, np.concatenate([q0, dq0, [0.0, 0.3]]), u, tau, 0.0, 1e-4, 300)
    assert np.all(fn > 0)
    px = [
        p.total_mass * (x[11] + (_com_jacobian(p, x[:5]) @ x[5:10])[0]) for x in xs
    ]  # fmt: skip
    assert np.ptp(px) <= 1e-9 * max(1.0, np.abs(px).max()), np.ptp(px)


def test_painleve_on_the_family_orbit(fns):
    """The docs' numbers: on the family orbit at 1.0 m/s a backward slide (s = -1) is Painleve
    from mu about 0.61 late in the step (none for sigma <= 0.5), a forward one from about 0.96."""
    from math import comb

    from rabbit.gait import load_gait

    family = load_gait("family")
    gait = family.gait(family.chart(1.0)[0])
    orbit, beta = gait.orbit(), gait.beta
    M = beta.shape[1] - 1
    back, fwd = [], []
    for sigma, theta in zip(orbit["sigma"], orbit["theta"]):
        bern = np.array([comb(M, k) * sigma**k * (1 - sigma) ** (M - k) for k in range(M + 1)])
        q = np.concatenate([[theta], beta @ bern])
        k0 = _kn(fns, q, 0.0)
        k1 = _kn(fns, q, 1.0) - k0  # kn is affine in mu_s
        back.append((k0 / k1 if k1 > 0 else np.inf, sigma))
        fwd.append(-k0 / k1 if k1 < 0 else np.inf)
    mu_back, sigma_back = min(back)
    assert 0.58 < mu_back < 0.65 and 0.6 < sigma_back < 0.85, (mu_back, sigma_back)
    assert all(mu == np.inf for mu, s in back if s <= 0.5)
    assert 0.9 < min(fwd) < 1.0, min(fwd)


# ---------------------------------------------------------------- impact while sliding


def test_sliding_impact_map(model):
    """rabbit_sliding_impact_map: at v_f = 0 it is rabbit_impact_map; with the old stance
    foot moving at v_f (sliding, or in the air), the impulse is the change of linear momentum
    and the angular momentum about the impact point is kept, with every pre-impact velocity
    v_f faster (numpy)."""
    from test_impact import post_impact_link_states, pre_impact_states

    from rabbit.model import ImpactResult

    p = model.params
    m = link_masses(p)
    f = model.library["rabbit_sliding_impact_map"]
    rng = np.random.default_rng(200)
    worst = 0.0
    for q, dq in pre_impact_states(model):
        plain = model.impact_map(q, dq)
        at_rest = f(q, dq, np.zeros(2))
        for a, b in zip(at_rest, (plain.q_plus, plain.dq_plus, plain.impulse,
                                  plain.liftoff_velocity)):  # fmt: skip
            np.testing.assert_allclose(a, b, rtol=0, atol=1e-12 * max(1.0, np.abs(b).max()))
        dxf, dyf = rng.uniform(-0.5, 0.5), rng.choice([0.0, rng.uniform(-0.2, 0.2)])
        result = ImpactResult(*f(q, dq, np.array([dxf, dyf])))
        r, v_minus = link_states(p, q, dq, base_velocity=(dxf, dyf))
        r_plus, v_plus, dq_post = post_impact_link_states(model, q, result)
        scale = max(1.0, np.abs(m @ v_minus).max())
        worst = max(worst, np.abs(result.impulse - m @ (v_plus - v_minus)).max() / scale)
        p_sw = position(p, "foot_sw", q)
        H_minus = angular_momentum_ccw(p, r, v_minus, dq, about=p_sw)
        H_plus = angular_momentum_ccw(p, r_plus, v_plus, dq_post, about=p_sw)
        worst = max(worst, abs(H_plus - H_minus) / max(1.0, abs(H_minus)))
        # the sliding foot's velocity changes the result (linearly in dx_f)
        assert np.abs(result.dq_plus - plain.dq_plus).max() > 1e-3 * abs(dxf)
    assert worst <= 1e-12, worst
