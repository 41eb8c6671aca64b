"""rabbit.sim.orbit_start.post_impact_orbit_state is the C core's start on the periodic orbit
(orbit_start in core/rabbit_walk_start.c), checked against the formula evaluated here with an
exactly rounded sum, on the family's members and the single gaits."""

from __future__ import annotations

import math

import numpy as np
from conftest import requires_gcc

from rabbit._binding import named
from rabbit.gait import load_gait
from rabbit.sim.orbit_start import post_impact_orbit_state

pytestmark = requires_gcc


def _formula(library, beta) -> tuple[np.ndarray, np.ndarray]:
    """q+ = (theta+, beta_0), dq+ = Phi' sqrt(2 delta2 zeta-) / (1^T D(q+) Phi')."""
    M = beta.shape[1] - 1
    theta_plus, theta_minus = beta[3, M], beta[3, 0]
    q = np.concatenate([[theta_plus], beta[:, 0]])
    dphi = np.concatenate([[1.0], M * (beta[:, 1] - beta[:, 0]) / (theta_minus - theta_plus)])
    fn = library[f"rabbit_gait_m{M}_hzd"]
    delta2, zeta_minus = (float(v[0]) for v in named(fn, fn(beta), "delta2", "zeta_minus"))
    D = np.asarray(library["rabbit_mass_matrix"](q)[0], dtype=float)
    inertia = math.fsum((D * dphi[None, :]).ravel())
    return q, dphi * math.sqrt(2.0 * delta2 * zeta_minus) / inertia


def _gaits():
    family = load_gait("family")
    yield from (
        (f"family@{v:g}", family.library, m.beta) for v, m in zip(family.speeds, family.members)
    )
    for name in ("paper", "fast", "low-torque"):
        g = load_gait(name)
        yield name, g.library, g.beta


def test_the_orbit_start_is_the_formula_to_a_few_ulps():
    """q+ is exact; dq+ differs by at most 4 ulps (the C core sums 1^T D Phi' column by
    column, the formula here exactly rounded: 3 ulps at most on the committed gaits)."""
    n = 0
    for name, library, beta in _gaits():
        q, dq = post_impact_orbit_state(library, beta)
        q_ref, dq_ref = _formula(library, beta)
        assert q.tobytes() == q_ref.tobytes(), name
        ulps = np.abs(dq - dq_ref) / np.spacing(np.abs(dq_ref))
        assert ulps.max() <= 4, (name, ulps)
        n += 1
    assert n >= 4
