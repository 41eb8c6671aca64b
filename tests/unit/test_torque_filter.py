"""The contact-constrained torque filter (core/rabbit_torque_filter.c) against general solvers.

The unit is compiled on its own into a shared library in tmp_path with the strict flags
(-std=c99 -Wall -Wextra -pedantic -Werror) and called through ctypes.

How the 10,000 random cases are checked (realistic magnitudes: F0 ~ ±300 N, Fu ~ ±5 1/m,
u_cmd ~ ±300 N m, L = 150 N m, F_min = 20 N, mu_c in 0.5..0.7, weights 1 or 0.5..2; a third of
the cases with a loaded foot, a third with a tenth of the torque authority; the sample gives
15 % inactive, 30 % clipped, 47 % active, 8 % infeasible):

* every case, feasible or not, by the KKT conditions from the filter's own multipliers,
  recomputed here in numpy: the box holds exactly, g_j <= t* + 1e-9 (t* = 0 when feasible),
  lambda >= 0, the bound multipliers have the sign of their bound, complementarity, and
  stationarity W (u - c) + A' lambda + nu = 0 to 1e-9 relative. For a convex QP these are
  sufficient, so they prove the result optimal without any other solver;
* every case against qpOASES (CasADi's conic, a general active-set QP solver): the same
  optimum to 1e-6 relative;
* the infeasible cases' t* against SciPy's HiGHS linear program min t s.t. g_j(u) <= t over
  the box, then the second stage (qpOASES with b_j + t*): same violation, same torque.

Both paths of the filter are compared: the dual active-set method and, on 1,500 cases, the
exhaustive enumeration (force_fallback = 1). 2,000 more cases vary F_min (-10, 0, 50 N), mu_c
(0.05..1.5), drop the limit and make Fu rank-deficient. The whole file runs in about 20 s.
"""

from __future__ import annotations

import ctypes
import math

import numpy as np
import pytest
from c_source_support import compile_unit
from conftest import REPO_ROOT, requires_gcc

CORE = REPO_ROOT / "core"

INACTIVE, CLIPPED, ACTIVE, INFEASIBLE, ERROR, FAILED = 0, 1, 2, 3, -1, -2
FAST, DUAL, ENUMERATE = 1, 2, 3
N_CASES = 10_000


class Params(ctypes.Structure):
    _fields_ = [
        ("limit", ctypes.c_double),
        ("normal_force_min", ctypes.c_double),
        ("mu_c", ctypes.c_double),
        ("weight", ctypes.c_double * 4),
        ("force_fallback", ctypes.c_int),
    ]


class Info(ctypes.Structure):
    _fields_ = [
        ("violation", ctypes.c_double),
        ("lam", ctypes.c_double * 3),
        ("nu", ctypes.c_double * 4),
        ("t_star", ctypes.c_double),
        ("kkt_residual", ctypes.c_double),
        ("method", ctypes.c_int),
        ("iterations", ctypes.c_int),
        ("active", ctypes.c_int),
    ]


D4 = ctypes.c_double * 4
D2 = ctypes.c_double * 2
D8 = ctypes.c_double * 8


@pytest.fixture(scope="module")
def lib(tmp_path_factory):
    lib = compile_unit(CORE / "rabbit_torque_filter.c", tmp_path_factory.mktemp("tf"))
    lib.rabbit_torque_filter_ex.restype = ctypes.c_int
    lib.rabbit_torque_filter.restype = ctypes.c_int
    return lib


class Filter:
    def __init__(self, lib, limit=150.0, fmin=20.0, mu_c=0.6, weight=(1, 1, 1, 1), fallback=0):
        self.lib = lib
        self.p = Params(limit, fmin, mu_c, D4(*weight), fallback)
        self.info = Info()
        self.out = D4()

    def __call__(self, F0, Fu, u_cmd):
        Fu = np.asarray(Fu, dtype=float)
        st = self.lib.rabbit_torque_filter_ex(
            ctypes.byref(self.p),
            D2(*F0),
            D8(*Fu.T.ravel()),  # column-major 2x4
            D4(*u_cmd),
            self.out,
            ctypes.byref(self.info),
        )
        return st, np.array(self.out[:]), self.info


def constraints(F0, Fu, fmin, mu):
    """g(u) = A u - b <= 0: F_min - F_n, F_t - mu F_n, -F_t - mu F_n."""
    ft, fn = Fu[0], Fu[1]
    A = np.array([-fn, ft - mu * fn, -ft - mu * fn])
    b = np.array([F0[1] - fmin, mu * F0[1] - F0[0], F0[0] + mu * F0[1]])
    return A, b


