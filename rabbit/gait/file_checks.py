"""The checks of a gait file beyond its JSON shape (exit status 2 and one line on the CLIs).

A single gait file is refused (InvalidGaitError, naming the file) when its beta has no
generated functions (M other than the generated degrees), is degenerate (theta- = theta+,
not finite, wrong shape), disagrees with the file's own "M" key, or has no periodic orbit
(the HZD fixed point is not finite, or its step time is not > 0, or dtheta/dt reaches
zero on the orbit: margins "theta_dot_zero"). A gait whose orbit exists but breaks other
margins (contact, torque) still loads: the run then shows what happens.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .errors import InvalidGaitError
from .model_record import GaitModelError


def _m_key(path: Path, data: dict, beta: np.ndarray) -> None:
    if "M" not in data:
        return
    m = data["M"]
    shape_m = beta.shape[1] - 1 if beta.ndim == 2 else None
    if isinstance(m, bool) or not isinstance(m, int) or m != shape_m:
        raise InvalidGaitError(
            f"gait file {path}: its key 'M' = {m!r} does not match its beta (shape "
            f"{tuple(beta.shape)}, M = {shape_m}); fix M or beta"
        )


def checked_gait(path: Path, data: dict, make: Callable[[np.ndarray], object]):
    """make(beta) for the file's beta, or InvalidGaitError with one line naming `path`."""
    try:
        beta = np.array(data["beta"], dtype=float)
    except (TypeError, ValueError) as exc:
        raise InvalidGaitError(
            f"gait file {path}: 'beta' is not a table of numbers ({exc})"
        ) from None
    _m_key(path, data, beta)
    try:
        gait = make(beta)
    except ValueError as exc:
        if isinstance(exc, (InvalidGaitError, GaitModelError)):  # each names its own fix
            raise
        raise InvalidGaitError(
            f"gait file {path}: {exc}; give a 4 x (M+1) beta of a generated degree"
        ) from None
    no_orbit = orbit_problem(gait)
    if no_orbit is not None:
        raise InvalidGaitError(f"gait file {path}: no periodic orbit ({no_orbit}); fix beta")
    return gait


def orbit_problem(gait) -> str | None:
    """Why `gait` has no periodic orbit, or None when it has one."""
    with np.errstate(all="ignore"):
        hzd = gait.hzd()
        bad = [k for k, v in hzd.items() if not math.isfinite(v)]
        if bad:
            return f"the HZD fixed point is not finite: {', '.join(bad)}"
        if not hzd["step_time"] > 0:
            return f"its step time {hzd['step_time']:.4g} s is not > 0"
        margins = gait.margins()
    if "theta_dot_zero" in margins.reasons:
        return "dtheta/dt reaches zero on the orbit: the robot falls back"
    return None
