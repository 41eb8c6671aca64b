"""The HZD speed map F(beta) (SPEC section 5) against independent references.

* adaptive quadrature (scipy) of the SPEC's integrals on the numpy manifold of hzd_support;
* closed-loop simulation of the full model (compiled rabbit.Model, an input-output
  linearizing controller, DOP853 at rtol 1e-11, the real guard located by scipy's event
  search, the model's impact map): the per-step average speed on the orbit is F(beta);
  off the orbit the error of zeta- = xi2^2/2 contracts by exactly delta^2 per step (the
  restricted Poincare map zeta- -> delta^2 zeta- + W(theta-) is affine), and the speed from
  a start off the manifold converges to F for any controller gains (the paper's Theorem 3);
* the quadrature itself: N and 2N Chebyshev-Lobatto nodes agree (margins, optimizer), and the
  emitted speed map (SPEED_GAUSS_NODES mapped Gauss-Legendre nodes) is within 1e-9 of a
  converged 256-interval Chebyshev reference on the committed gaits, the committed family and
  characterization offsets around them;
* dF/dbeta and dF/dbeta_c against central finite differences;
* the generated C against CasADi's evaluation of the same functions at the committed gaits.
"""

from __future__ import annotations

import json

import casadi as ca
import numpy as np
import pytest
from hzd_support import (
    IOLinearizingWalker,
    hzd_reference,
    orbit_pre_impact_state,
    outputs,
)

from rabbit._library import load_library
from rabbit.gait import GAITS_DIR, Gait
from rabbit_codegen import characterization
from rabbit_codegen import zero_dynamics as zd
from rabbit_codegen.quadrature import integration_matrix, lobatto_nodes, mapped_gauss

GAITS = ("paper", "low-torque")
SIM_RTOL = 1e-6  # F against the simulated per-step speed (relative)
REFERENCE_RTOL = 1e-9  # HZD quantities against adaptive quadrature (relative)
QUADRATURE_RTOL = 1e-8  # N against 2N nodes (relative)
FD_RTOL = 1e-6  # AD Jacobians against central differences (relative to the largest entry)
FD_STEP = 1e-5  # F carries ~1e-13 relative rounding: h = 1e-5 balances it against h^2 terms
C_ATOL = 1e-12  # generated C against CasADi (relative to the output's magnitude)


@pytest.fixture(scope="module", params=GAITS)
def gait(request, model) -> Gait:
    return Gait.load(request.param)


@pytest.fixture(scope="module")
def fixed_point(gait) -> dict:
    return gait.hzd()


@pytest.fixture(scope="module")
def orbit_start(gait, fixed_point, model):
    """Post-impact state of the periodic orbit: the fixed-point pre-impact state, impacted."""
    q, dq = orbit_pre_impact_state(model, gait.beta, fixed_point["zeta_minus"])
    imp = model.impact_map(q, dq)
    return imp.q_plus, imp.dq_plus


def speed_function(M: int, params, N: int) -> ca.Function:
    """(speed, step_time, zeta-, W(theta-)) of rabbit_codegen.zero_dynamics with N intervals
    (CasADi)."""
    beta = ca.MX.sym("beta", 4, M + 1)
    h = zd.hzd_quantities(beta, zd.node_functions(M, params), N)
    keys = ("speed", "step_time", "zeta_minus", "W_minus")
    return ca.Function(f"hzd_n{N}", [beta], [h[k] for k in keys])


def core_function(M: int, params, n: int = zd.SPEED_GAUSS_NODES, degree=None) -> ca.Function:
    """(speed, step_time, zeta-, W(theta-)) of the emitted speed map's core (CasADi)."""
    kw = {} if degree is None else {"degree": degree}
    core = zd.speed_core(M, params, n, **kw)
    beta = ca.MX.sym("beta", 4, M + 1)
    out = dict(zip(zd.SPEED_CORE_OUTPUTS, core(beta)))
    keys = ("speed", "step_time", "zeta_minus", "W_minus")
    return ca.Function(f"core_n{n}", [beta], [out[k] for k in keys])


def rel(a, b) -> float:
    return abs(a - b) / abs(b)


# ---------------------------------------------------------------- independent quadrature


def test_fixed_point_matches_adaptive_quadrature(gait, fixed_point, model):
    ref = hzd_reference(model, gait.beta)
    for key in ("W_minus", "delta2", "zeta_minus", "step_time", "step_length", "speed"):
        assert rel(fixed_point[key], ref[key]) < REFERENCE_RTOL, (key, fixed_point[key], ref[key])
    assert 0 < fixed_point["delta2"] < 1 and fixed_point["W_minus"] > 0