def random_cases(n: int, seed: int):
    """Three classes in turn: (0) a loaded foot and a moderate command (mostly inactive or
    clipped), (1) everything uniform (mostly active), (2) weak torque authority (Fu ~ ±0.5)
    with an unloaded or sliding foot (mostly infeasible)."""
    rng = np.random.default_rng(seed)
    cls = np.arange(n) % 3
    F0 = np.column_stack([rng.uniform(-300, 300, n), rng.uniform(-100, 400, n)])
    loaded = cls == 0
    F0[loaded] = np.column_stack([rng.uniform(-60, 60, n), rng.uniform(200, 400, n)])[loaded]
    Fu = rng.uniform(-5, 5, (n, 2, 4))
    Fu[loaded] *= 0.2
    Fu[cls == 2] *= 0.1
    u = rng.uniform(-300, 300, (n, 4))
    u[loaded] *= 0.6
    mu = rng.uniform(0.5, 0.7, n)
    w = np.where(rng.random((n, 1)) < 0.5, 1.0, rng.uniform(0.5, 2.0, (n, 4)))
    return F0, Fu, u, mu, w


def check_kkt(u, c, w, A, b, L, lam, nu, shift, tol=1e-9):
    """Raises AssertionError unless (u, lam, nu) is a KKT point of the QP with b + shift."""
    assert np.all(np.abs(u) <= L), "box"
    g = A @ u - b - shift
    scale = np.abs(b) + np.abs(A) @ np.abs(u) + abs(shift) + 1.0
    assert np.all(g <= tol * scale), f"primal {g}"
    assert np.all(lam >= 0.0), f"lambda {lam}"
    assert np.all(lam * np.minimum(g, 0) >= -1e-6 * (1 + lam) * scale), "complementarity"
    assert np.all((nu <= 0) | (u == L)) and np.all((nu >= 0) | (u == -L)), "bound signs"
    st = w * (u - c) + A.T @ lam + nu
    mag = np.abs(w * (u - c)) + np.abs(A.T) @ lam + np.abs(nu) + 1e-12
    assert np.all(np.abs(st) <= tol * mag.max()), f"stationarity {st}"


class Reference:
    """qpOASES through CasADi's conic interface, and HiGHS for t*."""

    def __init__(self):
        import casadi as ca

        self.qp = ca.conic(
            "ref",
            "qpoases",
            {"h": ca.Sparsity.dense(4, 4), "a": ca.Sparsity.dense(3, 4)},
            {"printLevel": "none", "error_on_fail": False},
        )

    def solve(self, c, w, A, b, L, status=False):
        lb = -L * np.ones(4) if L > 0 else -1e20 * np.ones(4)
        sol = self.qp(h=np.diag(w), g=-w * c, a=A, lba=-1e20 * np.ones(3), uba=b, lbx=lb, ubx=-lb)
        x = np.asarray(sol["x"]).ravel()
        return (x, bool(self.qp.stats()["success"])) if status else x

    @staticmethod
    def t_star(A, b, L):
        box = (-L, L) if L > 0 else (None, None)
        from scipy.optimize import linprog

        # min t  s.t.  A u - t <= b, -L <= u <= L
        res = linprog(
            c=[0, 0, 0, 0, 1],
            A_ub=np.hstack([A, -np.ones((3, 1))]),
            b_ub=b,
            bounds=[box] * 4 + [(None, None)],
            method="highs",
            options={"primal_feasibility_tolerance": 1e-10, "dual_feasibility_tolerance": 1e-10},
        )
        assert res.status == 0
        return res.fun


@pytest.fixture(scope="module")
def reference():
    pytest.importorskip("casadi")
    pytest.importorskip("scipy")
    return Reference()


