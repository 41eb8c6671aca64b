"""Fixed-node spectral quadrature on sigma in [0, 1] (Chebyshev-Lobatto nodes).

S is the cumulative integration matrix: for f sampled at the nodes, (S f)_j approximates
int_0^{sigma_j} f ds exactly for polynomials of degree <= N; its last row holds the
Clenshaw-Curtis weights. Both converge exponentially for smooth integrands.
"""

from __future__ import annotations

from functools import cache

import numpy as np
from numpy.polynomial import chebyshev as C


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
