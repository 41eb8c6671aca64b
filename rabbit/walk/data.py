"""What crosses the binding: a research hook's `Tick` and `Command`, a run's `WalkOutput`
and its `Fall`."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Tick:
    """What a research hook sees at an update (read-only; arrays must not be modified)."""

    t: float
    step: int
    t_step_start: float
    x: np.ndarray
    y: np.ndarray
    dy: np.ndarray
    S_L: np.ndarray
    V_L: float
    foot_p: np.ndarray
    foot_v: np.ndarray
    grf: np.ndarray
    impact: bool  # an impact happened during the previous tick


@dataclass
class Command:
    """What a hook may change before the next period: beta, dbeta (4 x (M+1)), tau_dist (4)."""

    beta: np.ndarray
    dbeta: np.ndarray
    tau_dist: np.ndarray


Hook = Callable[[Tick, Command], None]


@dataclass(frozen=True)
class Fall:
    """Why and when a run stopped early: cause is one of the C core's fall names
    (rabbit_walk_fall_name, FALL_NAMES), detail the C core's sentence about it."""

    time: float
    step: int
    cause: str
    detail: str

    def __str__(self) -> str:
        return f"fall at t = {self.time:.4f} s in step {self.step}: {self.cause} ({self.detail})"


@dataclass
class WalkOutput:
    """Samples (structured array, Core.sample_dtype) and step records (Core.step_dtype)."""

    samples: np.ndarray
    steps: np.ndarray
    fall: Fall | None
    interrupted: bool = False
