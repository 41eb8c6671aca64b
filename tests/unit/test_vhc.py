"""Bezier VHCs, exact impact invariance (SPEC section 4) and the characterization map.

References: the numpy VHC outputs of hzd_support (from the SPEC formulas, not from codegen)
evaluated at the state the compiled model's impact map (rabbit.Model.impact_map) produces,
and central finite differences. Invariance means: a state on the constraint manifold just
before impact, q = Phi(theta-), dq = Phi'(theta-) dtheta, lands on the manifold after the
impact and the relabeling (y = dy = 0) for every dtheta > 0.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pytest
from conftest import position
from hzd_support import (
    desired,
    free_data,
    guard_pose,
    manifold,
    outputs,
    swing_foot_height,
)

from rabbit.gait import Gait
from rabbit_codegen import characterization, vhc

GAITS = ("paper", "low-torque")
INVARIANCE_TOL = 1e-10
THETA_DOTS = (0.3, 1.0, 2.7)  # rad/s before impact; invariance must not depend on it
N_RANDOM = 8


@pytest.fixture(scope="module", params=GAITS)
def gait(request, model) -> Gait:
    return Gait.load(request.param)


@pytest.fixture(scope="module")
def valid_characterizations(gait):
    """N_RANDOM random beta_c near the nominal one for which the gait is valid (margins)."""
    rng = np.random.default_rng(11)
    nominal = gait.nominal_characterization()
    found, tries = [], 0
    while len(found) < N_RANDOM and tries < 400:
        tries += 1
        beta_c = nominal + rng.uniform([-0.1, -0.03], [0.1, 0.03])
        if gait.from_characterization(beta_c).margins().valid:
            found.append(beta_c)
    assert len(found) == N_RANDOM, f"only {len(found)} valid beta_c in {tries} draws"
    return found


def post_impact_outputs(model, beta, theta_dot: float):
    """(y, dy) right after the impact of the manifold state at theta- moving at theta_dot."""
    theta_minus = beta[3, 0]
    q, dphi = manifold(theta_minus, beta)
    imp = model.impact_map(q, dphi * theta_dot)
    return outputs(imp.q_plus, imp.dq_plus, beta), imp


def assert_impact_invariant(model, beta, where: str):
    q_pre, dphi_pre = manifold(beta[3, 0], beta)
    y_pre, dy_pre = outputs(q_pre, dphi_pre, beta)
    assert np.max(np.abs(y_pre)) < INVARIANCE_TOL and np.max(np.abs(dy_pre)) < INVARIANCE_TOL
    for theta_dot in THETA_DOTS:
        (y, dy), imp = post_impact_outputs(model, beta, theta_dot)
        assert np.max(np.abs(y)) < INVARIANCE_TOL, f"{where}: y+ = {y} (dtheta- = {theta_dot})"
        assert np.max(np.abs(dy)) < INVARIANCE_TOL * max(1.0, abs(imp.dq_plus[0])), (
            f"{where}: dy+ = {dy} (dtheta- = {theta_dot})"
        )
        # the phase restarts at theta+ and moves forward
        assert abs(imp.q_plus[0] - beta[3, -1]) < INVARIANCE_TOL
        assert imp.dq_plus[0] > 0, where


# ---------------------------------------------------------------- Bezier and outputs


def test_bezier_reference_matches_codegen_outputs_and_lie_derivatives(model):
    """The numpy reference outputs and IO-linearization terms equal rabbit_codegen.vhc's
    (M = 3, 5)."""
    rng = np.random.default_rng(3)
    D, h, B = model.mass_matrix, model.bias, model.input_matrix
    for M in (3, 5):
        q_s, dq_s = ca.SX.sym("q", 5), ca.SX.sym("dq", 5)
        b_s = ca.SX.sym("b", 4, M + 1)
        ld = vhc.lie_derivatives(q_s, dq_s, b_s, model.params)
        f = ca.Function("ld", [q_s, dq_s, b_s], [ld[k] for k in ("y", "dy", "Lf2y", "LgLfy")])
        for _ in range(5):
            beta = np.array([1.95, 1.6, 1.35, 1.2])[:, None] + rng.uniform(-0.3, 0.3, (4, M + 1))
            beta[3, 0], beta[3, M] = 2.3, 1.7  # theta- > theta+
            q = np.r_[rng.uniform(1.7, 2.3), rng.uniform(1.0, 2.0, 4)]
            dq = rng.uniform(-2, 2, 5)
            y, dy, lf2, lgl = (np.array(v) for v in f(q, dq, beta))
            hd, dhd, ddhd = desired(q[0], beta)
            H = np.hstack([-dhd[:, None], np.eye(4)])
            ry, rdy = outputs(q, dq, beta)
            np.testing.assert_allclose(y.ravel(), ry, atol=1e-13)
            np.testing.assert_allclose(dy.ravel(), rdy, atol=1e-12)
            # ddy = H ddq - h_d'' dq1^2 with ddq = D^-1 (B u - h)
            ref_lgl = H @ np.linalg.solve(D(q), B)
            ref_lf2 = H @ np.linalg.solve(D(q), -h(q, dq)) - ddhd * dq[0] ** 2
            np.testing.assert_allclose(lgl, ref_lgl, rtol=1e-10, atol=1e-10 * abs(ref_lgl).max())
            np.testing.assert_allclose(lf2.ravel(), ref_lf2, rtol=1e-10, atol=1e-9)


def test_manifold_pose_and_guard_of_committed_gaits(gait, model):
    """Phi(theta+) = R Phi(theta-); the pre-impact pose is on the guard, ahead, foot moving down."""
    M = gait.M
    assert gait.beta.shape == (4, M + 1)
    q_minus, _ = manifold(gait.theta_minus, gait.beta)
    q_plus, _ = manifold(gait.theta_plus, gait.beta)
    np.testing.assert_allclose(q_plus, q_minus[::-1], atol=1e-14)
    np.testing.assert_allclose(q_minus, free_data(gait.beta)[0], atol=1e-14)
    p = model.params
    assert abs(swing_foot_height(p, q_minus)) < 1e-12
    assert position(p, "foot_sw", q_minus)[0] > 0
    _, dphi = manifold(gait.theta_minus, gait.beta)
    assert model.swing_foot(q_minus, dphi)[1][1] < 0  # moving down for dtheta > 0


# ---------------------------------------------------------------- impact invariance


def test_committed_gaits_are_impact_invariant(gait, model):
    assert_impact_invariant(model, gait.beta, gait.name)


def test_invariance_changes_with_beta_1(gait, model):
    """The check can fail: moving beta_1 alone breaks dy+ = 0 (and only dy, not y)."""
    beta = gait.beta.copy()
    beta[:, 1] += 0.01
    (y, dy), _ = post_impact_outputs(model, beta, 1.0)
    assert np.max(np.abs(y)) < INVARIANCE_TOL
    assert np.max(np.abs(dy)) > 1e-3


def test_characterized_gaits_are_impact_invariant(gait, model, valid_characterizations):
    """Every beta of the characterization map (generated C) is invariant, M = 3 and 5."""
    for beta_c in valid_characterizations:
        beta = gait.characterize(beta_c)
        assert beta.shape == gait.beta.shape
        assert_impact_invariant(model, beta, f"{gait.name} at beta_c = {beta_c}")
        # the map places the pre-impact pose as asked: torso angle and step length
        q_minus = free_data(beta)[0]
        assert abs(q_minus[2] - beta_c[0]) < 1e-12
        assert abs(position(model.params, "foot_sw", q_minus)[0] - beta_c[1]) < 1e-10
        assert abs(swing_foot_height(model.params, q_minus)) < 1e-10


def test_invariance_map_on_random_free_data(gait, model):
    """Gait.from_free_data (rabbit_gait_m<M>_invariant) on random guard poses and interiors
    around the committed gait (M = 3 for paper, 5 for low-torque)."""
    rng = np.random.default_rng(gait.M)
    p = model.params
    q_nom, interior_nom = free_data(gait.beta)
    poses = []
    while len(poses) < N_RANDOM:
        q = q_nom + rng.uniform(-0.1, 0.1, 5)
        try:
            poses.append(guard_pose(p, *q[:4], q5_near=q_nom[4]))
        except ValueError:  # this draw cannot reach the ground
            continue
    for q_minus in poses:
        interior = interior_nom + rng.uniform(-0.2, 0.2, interior_nom.shape)
        g = Gait.from_free_data(q_minus, interior)
        assert g.M == gait.M
        q_back, interior_back = free_data(g.beta)
        np.testing.assert_array_equal(q_back, q_minus)
        np.testing.assert_array_equal(interior_back, interior)
        np.testing.assert_array_equal(g.beta[:, 0], q_minus[::-1][1:])  # beta_0 = (R q-)_2..5
        assert abs(swing_foot_height(p, q_minus)) < 1e-12
        assert_impact_invariant(model, g.beta, f"random free data M = {gait.M}")


def test_free_data_round_trip_reproduces_committed_gaits(gait):
    """The committed beta is exactly what the invariance map makes of its own free data."""
    rebuilt = Gait.from_free_data(*free_data(gait.beta)).beta
    np.testing.assert_allclose(rebuilt, gait.beta, rtol=0, atol=1e-12)


# ---------------------------------------------------------------- characterization map


def test_characterization_returns_nominal_beta_at_nominal_beta_c(gait, model):
    beta_c = gait.nominal_characterization()
    q_minus = free_data(gait.beta)[0]
    # (torso angle at impact, step length) of the nominal pose, from the SPEC's kinematics
    expected = np.array([q_minus[2], position(model.params, "foot_sw", q_minus)[0]])
    np.testing.assert_allclose(beta_c, expected, rtol=0, atol=1e-14)
    np.testing.assert_allclose(gait.characterize(beta_c), gait.beta, rtol=0, atol=1e-12)
    assert gait.from_characterization(beta_c).M == gait.M


def characterization_jacobian(gait) -> ca.Function:
    """AD Jacobian d vec(beta) / d beta_c of rabbit_codegen.characterization (CasADi)."""
    bc = ca.SX.sym("bc", 2)
    beta = characterization.characterize(bc, ca.DM(gait.beta), gait.library.params)
    return ca.Function("char_jacobian", [bc], [ca.jacobian(ca.vec(beta), bc)])


def test_characterization_map_is_smooth(gait, valid_characterizations):
    """Finite AD Jacobian that central differences of the generated C reproduce."""
    jac = characterization_jacobian(gait)
    h = 1e-6
    points = [gait.nominal_characterization(), *valid_characterizations[:4]]
    for beta_c in points:
        J = np.array(jac(beta_c))
        assert np.isfinite(J).all()
        assert np.abs(J).max() > 0.1  # the map does move beta
        fd = np.column_stack(
            [
                (
                    gait.characterize(beta_c + h * e).ravel(order="F")
                    - gait.characterize(beta_c - h * e).ravel(order="F")
                )
                / (2 * h)
                for e in np.eye(2)
            ]
        )
        np.testing.assert_allclose(fd, J, rtol=1e-6, atol=1e-6 * np.abs(J).max())


def test_characterization_jacobian_is_continuous_along_a_line(gait, valid_characterizations):
    """No kink inside the valid region: J changes by O(step) between close points."""
    jac = characterization_jacobian(gait)
    a, b = gait.nominal_characterization(), valid_characterizations[0]
    ts = np.linspace(0, 1, 41)
    Js = [np.array(jac(a + t * (b - a))) for t in ts]
    jumps = [np.abs(J1 - J0).max() for J0, J1 in zip(Js, Js[1:])]
    scale = max(np.abs(J).max() for J in Js)
    assert max(jumps) < 0.05 * scale, jumps