def _check_case(lib, reference, F0, Fu, c, mu, w, L, fmin, worst, k):
    """One case: KKT from the filter's own multipliers, then the reference solvers."""
    st, u, info = Filter(lib, L, fmin, mu, w)(F0, Fu, c)
    assert st in (INACTIVE, CLIPPED, ACTIVE, INFEASIBLE), (k, st)
    box = L if L > 0 else math.inf
    A, b = constraints(F0, Fu, fmin, mu)
    lam, nu = np.array(info.lam[:]), np.array(info.nu[:])
    shift = info.t_star if st == INFEASIBLE else 0.0
    check_kkt(u, c, w, A, b, box, lam, nu, shift)
    g = A @ u - b
    if st == INFEASIBLE:
        t_ref = reference.t_star(A, b, L)
        assert t_ref > 0
        assert abs(info.violation - t_ref) <= 1e-7 * (1 + t_ref), (k, info.violation, t_ref)
        assert abs(np.max(g) - info.violation) <= 1e-9 * (1 + t_ref)
        worst["t_star"] = max(worst["t_star"], abs(info.violation - t_ref) / (1 + t_ref))
        # second stage: the closest torque with g_j <= t* (qpOASES on the relaxed QP; where
        # it fails on the degenerate set, relaxed by 1e-9 more and compared at 1e-5)
        ref, ok = reference.solve(c, w, A, b + t_ref, L, status=True)
        if not ok:
            ref = reference.solve(c, w, A, b + t_ref + 1e-9, L)
            worst["second_stage_relaxed"] += 1
        err = np.max(np.abs(u - ref)) / (1 + np.max(np.abs(ref)))
        assert err <= (1e-6 if ok else 1e-5), (k, u, ref)
        worst["infeas_u_rel"] = max(worst["infeas_u_rel"], err)
    else:
        assert np.all(g <= 1e-9 * (1 + np.abs(b))), (k, g)
        assert info.violation <= 1e-9 * (1 + np.abs(b).max())
        worst["viol"] = max(worst["viol"], info.violation)
        ref = reference.solve(c, w, A, b, L)
        err = np.max(np.abs(u - ref)) / (1 + np.max(np.abs(ref)))
        assert err <= 1e-6, (k, st, u, ref)
        worst["u_rel"] = max(worst["u_rel"], err)
    if st in (INACTIVE, CLIPPED):
        assert info.method == FAST
        assert np.array_equal(u, np.clip(c, -box, box))
        assert (st == INACTIVE) == np.array_equal(u, c)
    else:
        assert info.method == DUAL, (k, info.method)  # the fallback was never needed
    return st


def _worst():
    return {
        "u_rel": 0.0,
        "viol": 0.0,
        "t_star": 0.0,
        "infeas_u_rel": 0.0,
        "second_stage_relaxed": 0,
    }


@requires_gcc
def test_random_cases_against_qpoases_and_kkt(lib, reference):
    """10,000 random cases: KKT from the filter's multipliers, the same optimum as qpOASES,
    and for the infeasible ones t* as HiGHS and the second stage as qpOASES."""
    F0s, Fus, us, mus, ws = random_cases(N_CASES, seed=19)
    counts = {INACTIVE: 0, CLIPPED: 0, ACTIVE: 0, INFEASIBLE: 0}
    worst = _worst()
    for k in range(N_CASES):
        st = _check_case(
            lib, reference, F0s[k], Fus[k], us[k], mus[k], ws[k], 150.0, 20.0, worst, k
        )
        counts[st] += 1
    print(f"\ncounts {counts}; worst {worst}")
    # the sample covers every branch
    assert min(counts.values()) >= 200, counts


@requires_gcc
def test_other_parameters_and_degenerate_maps(lib, reference):
    """2,000 more: F_min in {-10, 0, 50} N (0 puts the apex of the cone in play), mu_c in
    0.05..1.5, no limit for a quarter, and a rank-1 Fu (a row or all columns parallel) for a
    third: the same checks."""
    F0s, Fus, us, _, ws = random_cases(2000, seed=23)
    rng = np.random.default_rng(29)
    counts = {INACTIVE: 0, CLIPPED: 0, ACTIVE: 0, INFEASIBLE: 0}
    worst = _worst()
    for k in range(len(us)):
        Fu = Fus[k].copy()
        if k % 3 == 1:
            Fu[rng.integers(2)] = 0.0  # only F_t or only F_n can be changed
        elif k % 3 == 2:
            Fu = np.outer(rng.uniform(-1, 1, 2), rng.uniform(-5, 5, 4))  # all parallel
        L = 0.0 if k % 4 == 3 else 150.0
        fmin, mu = (-10.0, 0.0, 50.0)[k % 3], rng.uniform(0.05, 1.5)
        st = _check_case(lib, reference, F0s[k], Fu, us[k], mu, ws[k], L, fmin, worst, k)
        counts[st] += 1
    print(f"\ncounts {counts}; worst {worst}")
    assert min(counts.values()) >= 50, counts


