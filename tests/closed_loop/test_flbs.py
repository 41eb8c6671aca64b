"""The FLBS low level (SPEC section 6) as generated C: its Lyapunov identity and convergence.

References: the closed form dV_L/dt = -sum(l1 z1^2 + l2 z2^2 + l3 S_L^2 + k|S_L|) computed
here in numpy from the outputs, central finite differences along the generated vector field
(with a moving beta and a disturbance), and rabbit_codegen.vhc.lie_derivatives (the VHC layer's
own Lie derivatives, a separate code path) for d2y/dt2 at fixed beta.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from conftest import requires_gcc
from control_support import walk_from

from rabbit.sim.low_level import LowLevel
from rabbit.sim.options import PAPER_GAINS, HybridOptions
from rabbit.sim.orbit_start import post_impact_orbit_state

pytestmark = requires_gcc
RNG_SEED = 7


def simulator(lib, **options) -> LowLevel:
    return LowLevel(3, HybridOptions(**options), library=lib)


def sampled_states(lib, beta, n: int, rng):
    """States near the orbit of beta: q off the manifold, random dq and u (S_L != 0)."""
    q_plus, dq_plus = post_impact_orbit_state(lib, beta)
    theta_plus, theta_minus = beta[3, -1], beta[3, 0]
    for _ in range(n):
        sigma = rng.uniform(0.05, 0.95)
        theta = theta_plus + sigma * (theta_minus - theta_plus)
        q = np.concatenate([[theta], beta[:, 0] + rng.uniform(-0.1, 0.1, 4)])
        q[1:] = np.clip(q[1:], 0.5, 2.8)
        dq = dq_plus + rng.uniform(-0.5, 0.5, 5)
        u = rng.uniform(-30, 30, 4)
        yield np.concatenate([q, dq, u])


def sgn(s, eps):
    return np.tanh(s / eps) if eps > 0 else np.sign(s)


@pytest.mark.parametrize("eps", [0.0, 0.1])
def test_lyapunov_derivative_matches_closed_form(lib, beta, eps):
    """dV_L/dt by AD along the field equals -sum(l1 z1^2 + l2 z2^2 + l3 S^2 + k S sgn S)."""
    sim = simulator(lib, eps=eps)
    g = PAPER_GAINS
    k, l1, l2, l3 = (np.array(v) for v in g.as_tuple())
    rng = np.random.default_rng(RNG_SEED)
    dbeta = rng.uniform(-0.3, 0.3, beta.shape)
    for x in sampled_states(lib, beta, 25, rng):
        vf = sim.vector_field(x, beta, dbeta)
        y, dy, S = vf["y"], vf["dy"], vf["S_L"]
        z2 = dy + l1 * y
        closed = -np.sum(l1 * y**2 + l2 * z2**2 + l3 * S**2 + k * S * sgn(S, eps))
        if eps <= 0:
            closed_abs = -np.sum(l1 * y**2 + l2 * z2**2 + l3 * S**2 + k * np.abs(S))
            assert closed == pytest.approx(closed_abs, rel=1e-14)
        scale = abs(closed)
        assert abs(float(vf["dV_closed"][0]) - closed) <= 1e-11 * scale
        assert abs(float(vf["dV"][0]) - closed) <= 1e-8 * scale, (
            f"AD dV/dt {float(vf['dV'][0])} vs closed form {closed} at x = {x}"
        )
        assert float(vf["V_L"][0]) == pytest.approx(0.5 * (y @ y + z2 @ z2 + S @ S), rel=1e-12)


def test_time_derivatives_match_finite_differences(lib, beta):
    """Along the generated field (moving beta, disturbance on): d/dt y = dy, d/dt V = dV,
    and d/dt S_L = -z2 - l3 S - k sgn(S) + (the disturbance's share, zero without it)."""
    sim = simulator(lib, eps=0.1)
    k, l1, l2, l3 = (np.array(v) for v in PAPER_GAINS.as_tuple())
    rng = np.random.default_rng(RNG_SEED + 1)
    dbeta = rng.uniform(-0.3, 0.3, beta.shape)
    h = 1e-6
    for x in sampled_states(lib, beta, 10, rng):
        for tau in (np.zeros(4), rng.uniform(-50, 50, 4)):
            vf = sim.vector_field(x, beta, dbeta, tau)
            dx = vf["dx"]

            def at(s, tau=tau, dx=dx, x=x):
                return sim.vector_field(x + s * dx, beta + s * dbeta, dbeta, tau)

            plus, minus = at(h), at(-h)

            def fd(key, plus=plus, minus=minus):
                return (plus[key] - minus[key]) / (2 * h)

            np.testing.assert_allclose(
                fd("y"), vf["dy"], rtol=0, atol=1e-7 * (1 + np.abs(vf["dy"]).max())
            )
            dV = float(vf["dV"][0])
            assert float(fd("V_L")[0]) == pytest.approx(dV, rel=1e-6, abs=1e-6)
            if not tau.any():
                np.testing.assert_allclose(fd("dy"), vf["ddy"], rtol=1e-6, atol=1e-5)
                z2 = vf["dy"] + l1 * vf["y"]
                S = vf["S_L"]
                target = -z2 - l3 * S - k * np.tanh(S / 0.1)
                np.testing.assert_allclose(
                    fd("S_L"), target, rtol=1e-6, atol=1e-5 * (1 + np.abs(target).max())
                )


def test_second_derivative_matches_vhc_lie_derivatives(lib, beta):
    """With dbeta = 0, ddy = Lf2y + LgLfy u of rabbit_codegen.vhc (sigma inside [0, 1])."""
    from rabbit_codegen import vhc
    from rabbit_codegen.params import load_model

    p = load_model("rabbit")
    q, dq, u = ca.SX.sym("q", 5), ca.SX.sym("dq", 5), ca.SX.sym("u", 4)
    b = ca.SX.sym("beta", 4, 4)
    lie = vhc.lie_derivatives(q, dq, b, p)
    ref = ca.Function("ref", [q, dq, u, b], [lie["y"], lie["dy"], lie["Lf2y"] + lie["LgLfy"] @ u])
    sim = simulator(lib)
    rng = np.random.default_rng(RNG_SEED + 2)
    for x in sampled_states(lib, beta, 10, rng):
        vf = sim.vector_field(x, beta)
        y, dy, ddy = (np.array(v).ravel() for v in ref(x[:5], x[5:10], x[10:], beta))
        np.testing.assert_allclose(vf["y"], y, atol=1e-13)
        np.testing.assert_allclose(vf["dy"], dy, atol=1e-12)
        np.testing.assert_allclose(vf["ddy"], ddy, rtol=1e-10, atol=1e-9)


def test_u_io_zeroes_the_sliding_surface(lib, beta):
    sim = simulator(lib)
    rng = np.random.default_rng(RNG_SEED + 3)
    dbeta = rng.uniform(-0.3, 0.3, beta.shape)
    for x in sampled_states(lib, beta, 10, rng):
        x0 = sim.initial_state(x[:5], x[5:10], beta, dbeta)
        S = sim.vector_field(x0, beta, dbeta)["S_L"]
        assert np.abs(S).max() < 1e-9, S


def off_manifold_start(lib, beta, offset):
    """Post-impact pose of beta's orbit with the outputs displaced by `offset` [rad]."""
    q, dq = post_impact_orbit_state(lib, beta)
    q = q.copy()
    q[1:] += offset
    return q, dq


@pytest.mark.parametrize("u_start", ["u_io", "u_io+20"])
def test_off_manifold_start_converges_and_V_decreases(lib, beta, u_start):
    """From ~0.01 rad off the manifold, ||(y, dy)|| decays and V_L falls monotonically.

    V_L decreases at every sample until it reaches the floor of the RK4 error (h = 0.25 ms:
    ~1e-11 of V_L(0); at h = 1 ms the floor is ~1e-6 and rises to ~1e-3 late in the step).
    Contact is not checked: S_L(0) = 0 asks for ddy ~ -l1 l2 y, which for larger offsets
    pulls the stance foot off the ground (a fall for the C core).
    """
    sim = simulator(lib, substeps=4, normal_force_min=-np.inf)
    q, dq = off_manifold_start(lib, beta, np.array([0.01, -0.008, 0.012, -0.01]))
    x0 = sim.initial_state(q, dq, beta)
    if u_start != "u_io":
        x0[10:] += 20.0
    res = walk_from(sim, x0, beta, t_final=0.3)
    assert res.fall is None, res.fall
    assert not res.steps, "the test window must stay inside the first step"
    tr = res.trajectory
    e = np.hypot(np.linalg.norm(tr.y, axis=1), np.linalg.norm(tr.dy, axis=1))
    assert e[0] > 0.015
    assert e[-1] < 1e-4 * e[0], (e[0], e[-1])
    V = tr.V_L
    above_floor = V[:-1] > 1e-9 * V[0]
    rises = np.flatnonzero(above_floor & (np.diff(V) >= 0))
    assert rises.size == 0, f"V_L rose at t = {tr.t[rises + 1]}"
    assert V.min() < 1e-9 * V[0]
    assert np.count_nonzero(above_floor) > 50  # ~70 ms of decay over 9 decades


def test_moving_beta_is_tracked_only_with_dbeta_terms(lib, beta):
    """On a manifold that moves (beta(t) = beta + dbeta t), y stays ~0 when the controller
    gets dbeta; fed the same beta(t) tick by tick with dbeta = 0 it lags (SPEC section 9)."""
    rng = np.random.default_rng(RNG_SEED + 4)
    dbeta = 0.2 * rng.uniform(-1, 1, beta.shape)
    dbeta[3, :] = 0.0  # keep theta+- and the phase fixed; move the shape
    sim = simulator(lib)
    q, dq = post_impact_orbit_state(lib, beta)
    # put (q, dq) on the moving manifold: y = 0 and dy = 0 including the dbeta term
    vf = sim.vector_field(np.concatenate([q, dq, np.zeros(4)]), beta, dbeta)
    dq = dq.copy()
    dq[1:] -= vf["dy"]
    x0 = sim.initial_state(q, dq, beta, dbeta)
    with_terms = walk_from(sim, x0, beta, dbeta, t_final=0.2).trajectory

    def frozen(tick, cmd):
        cmd.beta = beta + dbeta * tick.t
        cmd.dbeta = np.zeros_like(beta)

    without = walk_from(sim, x0, beta, t_final=0.2, hook=frozen).trajectory

    def error(tr):  # y against the true beta(t) at every sample
        return max(np.abs(sim.monitor(x, beta + dbeta * t).y).max() for t, x in zip(tr.t, tr.x))

    err_with, err_without = error(with_terms), error(without)
    assert err_with < 1e-6, err_with
    assert err_without > 100 * err_with, (err_with, err_without)