# ---------------------------------------------------------------- closed-loop simulation


def test_simulated_speed_on_the_orbit_equals_F(gait, fixed_point, orbit_start, model):
    steps = IOLinearizingWalker(model, gait.beta).walk(*orbit_start, n_steps=3)
    F = gait.speed()
    assert F == pytest.approx(fixed_point["speed"], rel=1e-15)
    for k, s in enumerate(steps):
        assert rel(s.speed, F) < SIM_RTOL, (k, s.speed, F)
        assert rel(s.step_time, fixed_point["step_time"]) < SIM_RTOL
        assert rel(s.step_length, fixed_point["step_length"]) < SIM_RTOL
        assert rel(s.zeta_minus, fixed_point["zeta_minus"]) < SIM_RTOL
        assert s.max_abs_y < 1e-9  # it stayed on the manifold


def test_zeta_error_contracts_by_delta2(gait, fixed_point, orbit_start, model):
    """10 % faster start on the manifold: zeta- error ratio = delta^2 each step.

    On the HZD the Poincare map of zeta- is affine, so the ratio is delta^2 exactly; the
    tolerance 1e-6 (relative) covers the integration error of zeta- (~1e-12 of zeta-) over
    errors that shrink to ~1e-4 of zeta- after 7 steps. The speed error is a smooth
    function of the zeta error, so its ratio tends to delta^2 with a deviation of first
    order in the error: |ratio / delta^2 - 1| <= |e_k| / F (measured about half of that).
    """
    q_plus, dq_plus = orbit_start
    steps = IOLinearizingWalker(model, gait.beta).walk(q_plus, 1.1 * dq_plus, n_steps=7)
    d2, F = fixed_point["delta2"], fixed_point["speed"]
    ez = np.array([s.zeta_minus - fixed_point["zeta_minus"] for s in steps])
    ev = np.array([s.speed - F for s in steps])
    # zeta+ starts 1.1^2 times its fixed-point value delta^2 zeta-*
    assert ez[0] == pytest.approx((1.1**2 - 1) * d2 * fixed_point["zeta_minus"], rel=1e-6)
    np.testing.assert_allclose(ez[1:] / ez[:-1], d2, rtol=1e-6)
    ratio = ev[1:] / ev[:-1]
    assert np.all(np.abs(ratio / d2 - 1) <= np.abs(ev[:-1]) / F), (ratio, d2)
    assert np.all(np.diff(np.abs(ratio / d2 - 1)) < 0)  # the ratio tends to delta^2


def aitken_limit(v: np.ndarray) -> float:
    """Limit of a geometric tail v_k = v* + c r^k from its last three terms."""
    a, b, c = v[-3:]
    return c - (c - b) ** 2 / ((c - b) - (b - a))


def test_speed_converges_to_F_for_different_gains(gait, fixed_point, orbit_start, model):
    """Theorem 3: from off the manifold (torso angle and rate, 10 % faster), two controller
    gains give different first steps but the same limit speed F(beta)."""
    q_plus, dq_plus = orbit_start
    q0 = q_plus + np.array([0, 0, 0.02, 0, 0])
    dq0 = 1.1 * dq_plus + np.array([0, 0, 0.2, 0, 0])
    assert np.max(np.abs(outputs(q0, dq0, gait.beta)[0])) > 0.01
    F = fixed_point["speed"]
    runs = {}
    for kp, kd in ((400.0, 40.0), (100.0, 20.0)):
        steps = IOLinearizingWalker(model, gait.beta, kp, kd).walk(q0, dq0, n_steps=12)
        runs[kp] = np.array([s.speed for s in steps])
        assert steps[-1].max_abs_y < 1e-8  # back on the manifold
        assert rel(aitken_limit(runs[kp]), F) < SIM_RTOL, (kp, runs[kp], F)
    first = [r[0] for r in runs.values()]
    assert rel(first[0], first[1]) > 1e-3  # the gains did change the transient


# ---------------------------------------------------------------- quadrature convergence


@pytest.mark.parametrize("N", [zd.SPEED_NODES, zd.MARGIN_NODES])
def test_quadrature_converged_at_emitted_node_counts(gait, N):
    params = gait.library.params
    coarse = [float(v) for v in speed_function(gait.M, params, N)(gait.beta)]
    fine = [float(v) for v in speed_function(gait.M, params, 2 * N)(gait.beta)]
    for name, a, b in zip(("speed", "step_time", "zeta_minus", "W_minus"), coarse, fine):
        assert rel(a, b) < QUADRATURE_RTOL, (name, N, a, b)