@requires_gcc
def test_fallback_enumeration_agrees(lib):
    """The exhaustive enumeration (force_fallback) returns the dual method's answer."""
    F0s, Fus, us, mus, ws = random_cases(1500, seed=7)
    worst = 0.0
    for k in range(len(us)):
        a = Filter(lib, 150.0, 20.0, mus[k], ws[k])
        e = Filter(lib, 150.0, 20.0, mus[k], ws[k], fallback=1)
        sa, ua, ia = a(F0s[k], Fus[k], us[k])
        se, ue, ie = e(F0s[k], Fus[k], us[k])
        assert sa == se, k
        if sa >= ACTIVE:
            assert ie.method == ENUMERATE
            A, b = constraints(F0s[k], Fus[k], 20.0, mus[k])
            check_kkt(
                ue,
                us[k],
                ws[k],
                A,
                b,
                150.0,
                np.array(ie.lam[:]),
                np.array(ie.nu[:]),
                ie.t_star if se == INFEASIBLE else 0.0,
            )
        worst = max(worst, np.max(np.abs(ua - ue)) / (1 + np.max(np.abs(ua))))
        assert worst <= 1e-9, (k, ua, ue)


@requires_gcc
def test_no_limit(lib, reference):
    """L <= 0: no bounds; the result is the projection onto the contact constraints only."""
    F0s, Fus, us, mus, ws = random_cases(500, seed=3)
    for k in range(len(us)):
        for L in (0.0, -1.0):
            st, u, info = Filter(lib, L, 20.0, mus[k], ws[k])(F0s[k], Fus[k], us[k])
            assert st in (INACTIVE, ACTIVE)  # Fu of rank 2 and no bounds: always feasible
            A, b = constraints(F0s[k], Fus[k], 20.0, mus[k])
            assert np.all(A @ u - b <= 1e-9 * (1 + np.abs(b)))
            assert np.all(np.array(info.nu[:]) == 0)
            ref = reference.solve(us[k], ws[k], A, b, 0.0)
            assert np.max(np.abs(u - ref)) <= 1e-6 * (1 + np.max(np.abs(ref)))


@requires_gcc
def test_inactive_returns_the_command_bit_for_bit(lib):
    f = Filter(lib)
    F0, Fu = [10.0, 300.0], np.zeros((2, 4))
    c = [1.0, -2.0, 3.5, 149.99]
    st, u, info = f(F0, Fu, c)
    assert st == INACTIVE and list(u) == c and info.violation == 0.0 and info.method == FAST
    st, u, _ = f(F0, Fu, [200.0, -2.0, 3.5, -151.0])
    assert st == CLIPPED and list(u) == [150.0, -2.0, 3.5, -150.0]


@requires_gcc
def test_cone_disabled_and_only_normal_force(lib, reference):
    """mu_c <= 0 drops the cone: only F_n >= F_min (one constraint) remains."""
    F0 = [500.0, 0.0]  # far outside any cone, but the cone is off
    Fu = np.array([[0.0, 0.0, 0.0, 0.0], [1.0, 2.0, -1.0, 0.5]])
    c = np.zeros(4)
    st, u, info = Filter(lib, 150.0, 20.0, 0.0)(F0, Fu, c)
    assert st == ACTIVE
    F_n = F0[1] + Fu[1] @ u
    assert F_n == pytest.approx(20.0, abs=1e-9)
    # the projection of 0 onto Fu_n.u = 20: u = 20 Fu_n / |Fu_n|^2
    assert np.allclose(u, 20.0 * Fu[1] / (Fu[1] @ Fu[1]), atol=1e-12)
    assert info.lam[1] == 0.0 and info.lam[2] == 0.0


@requires_gcc
def test_infeasible_rule_by_hand(lib):
    """Fu = 0: nothing the torques do changes F; t* = max_j g_j(F0) and u = clip(u_cmd)."""
    F0 = [100.0, 50.0]  # ratio 2 > mu_c = 0.5: g2 = 100 - 25 = 75
    st, u, info = Filter(lib, 150.0, 20.0, 0.5)(F0, np.zeros((2, 4)), [10.0, 200.0, -3.0, 0.0])
    assert st == INFEASIBLE
    assert info.violation == pytest.approx(75.0, rel=1e-12)
    assert np.array_equal(u, [10.0, 150.0, -3.0, 0.0])
    # one joint moves F_n only: the best is u_0 = +L (F_n as large as the limit allows),
    # F = (100, 20 + 150): g2 = 100 - 0.5 * 170 = 15 = t*, and only u_0 = L reaches it
    Fu = np.zeros((2, 4))
    Fu[1, 0] = 1.0
    st, u, info = Filter(lib, 150.0, 20.0, 0.5)([100.0, 20.0], Fu, [0.0, 0.0, 0.0, 0.0])
    assert st == INFEASIBLE
    assert info.violation == pytest.approx(15.0, abs=1e-9)
    assert np.allclose(u, [150.0, 0.0, 0.0, 0.0], atol=1e-9)


