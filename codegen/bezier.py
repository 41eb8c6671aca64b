"""Bezier polynomials (paper eq. 8): h(s) = sum_k alpha_k C(M, k) s^k (1 - s)^(M - k)."""

from __future__ import annotations

from math import comb

import casadi as ca


def bernstein(M: int, s) -> list:
    """The M + 1 Bernstein basis polynomials of degree M at s."""
    return [comb(M, k) * s**k * (1 - s) ** (M - k) for k in range(M + 1)]


def bezier(alpha, s):
    """h(s) for coefficient columns alpha (n x (M+1))."""
    M = alpha.shape[1] - 1
    basis = bernstein(M, s)
    out = 0
    for k in range(M + 1):
        out = out + alpha[:, k] * basis[k]
    return out


def bezier_derivative_coefficients(alpha):
    """Coefficients of dh/ds, a Bezier polynomial of degree M - 1: M (alpha_{k+1} - alpha_k)."""
    M = alpha.shape[1] - 1
    return ca.horzcat(*[M * (alpha[:, k + 1] - alpha[:, k]) for k in range(M)])


def bezier_with_derivatives(alpha, s):
    """(h, dh/ds, d2h/ds2) at s."""
    d1 = bezier_derivative_coefficients(alpha)
    d2 = bezier_derivative_coefficients(d1) if d1.shape[1] > 1 else ca.SX.zeros(alpha.shape[0], 1)
    return bezier(alpha, s), bezier(d1, s), bezier(d2, s)