def test_quadrature_is_not_trivially_converged(gait):
    """The check has teeth: with 4 intervals the speed is off by far more than 1e-8."""
    params = gait.library.params
    coarse = float(speed_function(gait.M, params, 4)(gait.beta)[0])
    fine = float(speed_function(gait.M, params, 2 * zd.SPEED_NODES)(gait.beta)[0])
    assert rel(coarse, fine) > 1e-6


def test_emitted_hzd_uses_the_speed_core(gait, fixed_point):
    ref = [float(v) for v in core_function(gait.M, gait.library.params)(gait.beta)]
    got = [fixed_point[k] for k in ("speed", "step_time", "zeta_minus", "W_minus")]
    np.testing.assert_allclose(got, ref, rtol=C_ATOL, atol=0)
    margins = gait.margins().values  # on MARGIN_NODES: the same orbit
    assert rel(margins["step_time"], fixed_point["step_time"]) < QUADRATURE_RTOL
    assert rel(margins["zeta_minus"], fixed_point["zeta_minus"]) < QUADRATURE_RTOL


# ---------------------------------------------------------------- the emitted rule, converged

CONVERGED_INTERVALS = 256  # Chebyshev-Lobatto reference: converged to ~1e-14 (checked below)
SPEED_RTOL = 1e-9  # the emitted F against the converged reference (relative)
OFFSETS = ((-0.1, 0.0), (0.1, 0.0), (0.0, -0.05), (0.05, 0.03))  # beta_c offsets [rad, m]


@pytest.fixture(scope="module")
def rule_gaits(model) -> dict:
    """The committed gaits, every member of the committed family, and characterization
    offsets around paper and low-torque (mid-step zeta down to 0.11 of zeta+)."""
    out = {name: Gait.load(name).beta for name in ("paper", "low-torque", "fast")}
    for name in ("paper", "low-torque"):
        nominal = Gait.load(name)
        bc = nominal.nominal_characterization()
        for d in OFFSETS:
            out[f"{name}{list(d)}"] = nominal.characterize(bc + np.array(d))
    family = json.loads((GAITS_DIR / "family.json").read_text())
    for k, member in enumerate(family["members"]):
        out[f"family[{k}]"] = np.array(member["beta"], dtype=float)
    return out


def converged_speed(M: int, params) -> ca.Function:
    return speed_function(M, params, CONVERGED_INTERVALS)


def test_reference_itself_is_converged(model):
    beta = Gait.load("paper").beta
    a = float(converged_speed(3, model.params)(beta)[0])
    b = float(speed_function(3, model.params, 2 * CONVERGED_INTERVALS)(beta)[0])
    assert rel(a, b) < 1e-13


def test_emitted_speed_map_is_converged_to_1e_9(rule_gaits, model):
    """F of the emitted rule (SPEED_GAUSS_NODES sausage-mapped Gauss-Legendre nodes) and of the
    library's rabbit_gait_m<M>_speed against a 256-interval Chebyshev reference."""
    lib = load_library("rabbit")
    errors = {}
    for name, beta in rule_gaits.items():
        M = beta.shape[1] - 1
        ref = float(converged_speed(M, model.params)(beta)[0])
        emitted = float(lib[f"rabbit_gait_m{M}_speed"](beta)[0][0])
        errors[name] = rel(emitted, ref)
        step_time = float(core_function(M, model.params)(beta)[1])
        assert rel(step_time, float(converged_speed(M, model.params)(beta)[1])) < SPEED_RTOL
    worst = max(errors, key=errors.get)
    assert errors[worst] < SPEED_RTOL, (worst, errors[worst])


def test_rule_choice_has_teeth(rule_gaits, model):
    """Plain Gauss-Legendre on the same node count misses 1e-9 on these gaits (the map is what
    makes SPEED_GAUSS_NODES enough), and so does the mapped rule on 8 nodes."""
    for kw in ({"degree": 1}, {"n": 8}):
        worst = 0.0
        for beta in rule_gaits.values():
            M = beta.shape[1] - 1
            f = core_function(M, model.params, **kw)
            worst = max(
                worst, rel(float(f(beta)[0]), float(converged_speed(M, model.params)(beta)[0]))
            )
        assert worst > SPEED_RTOL, kw


