"""The gait NLP's exact derivatives from per-node SX pieces (rabbit.gait.optimize_hessian)
against CasADi's own MX derivatives of the same NLP (jacobian of g, Hessian of the
Lagrangian), at points around the committed low-torque gait and with random multipliers.

optimize_hessian writes the node functions' formulas a second time, in the nodes' local
variables: a change to zero_dynamics.node_functions that is not made there too fails here.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

ca = pytest.importorskip("casadi")

from rabbit.gait.optimize import (  # noqa: E402
    GAITS_DIR,
    TARGETS,
    GaitProblem,
    elevate_degree,
    free_data_vector,
)


@pytest.fixture(scope="module")
def problem():
    return GaitProblem(TARGETS["low-torque"])


@pytest.fixture(scope="module")
def reference(problem):
    """CasADi's MX derivatives of the hard NLP: (x, p) -> dg/dx; (x, p, lam_f, lam_g) -> H."""
    nlp = problem.nlp
    x, p, f, g = nlp["x"], nlp["p"], nlp["f"], nlp["g"]
    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.shape[0])
    jac = ca.Function("ref_jac", [x, p], [ca.jacobian(g, x)])
    hess = ca.Function(
        "ref_hess", [x, p, lam_f, lam_g], [ca.hessian(lam_f * f + lam_g.T @ g, x)[0]]
    )
    return jac, hess


def _points(problem, n=3):
    beta = np.array(json.loads((GAITS_DIR / "low-torque.json").read_text())["beta"])
    z0 = free_data_vector(elevate_degree(beta, problem.t.M))
    rng = np.random.default_rng(41)
    for k in range(n):
        z = z0 + (0.0 if k == 0 else 0.01) * rng.standard_normal(z0.shape)
        yield z, z0, rng.uniform(0.1, 2.0), rng.standard_normal(problem.nlp["g"].shape[0])


def _rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


def test_hard_nlp_derivatives_are_casadis(problem, reference):
    jac_ref, hess_ref = reference
    d = problem._derivatives("hard")
    for z, p, lf, lg in _points(problem):
        g, J = d["jac_g"](z, p)
        np.testing.assert_array_equal(np.array(g), np.array(problem.g_fn(z)))
        assert _rel(J, jac_ref(z, p)) <= 1e-12
        H = np.array(d["hess_lag"](z, p, lf, lg))
        full = np.array(hess_ref(z, p, lf, lg))
        assert np.abs(np.tril(H, -1)).max() == 0.0  # IPOPT's upper triangle
        assert _rel(H, np.triu(full)) <= 1e-11


def test_elastic_nlp_derivatives_pad_the_hard_ones(problem):
    """The slacks enter the elastic NLP linearly: its Hessian is the hard one's padded with
    zeros, and its Jacobian CasADi's own."""
    el = problem.elastic
    x, p, g = el["x"], el["p"], el["g"]
    jac_ref = ca.Function("ref_jac_e", [x, p], [ca.jacobian(g, x)])
    d, hard = problem._derivatives("elastic"), problem._derivatives("hard")
    nz = problem.nlp["x"].shape[0]
    rng = np.random.default_rng(43)
    for z, z_ref, lf, _ in _points(problem, 2):
        xe = np.concatenate([z, rng.uniform(0, 0.1, problem.n_slack)])
        pe = np.concatenate([[100.0], z_ref])
        lg = rng.standard_normal(g.shape[0])
        assert _rel(d["jac_g"](xe, pe)[1], jac_ref(xe, pe)) <= 1e-12
        H = np.array(d["hess_lag"](xe, pe, lf, lg))
        np.testing.assert_array_equal(H[:nz, :nz], np.array(hard["hess_lag"](z, z_ref, lf, lg)))
        assert np.abs(H[nz:, :]).max() == 0.0 and np.abs(H[:, nz:]).max() == 0.0
