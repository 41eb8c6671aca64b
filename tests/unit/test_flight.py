"""The stance foot in the air (issue 19): rabbit_flight_dynamics, the free robot, and
rabbit_foot_inverse_inertia, its response to an impulse on the stance foot (the landing).

Independent references: the numpy kinematics of conftest (link positions and velocities with
the stance foot moving), the energy of the free robot, Newton's law for its centre of mass,
and impulse-momentum balances; not codegen's floating model.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import (
    angular_momentum_ccw,
    kinetic_energy,
    link_masses,
    link_states,
    random_configuration,
    random_velocity,
    relative_angles,
)
from scipy.integrate import simpson


@pytest.fixture(scope="module")
def fns(model):
    lib = model.library
    return lib["rabbit_flight_dynamics"], lib["rabbit_foot_inverse_inertia"]


def _energy(p, x) -> float:
    """T + V of the free robot at X = (q, dq, x_f, dx_f, y_f, dy_f) (numpy kinematics)."""
    q, dq = x[:5], x[5:10]
    r, v = link_states(p, q, dq, base_position=(x[10], x[12]), base_velocity=(x[11], x[13]))
    return kinetic_energy(p, v, dq) + p.gravity * float(link_masses(p) @ r[:, 1])


def _momentum(p, x) -> np.ndarray:
    """Linear momentum of the free robot at X [kg m/s]."""
    _, v = link_states(p, x[:5], x[5:10], base_velocity=(x[11], x[13]))
    return link_masses(p) @ v


def _rk4_flight(dynamics, x0, u, tau, dt, n):
    def f(x):
        ddq, dd_f = (np.asarray(a).ravel() for a in dynamics(x[:5], x[5:10], u, tau))
        return np.concatenate([x[5:10], ddq, [x[11], dd_f[0], x[13], dd_f[1]]])

    xs, x = [x0], x0
    for _ in range(n):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        xs.append(x)
    return np.array(xs)


@pytest.mark.parametrize("torques", ["none", "constant"])
def test_flight_energy_balance_and_ballistic_momentum(model, fns, torques):
    """Both feet in the air over 50 ms of RK4 (dt = 0.1 ms): d(T + V)/dt = (u + tau) .
    dphi/dt (without torques the energy is constant), and the only external force is
    gravity, so the linear momentum changes by exactly -M g t vertically and not at all
    horizontally, whatever the joint torques."""
    p = model.params
    dynamics, _ = fns
    rng = np.random.default_rng(23)
    q0, dq0 = random_configuration(rng), random_velocity(rng, 1.0)
    if torques == "none":
        u, tau = np.zeros(4), np.zeros(4)
    else:
        u, tau = rng.uniform(-40, 40, 4), rng.uniform(-10, 10, 4)
    x0 = np.concatenate([q0, dq0, [0.0, 0.3, 0.0, 0.5]])
    dt, n = 1e-4, 500
    xs = _rk4_flight(dynamics, x0, u, tau, dt, n)
    E = np.array([_energy(p, x) for x in xs])
    power = np.array([relative_angles(x[5:10]) for x in xs]) @ (u + tau)
    work = simpson(power, dx=dt)
    scale = max(1.0, np.abs(E).max())
    assert abs((E[-1] - E[0]) - work) <= 1e-9 * scale, (E[-1] - E[0], work)
    P0, P1 = _momentum(p, xs[0]), _momentum(p, xs[-1])
    M = link_masses(p).sum()
    np.testing.assert_allclose(P1 - P0, [0.0, -M * p.gravity * n * dt], rtol=0, atol=1e-9 * M)


def test_foot_impulse_response_is_the_momentum_balance(model, fns):
    """An impulse P on the stance foot of the free robot: dq jumps by Y P and the foot's
    velocity by G P, where the linear momentum jumps by P and the angular momentum about the
    foot is kept (the impulse acts there). G is symmetric positive definite, and the
    landing impulse P = -G^-1 v_f stops the foot."""
    p = model.params
    _, inertia = fns
    rng = np.random.default_rng(29)
    worst = 0.0
    for _ in range(100):
        q, dq = random_configuration(rng), random_velocity(rng, 1.0)
        v_f = rng.uniform(-0.5, 0.5, 2)
        Y, G = (np.asarray(a) for a in inertia(q))
        np.testing.assert_allclose(G, G.T, rtol=0, atol=1e-14 * np.abs(G).max())
        assert np.all(np.linalg.eigvalsh(G) > 0)
        P = -np.linalg.solve(G, v_f)
        dq_plus, v_plus = dq + Y @ P, v_f + G @ P
        assert np.abs(v_plus).max() <= 1e-12 * max(1.0, np.abs(v_f).max())
        r, v_minus = link_states(p, q, dq, base_velocity=v_f)
        _, v_after = link_states(p, q, dq_plus, base_velocity=v_plus)
        m = link_masses(p)
        scale = max(1.0, np.abs(P).max())
        worst = max(worst, np.abs(m @ (v_after - v_minus) - P).max() / scale)
        H0 = angular_momentum_ccw(p, r, v_minus, dq, about=np.zeros(2))
        H1 = angular_momentum_ccw(p, r, v_after, dq_plus, about=np.zeros(2))
        worst = max(worst, abs(H1 - H0) / max(1.0, abs(H0)))
    assert worst <= 1e-12, worst
