"""Run analysis for the figures: demand segments and changes, disturbance windows, falls.

Everything here reads a loaded `rabbit.results.Run` and draws nothing. Demand segments
are the maximal runs of steps with the same ``v_desired`` in steps.csv; the disturbance
window is the span of the steps marked ``disturbed`` (summary.json's window only when
that column is absent).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..results import Run


@dataclass(frozen=True)
class Segment:
    """A maximal run of steps with the same desired speed: steps first..last (inclusive)."""

    first: int
    last: int
    v_desired: float


def _same(a: float, b: float) -> bool:
    return abs(a - b) <= 1e-6 * max(1.0, abs(a), abs(b))


def demand_segments(run: Run) -> list[Segment]:
    """Maximal runs of consecutive steps with the same desired speed (steps.csv)."""
    steps, v = run.step_index, run.steps["v_desired"]
    segments: list[Segment] = []
    first = 0
    for i in range(1, len(v) + 1):
        if i == len(v) or not _same(v[i], v[first]):
            segments.append(Segment(int(steps[first]), int(steps[i - 1]), float(v[first])))
            first = i
    return segments


def demand_is_piecewise_constant(run: Run) -> bool:
    """True for a step demand (few long segments), false for a sinusoid.

    summary.json decides when it says (``demand.kind``, or its ``segments`` carry one
    ``demand`` each or a ``demand_min``); otherwise a demand is piecewise constant when it
    has at most 12 segments of at least 3 steps on average.
    """
    demand = run.summary.get("demand")
    if isinstance(demand, dict) and demand.get("kind") in ("steps", "sine"):
        return demand["kind"] == "steps"
    segments = run.summary.get("segments")
    if isinstance(segments, list) and segments and all(isinstance(x, dict) for x in segments):
        if all("demand" in x for x in segments):  # rabbit.results: one demand per segment
            return True
        if any("demand_min" in x for x in segments):  # ... a range for a sinusoid
            return False
    n_segments = len(demand_segments(run))
    if n_segments == 0:
        return False
    return n_segments == 1 or (n_segments <= 12 and len(run.step_index) >= 3 * n_segments)


def demand_changes(run: Run) -> list[int]:
    """The first step of each new demand (empty for a continuous demand)."""
    if not demand_is_piecewise_constant(run):
        return []
    return [s.first for s in demand_segments(run)[1:]]


def disturbed_steps(run: Run) -> np.ndarray:
    """Boolean per steps.csv row: a disturbance acted during the step.

    From the ``disturbed`` column when present, else from summary.json's disturbance
    (steps first_step .. first_step + n_steps - 1, unless its amplitude is 0).
    """
    if "disturbed" in run.steps:
        return run.steps["disturbed"] != 0
    dist = run.summary.get("disturbance")
    if not dist or not dist.get("n_steps") or dist.get("amplitude", 1.0) == 0:
        return np.zeros(len(run.step_index), dtype=bool)
    first = dist["first_step"]
    return (run.step_index >= first) & (run.step_index < first + dist["n_steps"])


def disturbance_window_steps(run: Run) -> tuple[int, int] | None:
    """(first, last) disturbed step, inclusive; None without disturbance."""
    mask = disturbed_steps(run)
    if not mask.any():
        return None
    s = run.step_index[mask]
    return int(s.min()), int(s.max())


def disturbance_window_time(run: Run) -> tuple[float, float] | None:
    """(start, end) [s]: from the first disturbed step's start to the last one's impact."""
    window = disturbance_window_steps(run)
    if window is None:
        return None
    rows = (run.step_index >= window[0]) & (run.step_index <= window[1])
    if not rows.any():
        return None
    return float(run.steps["t_start"][rows].min()), float(run.steps["t_impact"][rows].max())


def step_start_time(run: Run, step: int) -> float | None:
    """t_start [s] of `step` in steps.csv; None when the table lacks it."""
    rows = np.flatnonzero(run.step_index == step)
    return float(run.steps["t_start"][rows[0]]) if rows.size else None


def step_slices(step: np.ndarray) -> list[tuple[int, slice]]:
    """(step index, slice of samples) for each maximal run of equal `step` values."""
    step = np.asarray(step)
    if step.size == 0:
        return []
    edges = np.concatenate(([0], np.flatnonzero(np.diff(step) != 0) + 1, [step.size]))
    return [(int(step[a]), slice(int(a), int(b))) for a, b in zip(edges[:-1], edges[1:])]


def step_phase(run: Run) -> np.ndarray:
    """Share of its step (0 at the step's start, 1 at its impact) of every sample; NaN for
    the samples of a step that steps.csv lacks (an unfinished step)."""
    traj = run.trajectory
    t, step = traj["t"], traj["step"]
    phase = np.full(len(t), np.nan)
    starts = dict(zip(run.steps["step"].tolist(), run.steps["t_start"].tolist()))
    ends = dict(zip(run.steps["step"].tolist(), run.steps["t_impact"].tolist()))
    for k, sl in step_slices(step):
        if k in starts and ends[k] > starts[k]:
            phase[sl] = (t[sl] - starts[k]) / (ends[k] - starts[k])
    return phase


def fall_of(run: Run) -> dict | None:
    """summary.json's ``fall`` ({time, step, cause, detail}) when the robot fell."""
    fall = run.summary.get("fall")
    return fall if isinstance(fall, dict) else None


__all__ = [
    "Segment",
    "demand_changes",
    "demand_is_piecewise_constant",
    "demand_segments",
    "disturbance_window_steps",
    "disturbance_window_time",
    "disturbed_steps",
    "fall_of",
    "step_phase",
    "step_slices",
    "step_start_time",
]