@requires_gcc
def test_infeasible_without_limit(lib):
    """L <= 0 and Fu of rank 1 (only F_n reachable along a line): t* on the line."""
    Fu = np.zeros((2, 4))
    Fu[0, 1] = 1.0  # only F_t can be changed
    F0 = [0.0, 10.0]  # F_n = 10 < 20 whatever u does: t* = 10 (F_t = 0 keeps the cone)
    st, u, info = Filter(lib, 0.0, 20.0, 0.6)(F0, Fu, [0.0, 50.0, 0.0, 0.0])
    assert st == INFEASIBLE
    assert info.violation == pytest.approx(10.0, abs=1e-9)
    # the closest u with g <= 10: |F_t| <= 0.6 * 10 + 10 = 16 -> u_1 = 16
    assert np.allclose(u, [0.0, 16.0, 0.0, 0.0], atol=1e-9)


@requires_gcc
@pytest.mark.parametrize(
    "field,value",
    [
        ("u", math.nan),
        ("F0", math.nan),
        ("Fu", math.inf),
        ("weight", 0.0),
        ("weight", -1.0),
        ("weight", math.nan),
        ("mu_c", math.nan),
        ("limit", math.nan),
        ("fmin", math.inf),
    ],
)
def test_bad_input_is_an_error_with_a_defined_output(lib, field, value):
    F0, Fu, c = [0.0, 300.0], np.ones((2, 4)), [1.0, 2.0, 300.0, -4.0]
    kw = {"limit": 150.0, "fmin": 20.0, "mu_c": 0.6, "weight": [1.0, 1.0, 1.0, 1.0]}
    if field == "u":
        c = [math.nan, 2.0, 300.0, -4.0]
    elif field == "F0":
        F0 = [math.nan, 300.0]
    elif field == "Fu":
        Fu = Fu.copy()
        Fu[1, 2] = value
    elif field == "weight":
        kw["weight"] = [1.0, value, 1.0, 1.0]
    else:
        kw[field] = value
    f = Filter(lib, kw["limit"], kw["fmin"], kw["mu_c"], kw["weight"])
    st, u, info = f(F0, Fu, c)
    assert st == ERROR
    assert math.isnan(info.violation)
    assert np.all(np.isfinite(u))
    expect = np.array([0.0 if math.isnan(v) else v for v in c])
    if field != "limit":
        expect = np.clip(expect, -150, 150)
    assert np.array_equal(u, expect)


@requires_gcc
def test_short_api_and_aliasing(lib):
    """rabbit_torque_filter (violation pointer, may be NULL) with u_out aliasing u_cmd."""
    F0s, Fus, us, mus, ws = random_cases(50, seed=5)
    for k in range(50):
        p = Params(150.0, 20.0, mus[k], D4(*ws[k]), 0)
        buf, v = D4(*us[k]), ctypes.c_double()
        st = lib.rabbit_torque_filter(
            ctypes.byref(p), D2(*F0s[k]), D8(*Fus[k].T.ravel()), buf, buf, ctypes.byref(v)
        )
        st2, u2, info = Filter(lib, 150.0, 20.0, mus[k], ws[k])(F0s[k], Fus[k], us[k])
        assert st == st2 and list(buf) == list(u2) and v.value == info.violation
        assert (
            lib.rabbit_torque_filter(
                ctypes.byref(p), D2(*F0s[k]), D8(*Fus[k].T.ravel()), D4(*us[k]), D4(), None
            )
            == st
        )


@requires_gcc
def test_threads_give_the_serial_answers(lib):
    """No globals or static state: 4 threads (ctypes releases the GIL) reproduce the serial
    results bit for bit."""
    from concurrent.futures import ThreadPoolExecutor

    F0s, Fus, us, mus, ws = random_cases(2000, seed=31)

    def run(ks):
        return [Filter(lib, 150.0, 20.0, mus[k], ws[k])(F0s[k], Fus[k], us[k])[1] for k in ks]

    serial = run(range(2000))
    with ThreadPoolExecutor(4) as pool:
        parts = list(pool.map(run, [range(j, 2000, 4) for j in range(4)]))
    for j, part in enumerate(parts):
        for i, u in enumerate(part):
            assert np.array_equal(u, serial[j + 4 * i])
