"""Fixed-node quadratures on sigma in [0, 1].

Two rules, both spectrally accurate for the smooth integrands of the zero dynamics:

* **Chebyshev-Lobatto** (`lobatto_nodes`, `integration_matrix`): N + 1 nodes including the
  endpoints; S is the cumulative integration matrix, (S f)_j = int_0^{sigma_j} f ds exactly
  for polynomials of degree <= N, its last row the Clenshaw-Curtis weights. The validity
  margins and the orbit profile use it (MARGIN_NODES = 64: the checks need the endpoints and a
  dense grid), and so does the gait optimizer's collocation.

* **Sausage-mapped Gauss-Legendre** (`mapped_gauss`): the n Gauss-Legendre nodes transplanted
  by the conformal "sausage" map g of Hale & Trefethen (SIAM J. Numer. Anal. 46, 2008), the
  degree-d Taylor truncation of arcsin, normalized so that g(+-1) = +-1. The rule is
  sigma_j = (g(x_j) + 1)/2, w_j = w_GL_j g'(x_j)/2, and its cumulative matrix is the Legendre
  spectral integration matrix of the mapped integrand f(g(x)) g'(x). The speed map F(beta) uses
  it (rabbit_codegen.zero_dynamics.SPEED_GAUSS_NODES).

Why the mapped rule for F. The step time T = int I / sqrt(2 zeta) dtheta is the hard integral:
zeta = xi2^2 / 2 dips in mid-step (to 0.1-0.4 of zeta+ on the committed gaits), so
1/sqrt(zeta) has branch points close to the real sigma interval, while I kappa2 and zeta
themselves are far smoother (their Chebyshev coefficients fall 100x faster). Plain
Gauss-Legendre and Clenshaw-Curtis waste resolution at the ends of the interval; the map
spreads the nodes more evenly (up to pi/2 fewer nodes for the same accuracy). Measured on 30
gaits (the committed gaits, the 19 members of the committed family, and characterization
offsets of +-0.1 rad torso / -0.05..+0.03 m step around paper and low-torque), as the largest
relative error of F against a converged 400-interval Chebyshev reference:

    rule                    nodes   max rel. error   paper gait   median
    Clenshaw-Curtis (old)    33       3.8e-11         7.0e-12      3e-15
    Clenshaw-Curtis          25       1.5e-08         3.4e-10      2e-13
    Gauss-Legendre           22       6.2e-08         1.5e-09      8e-15
    Gauss-Legendre           24       9.4e-09         2.7e-10      7e-15
    sausage d=5 Gauss        22       1.7e-09         4.9e-12      7e-14
    sausage d=7 Gauss        20       9.9e-09         2.3e-11      2e-11
    sausage d=7 Gauss        22       1.3e-10         1.6e-12      8e-13   <- emitted
    sausage d=9 Gauss        22       8.8e-10         7.4e-13      8e-12

(The worst gait is low-torque moved by (+0.05 rad, +0.03 m), whose zeta dips to 0.12 zeta+;
the map gives up a little on the smoothest gaits, median 8e-13 instead of 1e-14, for the
worst case. No 20-node rule tried, mapped, Kosloff-Tal-Ezer or composite, reached 1e-9 on all
30.)

The cost of F and dF/dbeta is linear in the node count (every node evaluates the mass matrix
and gravity on the manifold, forward and adjoint), so 22 mapped nodes instead of 33
Chebyshev nodes is both faster and, on the worst gait, as accurate. Measured (bare C, -O2,
2-core Xeon): rabbit_gait_m3_speed 2.9 us and _m5_speed 3.2 us, against 15.5 and 16.2 us for
the 33-node Chebyshev version with the impact map in the AD graph; about 9,000 and 9,800
operations, 0.3 ns each, of which the 110 sin/cos pairs take about 0.4 us.

Machine independence. Every table is computed in 40-digit arithmetic (mpmath, pure-Python
integers; the Lobatto integration matrix in 256-bit fixed-point integers) from closed
forms -- the nodes by Newton's method on P_n or from cos(pi j / N), the cumulative matrices
from the three-term recurrences and the discrete orthogonality of the polynomials at the
nodes -- and rounded once to double. No BLAS, LAPACK or vectorized
transcendental (numpy's SIMD cos and power differ in the last bit between processors) is on
the path, so the tables, and the C that embeds them, depend only on this file.
"""

from __future__ import annotations

from fractions import Fraction
from functools import cache
from math import factorial
from operator import mul

import mpmath
import numpy as np

SAUSAGE_DEGREE = 7
DIGITS = 40
"""Decimal digits of the arithmetic the tables are computed in before their one rounding."""


