"""What a commanded run (rabbit.sim.commanded) returns: the C core's step records, the
trajectory, a fall, the state to continue from (`HybridResult`), built from the C core's
output (`result_of`)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..walk import FALL_NAMES, Fall, WalkOutput

FALL_CAUSES = FALL_NAMES[1:]
"""The causes a Fall can have (the C core's RABBIT_WALK_FALL_*, "none" left out)."""


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during a commanded run (rabbit.sim.commanded): `result` is what was computed
    up to it."""

    def __init__(self, result: HybridResult):
        super().__init__("interrupted")
        self.result = result


class FallError(RuntimeError):
    """Raised instead of returning when HybridOptions.raise_on_fall is set."""

    def __init__(self, fall: Fall):
        super().__init__(str(fall))
        self.fall = fall


@dataclass
class Trajectory:
    """Samples at the control rate: t [s], x = (q, dq, u) (n x 14), step index, y, dy, S_L, V_L,
    and the stance foot's (x_f [m], dx_f [m/s]) since its step began (n x 2; 0 while stuck)."""

    t: np.ndarray
    x: np.ndarray
    step: np.ndarray
    y: np.ndarray
    dy: np.ndarray
    S_L: np.ndarray
    V_L: np.ndarray
    stance_foot: np.ndarray | None = None

    @property
    def q(self) -> np.ndarray:
        return self.x[:, 0:5]

    @property
    def dq(self) -> np.ndarray:
        return self.x[:, 5:10]

    @property
    def u(self) -> np.ndarray:
        return self.x[:, 10:14]


@dataclass
class HybridState:
    """Where a run is: continue with `run_commanded(..., state)` (rabbit.sim.commanded)."""

    t: float
    x: np.ndarray
    beta: np.ndarray
    dbeta: np.ndarray
    step: int
    t_step_start: float
    step_complete: bool = True


@dataclass
class HybridResult:
    """A commanded run. steps: the C core's step records themselves (rabbit_walk_step, the
    fields of Core.step_dtype, read as attributes: `s.average_speed`, `s.complete`,
    `s.slip_ticks`; every field is a double, flags and counts included; what each means:
    core/rabbit_walk.h). With an external high level the high level's fields are NaN."""

    steps: list[np.record]
    trajectory: Trajectory | None
    fall: Fall | None
    final: HybridState
    n_ticks: int = 0

    def average_speeds(self) -> np.ndarray:
        return np.array([s.average_speed for s in self.steps])


def result_of(out: WalkOutput, st: dict, recorded: bool) -> HybridResult:
    """A HybridResult from the C core's samples, step records and final state."""
    steps = list(out.steps.view(np.recarray))
    s = out.samples
    trajectory = (
        Trajectory(
            np.array(s["t"]),
            np.array(s["x"]).reshape(-1, 14),
            np.array(s["step"]).astype(int),
            np.array(s["y"]).reshape(-1, 4),
            np.array(s["dy"]).reshape(-1, 4),
            np.array(s["S_L"]).reshape(-1, 4),
            np.array(s["V_L"]),
            np.array(s["stance_foot"]).reshape(-1, 2),
        )
        if recorded
        else None
    )
    final = HybridState(
        st["t"], st["x"], st["beta"], st["dbeta"], st["step"], st["t_step_start"], st["complete"]
    )
    return HybridResult(steps, trajectory, out.fall, final, st["ticks"])
