"""The state at the start of a step on the periodic HZD orbit of an impact-invariant gait: the
C core's own start (orbit_start in core/rabbit_walk_start.c), read from a walker."""

from __future__ import annotations

import numpy as np

from .. import walk_config
from .._library import Library
from ..walk import Core, Walker
from .options import HybridOptions


def post_impact_orbit_state(library: Library, beta) -> tuple[np.ndarray, np.ndarray]:
    """(q+, dq+) at the start of a step on the periodic HZD orbit of an invariant beta.

    q+ = Phi(theta+) = (theta+, beta_0), dq+ = Phi'(theta+) dtheta+, Phi' = (1, M (beta_1 -
    beta_0) / (theta- - theta+)); zeta+ = delta^2 zeta- (rabbit_gait_m<M>_hzd) and
    dtheta+ = sqrt(2 zeta+) / I(theta+), I = 1^T D(q+) Phi'. Computed by the C core: a
    walker commanded with beta and no start state starts there (rabbit_walk_init);
    WalkError when beta has no periodic orbit.
    """
    beta = np.asarray(beta, dtype=float)
    M = beta.shape[1] - 1
    cfg = walk_config.external(Core.of(library), M, HybridOptions(), beta, None)
    x = Walker(library, cfg).state()["x"]
    return x[:5], x[5:10]