def _to_float(values) -> np.ndarray:
    """Round an (nested) list of mpf once to a float64 array."""
    return np.array(
        [[float(v) for v in row] for row in values]
        if values and isinstance(values[0], list)
        else [float(v) for v in values]
    )


@cache
def _lobatto_mp(N: int) -> tuple[list, list]:
    """(cos(pi r / N) for r = 0..2N-1, x_j = -cos(pi j / N)), in DIGITS digits."""
    with mpmath.workdps(DIGITS):
        cosines = [mpmath.cospi(mpmath.mpf(r) / N) for r in range(2 * N)]
    return cosines, [-cosines[j] for j in range(N + 1)]


@cache
def lobatto_nodes(N: int) -> np.ndarray:
    """sigma_j = (1 - cos(pi j / N)) / 2, j = 0..N (increasing, endpoints included)."""
    cosines, _ = _lobatto_mp(N)
    with mpmath.workdps(DIGITS):
        return _to_float([(1 - cosines[j]) / 2 for j in range(N + 1)])


_FIXED_BITS = 256
"""Fraction bits of the fixed-point integers integration_matrix is computed in."""


def _fixed(x: mpmath.mpf) -> int:
    """x in fixed point: the integer nearest x 2^_FIXED_BITS."""
    return int(mpmath.nint(mpmath.ldexp(x, _FIXED_BITS)))


def _round_div(a: int, b: int) -> int:
    """a / b (b > 0) rounded to the nearest integer."""
    return (2 * a + b) // (2 * b)


@cache
def _integral_constants(m: int) -> tuple[Fraction, int]:
    """(Q_m(-1), 2 (m + 1) (m - 1)) of _chebyshev_integral, m >= 2."""
    c = Fraction((-1) ** (m + 1), 2 * (m + 1)) - Fraction((-1) ** (m - 1), 2 * (m - 1))
    return c, 2 * (m + 1) * (m - 1)


def _chebyshev_integral(T: list[int], m: int) -> int:
    """Q_m = int_{-1}^{x} T_m in fixed point, from the values T[k] = T_k(x), k = 0..m+1:
    Q_0 = T_1 + 1, Q_1 = (T_2 - 1)/4, Q_m = T_{m+1}/(2(m+1)) - T_{m-1}/(2(m-1)) - Q_m(-1)."""
    one = 1 << _FIXED_BITS
    if m == 0:
        return T[1] + one
    if m == 1:
        return _round_div(T[2] - one, 4)
    c, d = _integral_constants(m)
    num = (T[m + 1] * (m - 1) - T[m - 1] * (m + 1)) * c.denominator - c.numerator * one * d
    return _round_div(num, d * c.denominator)


@cache
def integration_matrix(N: int) -> np.ndarray:
    """(N+1) x (N+1) matrix S with (S f)_j = int_0^{sigma_j} f(s) ds for f of degree <= N.

    The interpolant through the Lobatto nodes x_k = -cos(pi k / N) is
    f = sum_m a_m T_m, a_m = (2 / N) gamma_m sum_k eps_k f_k T_m(x_k) (gamma, eps = 1/2 at the
    ends, 1 inside), with T_m(x_j) = cos(pi m (N - j) / N); so
    S_jk = (1 / N) eps_k sum_m gamma_m T_m(x_k) Q_m(x_j) (ds = dx / 2).
    The cosines are rounded once to _FIXED_BITS-bit fixed point, the rest is integer
    arithmetic (each S_jk one correctly rounded division; 40-digit mpmath throughout gave
    the same doubles at N = 1..80, 96, 128 and took 0.48 s at N = 64, this 0.07 s).
    """
    cosines, _ = _lobatto_mp(N)
    with mpmath.workdps(DIGITS):
        C = [_fixed(c) for c in cosines]
    T = [[C[(m * (N - j)) % (2 * N)] for m in range(N + 2)] for j in range(N + 1)]
    Q = [[_chebyshev_integral(T[j], m) for m in range(N + 1)] for j in range(N + 1)]
    # gamma_m, eps_k = 1/2 at the ends: the inner terms doubled, the divisor 2N (4N at an end k)
    G = [[T[k][m] * (1 if m in (0, N) else 2) for m in range(N + 1)] for k in range(N + 1)]
    den = [(N << (2 * _FIXED_BITS)) * (4 if k in (0, N) else 2) for k in range(N + 1)]
    S = [[sum(map(mul, G[k], Q[j])) / den[k] for k in range(N + 1)] for j in range(N + 1)]
    S[0] = [0.0] * (N + 1)
    return np.array(S)


