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
"""

from __future__ import annotations

from functools import cache
from math import factorial

import numpy as np
from numpy.polynomial import chebyshev as C
from numpy.polynomial import legendre as L

SAUSAGE_DEGREE = 7


@cache
def lobatto_nodes(N: int) -> np.ndarray:
    """sigma_j = (1 - cos(pi j / N)) / 2, j = 0..N (increasing, endpoints included)."""
    return (1.0 - np.cos(np.pi * np.arange(N + 1) / N)) / 2.0


@cache
def integration_matrix(N: int) -> np.ndarray:
    """(N+1) x (N+1) matrix S with (S f)_j = int_0^{sigma_j} f(s) ds for f of degree <= N."""
    x = 2.0 * lobatto_nodes(N) - 1.0
    V = C.chebvander(x, N)
    coeffs = np.linalg.solve(V, np.eye(N + 1))  # column k: Chebyshev coefficients of e_k
    integrated = C.chebint(coeffs, lbnd=-1.0, axis=0)  # d/dx; ds = dx / 2
    S = C.chebval(x, integrated).T / 2.0
    S[0, :] = 0.0
    return S


def sausage_coefficients(d: int) -> np.ndarray:
    """Odd-power coefficients c_k of g(x) = sum_k c_k x^(2k+1), the arcsin series to degree d
    (odd), normalized so that g(1) = 1."""
    if d < 1 or d % 2 == 0:
        raise ValueError(f"the sausage map needs an odd degree, got {d}")
    c = np.array(
        [factorial(2 * k) / (4**k * factorial(k) ** 2 * (2 * k + 1)) for k in range((d + 1) // 2)]
    )
    return c / c.sum()


def sausage_map(x: np.ndarray, d: int = SAUSAGE_DEGREE) -> tuple[np.ndarray, np.ndarray]:
    """(g(x), g'(x)) of the degree-d sausage map of [-1, 1] onto itself."""
    c = sausage_coefficients(d)
    x = np.asarray(x, dtype=float)
    g = sum(ck * x ** (2 * k + 1) for k, ck in enumerate(c))
    dg = sum(ck * (2 * k + 1) * x ** (2 * k) for k, ck in enumerate(c))
    return g, dg


@cache
def mapped_gauss(n: int, d: int = SAUSAGE_DEGREE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(sigma (n,), weights (n,), S (n x n)) of the n-node sausage-mapped Gauss-Legendre rule.

    sum_j w_j f(sigma_j) approximates int_0^1 f ds; (S f)_j approximates int_0^{sigma_j} f ds
    (the Legendre interpolant of f(g(x)) g'(x) through the n nodes, integrated from -1). The
    nodes are symmetric, sigma_{n-1-j} = 1 - sigma_j, and increasing. d = 1 is plain
    Gauss-Legendre.
    """
    x, w = L.leggauss(n)
    coeffs = np.linalg.solve(L.legvander(x, n - 1), np.eye(n))
    S = L.legval(x, L.legint(coeffs, lbnd=-1.0, axis=0)).T  # int_{-1}^{x_j} in x
    g, dg = sausage_map(x, d)
    return (g + 1.0) / 2.0, w * dg / 2.0, S * (dg / 2.0)[None, :]
