"""What a commanded run (rabbit.sim.commanded) returns: step records, the trajectory, a
fall, the state to continue from (`HybridResult`), built from the C core's output
(`result_of`)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..walk import FALL_NAMES, Fall, WalkOutput


@dataclass(frozen=True)
class StepRecord:
    """One single-support phase. step_length = swing-foot x at impact; speed = length / time.

    peak_abs_u [N m] (the torque the plant applied: u clipped to +-torque_limit, or the torque
    filter's output; peak_abs_torque is the same, its older name), peak_abs_u_cmd [N m] (the
    low level's commanded u before the limit and the filter), min_normal_force [N],
    max_friction_ratio |F_x / F_y| and min_foot_y (lowest swing-foot height [m]: ~0 from the
    end points, < 0 where the foot went into the ground) are taken over the control-rate
    samples of the step and the states just after and before its impacts.
    complete: the step began at an impact (or at a run start declared as one).
    slip_ticks: samples of the step (the same samples) whose stance reaction left the
    friction cone (HybridOptions.friction; 0 when not checked); impact_slip: the impulse of
    the impact ending the step left the cone (P_y <= 0 or |P_x| / P_y > mu). In contact =
    "strict" mode the first violation ends the run: slip_ticks stays 0, and the step whose
    impact slipped is the last record, with impact_slip True. With contact = "slip", slip_ticks
    counts the samples where the stance foot slid or jammed (the cone violated and the slide
    ill-posed: jam_ticks), slide [m] is the path length of the stance foot's slide in the step
    and slide_net [m] its displacement (included in average_speed).
    """

    index: int
    t_start: float
    t_impact: float
    step_length: float
    step_time: float
    average_speed: float
    peak_abs_u: float
    min_normal_force: float
    max_friction_ratio: float
    min_foot_y: float
    impulse: np.ndarray  # (x, y) [N s] on the new stance foot
    impulse_friction_ratio: float
    liftoff_vy: float  # old stance foot after impact [m/s]; >= 0 to lift off
    complete: bool
    slip_ticks: int = 0
    impact_slip: bool = False
    peak_abs_u_cmd: float = math.nan
    filter_ticks: int = 0
    slide: float = 0.0
    slide_net: float = 0.0
    jam_ticks: int = 0

    @property
    def peak_abs_torque(self) -> float:
        """The applied torque's peak (= peak_abs_u; the name of older versions)."""
        return self.peak_abs_u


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
    steps: list[StepRecord]
    trajectory: Trajectory | None
    fall: Fall | None
    final: HybridState
    n_ticks: int = 0

    def average_speeds(self) -> np.ndarray:
        return np.array([s.average_speed for s in self.steps])


def result_of(out: WalkOutput, st: dict, recorded: bool) -> HybridResult:
    """A HybridResult from the C core's samples, step records and final state."""
    steps = [
        StepRecord(
            index=int(r["index"]),
            t_start=float(r["t_start"]),
            t_impact=float(r["t_impact"]),
            step_length=float(r["step_length"]),
            step_time=float(r["step_time"]),
            average_speed=float(r["average_speed"]),
            peak_abs_u=float(r["peak_abs_u"]),
            min_normal_force=float(r["min_normal_force"]),
            max_friction_ratio=float(r["max_friction_ratio"]),
            min_foot_y=float(r["min_foot_y"]),
            impulse=np.array(r["impulse"]),
            impulse_friction_ratio=float(r["impulse_friction_ratio"]),
            liftoff_vy=float(r["liftoff_vy"]),
            complete=bool(r["complete"]),
            slip_ticks=int(r["slip_ticks"]),
            impact_slip=bool(r["impact_slip"]),
            peak_abs_u_cmd=float(r["peak_abs_u_cmd"]),
            filter_ticks=int(r["filter_ticks"]),
            slide=float(r["slide"]),
            slide_net=float(r["slide_net"]),
            jam_ticks=int(r["jam_ticks"]),
        )
        for r in out.steps
    ]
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