def _legendre_values(x: mpmath.mpf, n: int) -> list:
    """[P_0(x) .. P_n(x)] by (m + 1) P_{m+1} = (2m + 1) x P_m - m P_{m-1}."""
    P = [mpmath.mpf(1), x]
    for m in range(1, n):
        P.append(((2 * m + 1) * x * P[m] - m * P[m - 1]) / (m + 1))
    return P[: n + 1]


def _legendre_root(n: int, i: int) -> mpmath.mpf:
    """The i-th root of P_n in increasing order, by Newton's method from the Tricomi guess."""
    x = -mpmath.cos(mpmath.pi * (i + mpmath.mpf(3) / 4) / (n + mpmath.mpf(1) / 2))
    tol = mpmath.mpf(10) ** (-DIGITS + 2)
    for _ in range(100):
        P = _legendre_values(x, n)
        dP = n * (x * P[n] - P[n - 1]) / (x * x - 1)
        step = P[n] / dP
        x -= step
        if abs(step) < tol:
            return x
    raise ArithmeticError(f"Newton's method on P_{n} did not converge for root {i}")


@cache
def _gauss_legendre_mp(n: int) -> tuple[list, list, list]:
    """(x_k, w_k, S_jk = int_{-1}^{x_j} l_k) of the n-node Gauss-Legendre rule, DIGITS digits.

    w_k = 2 / ((1 - x_k^2) P_n'(x_k)^2). The Lagrange basis l_k = sum_{m < n} a_mk P_m with
    a_mk = (2m + 1)/2 w_k P_m(x_k) (the rule is exact for P_m l_k, degree <= 2n - 2), and
    int_{-1}^x P_m = (P_{m+1} - P_{m-1}) / (2m + 1) (m >= 1), so
    S_jk = w_k / 2 [x_j + 1 + sum_{m=1}^{n-1} P_m(x_k) (P_{m+1}(x_j) - P_{m-1}(x_j))].
    """
    with mpmath.workdps(DIGITS):
        x = [_legendre_root(n, i) for i in range(n)]
        P = [_legendre_values(xk, n) for xk in x]
        w = [
            2 / ((1 - xk * xk) * (n * (xk * Pk[n] - Pk[n - 1]) / (xk * xk - 1)) ** 2)
            for xk, Pk in zip(x, P)
        ]
        D = [[P[j][m + 1] - P[j][m - 1] for m in range(1, n)] for j in range(n)]
        S = [
            [w[k] / 2 * (x[j] + 1 + mpmath.fdot(P[k][1:n], D[j])) for k in range(n)]
            for j in range(n)
        ]
    return x, w, S


def sausage_coefficients(d: int) -> list[Fraction]:
    """Odd-power coefficients c_k of g(x) = sum_k c_k x^(2k+1), the arcsin series to degree d
    (odd), normalized so that g(1) = 1, as exact rationals."""
    if d < 1 or d % 2 == 0:
        raise ValueError(f"the sausage map needs an odd degree, got {d}")
    c = [
        Fraction(factorial(2 * k), 4**k * factorial(k) ** 2 * (2 * k + 1))
        for k in range((d + 1) // 2)
    ]
    total = sum(c)
    return [ck / total for ck in c]


def _sausage_mp(x: mpmath.mpf, d: int) -> tuple[mpmath.mpf, mpmath.mpf]:
    """(g(x), g'(x)) of the degree-d sausage map of [-1, 1] onto itself."""
    c = [mpmath.mpf(ck.numerator) / ck.denominator for ck in sausage_coefficients(d)]
    g = mpmath.fsum(ck * x ** (2 * k + 1) for k, ck in enumerate(c))
    dg = mpmath.fsum(ck * (2 * k + 1) * x ** (2 * k) for k, ck in enumerate(c))
    return g, dg


@cache
def mapped_gauss(n: int, d: int = SAUSAGE_DEGREE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(sigma (n,), weights (n,), S (n x n)) of the n-node sausage-mapped Gauss-Legendre rule.

    sum_j w_j f(sigma_j) approximates int_0^1 f ds; (S f)_j approximates int_0^{sigma_j} f ds
    (the Legendre interpolant of f(g(x)) g'(x) through the n nodes, integrated from -1). The
    nodes are symmetric, sigma_{n-1-j} = 1 - sigma_j, and increasing. d = 1 is plain
    Gauss-Legendre.
    """
    x, w, S = _gauss_legendre_mp(n)
    with mpmath.workdps(DIGITS):
        mapped = [_sausage_mp(xk, d) for xk in x]
        sigma = [(g + 1) / 2 for g, _ in mapped]
        weights = [wk * dg / 2 for wk, (_, dg) in zip(w, mapped)]
        S_sigma = [[S[j][k] * mapped[k][1] / 2 for k in range(n)] for j in range(n)]
    return _to_float(sigma), _to_float(weights), _to_float(S_sigma)
