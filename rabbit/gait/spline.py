"""The natural cubic spline of the family chart, solved without LAPACK.

scipy's CubicSpline solves its tridiagonal system with LAPACK's banded solver, whose last bits
follow the BLAS kernel OpenBLAS picks for the processor; the spline's coefficients go into
the C core, so a run would depend on the machine. This solves the same system by the Thomas
algorithm in elementwise float arithmetic (each operation correctly rounded, the same on every
IEEE-754 machine) and hands the coefficients to scipy's PPoly, which only evaluates them.

With knots x_0 < ... < x_n, h_i = x_{i+1} - x_i and second derivatives m_i (m_0 = m_n = 0):

    h_{i-1} m_{i-1} + 2 (h_{i-1} + h_i) m_i + h_i m_{i+1} = 6 (s_i - s_{i-1}),  i = 1..n-1,
    s_i = (y_{i+1} - y_i) / h_i,

and on [x_i, x_{i+1}], in powers of t = x - x_i:
y = y_i + (s_i - h_i (2 m_i + m_{i+1}) / 6) t + (m_i / 2) t^2 + (m_{i+1} - m_i) / (6 h_i) t^3.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import PPoly


def natural_cubic_spline(x, y) -> PPoly:
    """The C^2 interpolant of the rows y[i] (shape (n + 1, ...)) at the knots x[i], with zero
    second derivative at both ends (scipy's CubicSpline(x, y, axis=0, bc_type="natural"))."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.ndim != 1 or x.size < 2 or y.shape[0] != x.size:
        raise ValueError(f"a spline needs >= 2 knots and one row of y per knot, got {y.shape}")
    h = np.diff(x)
    if np.any(h <= 0):
        raise ValueError(f"spline knots must increase strictly: {x}")
    h_rows = h.reshape((-1,) + (1,) * (y.ndim - 1))
    slope = np.diff(y, axis=0) / h_rows
    m = np.zeros_like(y)
    n = x.size - 1
    if n > 1:
        diag = 2.0 * (h[:-1] + h[1:])
        rhs = 6.0 * np.diff(slope, axis=0)
        for i in range(1, n - 1):  # forward elimination (h[i] is the sub-diagonal of row i)
            factor = h[i] / diag[i - 1]
            diag[i] = diag[i] - factor * h[i]
            rhs[i] = rhs[i] - factor * rhs[i - 1]
        inner = np.zeros_like(rhs)
        inner[-1] = rhs[-1] / diag[-1]
        for i in range(n - 3, -1, -1):
            inner[i] = (rhs[i] - h[i + 1] * inner[i + 1]) / diag[i]
        m[1:-1] = inner
    c = np.empty((4, n) + y.shape[1:])
    c[0] = (m[1:] - m[:-1]) / (6.0 * h_rows)
    c[1] = m[:-1] / 2.0
    c[2] = slope - h_rows * (2.0 * m[:-1] + m[1:]) / 6.0
    c[3] = y[:-1]
    return PPoly(c, x)