def test_mapped_gauss_rule():
    """Symmetric increasing nodes; exact where the mapped integrand f(g(x)) g'(x) (degree
    7k + 6 for f = sigma^k, sausage degree 7) is within the rule's degree: 2n - 1 for the
    weights, n - 1 for the cumulative matrix; plain Gauss-Legendre (degree 1) to n - 1."""
    n = zd.SPEED_GAUSS_NODES
    sigma, w, S = mapped_gauss(n)
    assert np.all(np.diff(sigma) > 0) and 0 < sigma[0] and sigma[-1] < 1
    np.testing.assert_allclose(sigma[::-1], 1 - sigma, atol=1e-15)
    for k in range(6):
        np.testing.assert_allclose(w @ sigma**k, 1 / (k + 1), rtol=1e-13)
    for k in range(3):
        np.testing.assert_allclose(S @ sigma**k, sigma ** (k + 1) / (k + 1), atol=1e-15)
    sigma, w, S = mapped_gauss(n, 1)
    for k in range(n):
        np.testing.assert_allclose(S @ sigma**k, sigma ** (k + 1) / (k + 1), atol=1e-13)


def test_lobatto_integration_matrix_is_exact_to_its_degree():
    """(S sigma^k)_j = sigma_j^(k+1) / (k + 1) for k <= N, and the last row holds the
    Clenshaw-Curtis weights: positive, summing to 1, symmetric."""
    for N in (8, 32, zd.MARGIN_NODES):
        sigma, S = lobatto_nodes(N), integration_matrix(N)
        assert sigma[0] == 0.0 and sigma[-1] == 1.0 and np.all(np.diff(sigma) > 0)
        assert np.all(S[0] == 0.0)
        for k in (0, 1, 2, N // 2, N):
            np.testing.assert_allclose(S @ sigma**k, sigma ** (k + 1) / (k + 1), atol=1e-14)
        w = S[-1]
        assert np.all(w > 0) and abs(w.sum() - 1.0) < 1e-15
        np.testing.assert_allclose(w, w[::-1], rtol=1e-14)


def test_core_is_exact_under_degree_elevation(model):
    """The same curve as a degree-4 Bezier (even degree: the middle coefficient of the paired
    evaluation) gives the same fixed point to rounding."""
    b3 = Gait.load("paper").beta
    b4 = np.zeros((4, 5))
    for k in range(5):
        b4[:, k] = (k / 4) * (b3[:, k - 1] if k > 0 else 0) + (1 - k / 4) * (
            b3[:, k] if k < 4 else 0
        )
    o3 = [float(v) for v in core_function(3, model.params)(b3)]
    o4 = [float(v) for v in core_function(4, model.params)(b4)]
    np.testing.assert_allclose(o4, o3, rtol=1e-13)


def test_core_jacobian_matches_central_differences(rule_gaits, model):
    """dF/dbeta of the core (reverse-mode AD) against central differences of F in CasADi, on
    gaits the library tests below do not use."""
    for name in ("fast", "low-torque[0.05, 0.03]", "family[0]", "family[18]"):
        beta = rule_gaits[name]
        M = beta.shape[1] - 1
        core = zd.speed_core(M, model.params)
        J = np.asarray(core(beta)[1]).ravel()
        flat = beta.ravel(order="F")
        fd = np.zeros_like(J)
        for i in range(flat.size):
            e = np.zeros_like(flat)
            e[i] = FD_STEP
            fp = float(core((flat + e).reshape(beta.shape, order="F"))[0])
            fm = float(core((flat - e).reshape(beta.shape, order="F"))[0])
            fd[i] = (fp - fm) / (2 * FD_STEP)
        scale = np.abs(J).max()
        np.testing.assert_allclose(fd, J, rtol=FD_RTOL, atol=FD_RTOL * scale, err_msg=name)


def test_speed_char_is_the_chain_rule_through_speed(gait):
    """dF/dbeta_c of rabbit_gait_m<M>_speed_char = dF/dbeta (rabbit_gait_m<M>_speed) times the
    characterization's Jacobian (by AD in CasADi, independent of the library)."""
    params = gait.library.params
    M = gait.M
    bc = ca.SX.sym("bc", 2)
    bn = ca.SX.sym("bn", 4, M + 1)
    beta = characterization.characterize(bc, bn, params)
    dchar = ca.Function("dchar", [bc, bn], [ca.jacobian(ca.vec(beta), bc)])
    for beta_c in (
        gait.nominal_characterization(),
        gait.nominal_characterization() + [0.02, -0.01],
    ):
        F, J, b = gait.speed_characterization(beta_c)
        dF = gait.library[f"rabbit_gait_m{M}_speed"](b)[1].ravel()
        chain = dF @ np.asarray(dchar(beta_c, gait.beta))
        np.testing.assert_allclose(J, chain, rtol=1e-12, atol=1e-12 * np.abs(chain).max())


# ---------------------------------------------------------------- Jacobians


def test_speed_jacobian_matches_central_differences(gait):
    J = gait.speed_jacobian()
    assert J.shape == gait.beta.shape and np.isfinite(J).all()
    fd = np.zeros_like(J)
    for idx in np.ndindex(*gait.beta.shape):
        plus, minus = gait.beta.copy(), gait.beta.copy()
        plus[idx] += FD_STEP
        minus[idx] -= FD_STEP
        fp = Gait(plus, library=gait.library).speed(check=False)
        fm = Gait(minus, library=gait.library).speed(check=False)
        fd[idx] = (fp - fm) / (2 * FD_STEP)
    scale = np.abs(J).max()
    np.testing.assert_allclose(fd, J, rtol=FD_RTOL, atol=FD_RTOL * scale)


def test_characterization_speed_jacobian_matches_central_differences(gait):
    nominal = gait.nominal_characterization()
    for beta_c in (nominal, nominal + np.array([-0.03, 0.01])):
        F, J, beta = gait.speed_characterization(beta_c)
        assert J.shape == (2,) and np.isfinite(J).all()
        np.testing.assert_allclose(beta, gait.characterize(beta_c), rtol=0, atol=1e-15)
        assert F == pytest.approx(Gait(beta, library=gait.library).speed(check=False), rel=1e-14)
        fd = np.array(
            [
                (
                    gait.speed_characterization(beta_c + FD_STEP * e)[0]
                    - gait.speed_characterization(beta_c - FD_STEP * e)[0]
                )
                / (2 * FD_STEP)
                for e in np.eye(2)
            ]
        )
        np.testing.assert_allclose(fd, J, rtol=FD_RTOL, atol=FD_RTOL * np.abs(J).max())
        # chain rule: dF/dbeta_c = dF/dbeta . dbeta/dbeta_c
        dbeta = [
            (gait.characterize(beta_c + FD_STEP * e) - gait.characterize(beta_c - FD_STEP * e))
            / (2 * FD_STEP)
            for e in np.eye(2)
        ]
        dF = Gait(beta, library=gait.library).speed_jacobian()
        chain = np.array([np.sum(dF * d) for d in dbeta])
        np.testing.assert_allclose(chain, J, rtol=FD_RTOL, atol=FD_RTOL * np.abs(J).max())


# ---------------------------------------------------------------- generated C against CasADi


@pytest.fixture(scope="module")
def casadi_library(model):
    return load_library("rabbit", backend="casadi")


def assert_same_outputs(name, got, expected):
    for k, (a, b) in enumerate(zip(got, expected, strict=True)):
        assert a.shape == b.shape, (name, k)
        assert np.isfinite(a).all() and np.isfinite(b).all(), (name, k)
        scale = max(1.0, float(np.abs(b).max()))
        np.testing.assert_allclose(a, b, rtol=0, atol=C_ATOL * scale, err_msg=f"{name}[{k}]")


def test_generated_gait_functions_match_casadi_on_committed_gaits(gait, casadi_library):
    if gait.library.backend != "native":
        pytest.skip("no C compiler: the native backend is not available")
    native, symbolic = gait.library, casadi_library
    pre = f"rabbit_gait_m{gait.M}"
    beta = gait.beta
    nominal = gait.nominal_characterization()
    limits = np.array([0.7, 20.0, 0.01, 150.0])
    q_minus = np.r_[beta[3, 0], beta[:, -1]]
    calls = {
        "hzd": [(beta,)],
        "speed": [(beta,)],
        "margins": [(beta, limits)],
        "orbit": [(beta,)],
        "invariant": [(q_minus, beta[:, 2:-1])],
        "characterize": [(nominal, beta), (nominal + [0.02, -0.01], beta)],
        "speed_char": [(nominal, beta), (nominal + [0.02, -0.01], beta)],
    }
    for fn, arg_sets in calls.items():
        for args in arg_sets:
            name = f"{pre}_{fn}"
            assert_same_outputs(name, native[name](*args), symbolic[name](*args))
