"""The torque limit in the outputs' metric (core/rabbit_torque_box.c) against SciPy.

rabbit_torque_box_lsq(A, c, L) = argmin |A (u - c)|^2 over |u_i| <= L. The unit is compiled
alone with the strict flags and called through ctypes. 10,000 random cases (A = U diag(s) V^T
with random rotations and singular values spread over three decades, scaled 0.05-5 like the
model's LgLfy; c ~ +-400 N m, L = 150 N m) are checked by the KKT conditions, recomputed here
(sufficient for this convex problem), and against scipy.optimize.lsq_linear (BVLS): the same
minimum to 1e-9 relative.
"""

from __future__ import annotations

import ctypes

import numpy as np
import pytest
from c_source_support import compile_unit
from conftest import REPO_ROOT
from scipy.optimize import lsq_linear

CORE = REPO_ROOT / "core"
INSIDE, SOLVED, FALLBACK = 0, 1, 2
D4, D16 = ctypes.c_double * 4, ctypes.c_double * 16
L = 150.0


@pytest.fixture(scope="module")
def box(tmp_path_factory):
    lib = compile_unit(CORE / "rabbit_torque_box.c", tmp_path_factory.mktemp("tb"))
    lib.rabbit_torque_box_lsq.restype = ctypes.c_int

    def call(A, c, limit=L):
        u = D4()
        st = lib.rabbit_torque_box_lsq(
            D16(*np.asarray(A, float).ravel(order="F")), D4(*c), ctypes.c_double(limit), u
        )
        return st, np.array(u[:])

    return call


def _random_A(rng) -> np.ndarray:
    U, _ = np.linalg.qr(rng.normal(size=(4, 4)))
    V, _ = np.linalg.qr(rng.normal(size=(4, 4)))
    s = 10.0 ** rng.uniform(-3.0, 0.0, 4)
    return rng.uniform(0.05, 5.0) * (U * s) @ V.T


def _kkt_gap(A, c, u) -> float:
    """The largest violation of the KKT sign conditions, relative to the gradient's scale."""
    M = A.T @ A
    g = M @ (u - c)
    scale = np.abs(M).max() * (np.abs(c).max() + L)
    upper, lower = u >= L * (1 - 1e-15), u <= -L * (1 - 1e-15)
    free = ~(upper | lower)
    viol = np.concatenate([np.abs(g[free]), np.maximum(g[upper], 0), np.maximum(-g[lower], 0)])
    return float(viol.max(initial=0.0) / scale)


def test_random_cases_are_optimal_and_match_scipy(box):
    rng = np.random.default_rng(20261223)
    inside = solved = 0
    for _ in range(10_000):
        A = _random_A(rng)
        c = rng.uniform(-400.0, 400.0, 4)
        st, u = box(A, c)
        assert st in (INSIDE, SOLVED)
        assert np.all(np.abs(u) <= L)
        if st == INSIDE:
            inside += 1
            assert np.array_equal(u, c)
            continue
        solved += 1
        assert _kkt_gap(A, c, u) <= 1e-9
        ref = lsq_linear(A, A @ c, bounds=(-L, L), method="bvls", tol=1e-12)
        f_ours, f_ref = np.sum((A @ (u - c)) ** 2), np.sum((A @ (ref.x - c)) ** 2)
        assert f_ours <= f_ref * (1 + 1e-9) + 1e-18
    assert inside > 100 and solved > 5_000  # both paths are exercised


def test_the_identity_metric_is_clipping(box):
    c = np.array([200.0, -10.0, -300.0, 149.0])
    st, u = box(np.eye(4), c)
    assert st == SOLVED and np.array_equal(u, np.clip(c, -L, L))


def test_coupled_joints_share_the_shortfall(box):
    """With coupled joints the answer is not the clipped command: the free joints move to keep
    A u near A c, and the outputs' error is smaller than clipping's."""
    A = np.array([[1.0, 0.8, 0, 0], [0.8, 1.0, 0, 0], [0, 0, 1.0, 0], [0, 0, 0, 1.0]])
    c = np.array([200.0, 0.0, 0.0, 0.0])
    st, u = box(A, c)
    clip = np.clip(c, -L, L)
    assert st == SOLVED and u[0] == L and u[1] > 1.0
    assert np.linalg.norm(A @ (u - c)) < np.linalg.norm(A @ (clip - c))


def test_bad_input_falls_back_to_the_clipped_command(box):
    c = np.array([200.0, 0.0, -500.0, 1.0])
    st, u = box(np.full((4, 4), np.nan), c)
    assert st == FALLBACK and np.array_equal(u, np.clip(c, -L, L))
    st, u = box(np.zeros((4, 4)), c)  # singular: no unique optimum
    assert st == FALLBACK and np.array_equal(u, np.clip(c, -L, L))
    st, u = box(np.eye(4), c, limit=0.0)  # no limit
    assert st == INSIDE and np.array_equal(u, c)
