"""The state at the start of a step on the periodic HZD orbit of an impact-invariant gait."""

from __future__ import annotations

import math

import numpy as np

from .._binding import named
from .._library import Library


def post_impact_orbit_state(library: Library, beta) -> tuple[np.ndarray, np.ndarray]:
    """(q+, dq+) at the start of a step on the periodic HZD orbit of an invariant beta.

    q+ = Phi(theta+) = (theta+, beta_0), dq+ = Phi'(theta+) dtheta+, Phi' = (1, M (beta_1 -
    beta_0) / (theta- - theta+)); zeta+ = delta^2 zeta- (rabbit_gait_m<M>_hzd) and
    dtheta+ = sqrt(2 zeta+) / I(theta+), I = 1^T D(q+) Phi'.
    """
    beta = np.asarray(beta, dtype=float)
    M = beta.shape[1] - 1
    theta_plus, theta_minus = beta[3, M], beta[3, 0]
    q = np.concatenate([[theta_plus], beta[:, 0]])
    dphi = np.concatenate([[1.0], M * (beta[:, 1] - beta[:, 0]) / (theta_minus - theta_plus)])
    hzd = library[f"rabbit_gait_m{M}_hzd"](beta)
    fn = library[f"rabbit_gait_m{M}_hzd"]
    delta2, zeta_minus = (float(v[0]) for v in named(fn, hzd, "delta2", "zeta_minus"))
    D = np.asarray(library["rabbit_mass_matrix"](q)[0], dtype=float)
    inertia = math.fsum((D * dphi[None, :]).ravel())  # exactly rounded: no BLAS kernel
    theta_dot = math.sqrt(2.0 * delta2 * zeta_minus) / inertia
    return q, dphi * theta_dot
