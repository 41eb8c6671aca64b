"""What a MuJoCo plant run returns and reports: its output, per-step contact statistics,
the run's notes and its provenance (rabbit.mujoco.plant walks it)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..walk import WalkOutput
from .mjcf import require_mujoco


@dataclass
class MujocoOutput(WalkOutput):
    """`Walker.run`'s output on the MuJoCo plant, plus what the contact did.

    events: the contact events, each {time, step, kind ("slip", "scuff", "lift", ...),
    detail}; contact: per closed step {step, max_stance_speed [m/s], max_stance_travel [m],
    max_cone_ratio (MuJoCo's |F_t| / F_n on the stance foot), min_stance_force [N],
    strike_steps (MuJoCo steps until the new stance foot is below 1 % of its strike speed),
    slip_ticks}; wall_time [s], simulated_time [s], real_time_factor (simulated / wall),
    mujoco_steps; settings: the MJCF options and thresholds used."""

    events: list = field(default_factory=list)
    contact: list = field(default_factory=list)
    wall_time: float = 0.0
    simulated_time: float = 0.0
    real_time_factor: float = 0.0
    mujoco_steps: int = 0
    settings: dict = field(default_factory=dict)
    loop: str = "python"
    loop_note: str | None = None


def finish(
    walker, d, t0, fall, interrupted, events, contact, wall, mj_steps, settings, loop, note
) -> MujocoOutput:
    """The run's MujocoOutput from either loop: the walker's samples and steps, its fall
    unless the engine's came first, the simulated time since t0 [s] and the wall time [s];
    loop: "c" or "python", note: why the Python loop ran in place of the C loop."""
    ext = walker.external_output()
    sim = float(d.time - t0)
    return MujocoOutput(
        samples=ext.samples,
        steps=ext.steps,
        fall=ext.fall if fall is None else fall,
        interrupted=interrupted,
        events=events,
        contact=contact,
        wall_time=wall,
        simulated_time=sim,
        real_time_factor=sim / wall if wall > 0 else math.inf,
        mujoco_steps=mj_steps,
        settings=settings,
        loop=loop,
        loop_note=note,
    )


class StepStats:
    """The contact statistics of one step (MujocoOutput.contact)."""

    def __init__(self, index: int):
        self.index = index
        self.max_speed = 0.0
        self.travel = 0.0
        self.cone = 0.0
        self.min_force = math.inf
        self.strike_steps = 0
        self.slip_ticks = 0
        self.unloaded_ticks = 0
        self.unloaded_max = 0.0

    def record(self) -> dict:
        return {
            "step": self.index,
            "max_stance_speed": self.max_speed,
            "max_stance_travel": self.travel,
            "max_cone_ratio": self.cone,
            "min_stance_force": self.min_force,
            "strike_steps": self.strike_steps,
            "slip_ticks": self.slip_ticks,
            "unloaded_ticks": self.unloaded_ticks,
            "longest_unloaded": self.unloaded_max,
        }


def strike_steps(v_now, v_strike) -> int:
    """0 when the new stance foot is below 1 % of its strike speed when the walker is told
    of the touchdown, else 1 (the strike is judged over the strike window)."""
    speed0 = float(np.linalg.norm(v_strike))
    return 0 if float(np.linalg.norm(v_now)) < 0.01 * max(speed0, 1e-12) else 1


def mujoco_notes(run: MujocoOutput) -> list[str]:
    """Lines for a run's notes: what MuJoCo's contact did (slips, the worst stance foot)."""
    out = [f"MuJoCo plant: {run.loop_note}"] if run.loop_note else []
    slips = [e for e in run.events if e["kind"] == "slip"]
    if slips:
        out.append(
            f"MuJoCo plant: the stance foot slipped in {len(slips)} control ticks (first at "
            f"t = {slips[0]['time']:.3f} s, step {slips[0]['step']}: {slips[0]['detail']})"
        )
    for e in run.events:
        if e["kind"] == "mujoco_warning":
            out.append(f"MuJoCo warned: {e['detail']}")
    if run.contact:
        speed = max(c["max_stance_speed"] for c in run.contact)
        travel = max(c["max_stance_travel"] for c in run.contact)
        out.append(
            f"MuJoCo plant: {run.real_time_factor:.2f}x real time; stance foot at most "
            f"{speed * 1e3:.2f} mm/s and {travel * 1e3:.3f} mm from where it settled"
        )
        unloaded = [c for c in run.contact if c["unloaded_ticks"]]
        if unloaded:
            longest = max(c["longest_unloaded"] for c in unloaded)
            out.append(
                f"MuJoCo plant: the stance foot carried no load in "
                f"{sum(c['unloaded_ticks'] for c in unloaded)} ticks of {len(unloaded)} steps "
                f"(hops; the longest {longest * 1e3:g} ms, first in step {unloaded[0]['step']})"
            )
    return out


def mujoco_provenance(run: MujocoOutput) -> dict:
    """The MuJoCo run's settings, timings and contact summary (for summary.json)."""
    mujoco = require_mujoco()

    contact = run.contact
    return {
        "version": mujoco.__version__,
        "loop": run.loop,
        **run.settings,
        "mujoco_steps": run.mujoco_steps,
        "wall_time": run.wall_time,
        "simulated_time": run.simulated_time,
        "real_time_factor": run.real_time_factor,
        "events": run.events[:50],
        "max_stance_speed": max((c["max_stance_speed"] for c in contact), default=None),
        "max_stance_travel": max((c["max_stance_travel"] for c in contact), default=None),
        "max_cone_ratio": max((c["max_cone_ratio"] for c in contact), default=None),
        "slip_ticks": sum(c["slip_ticks"] for c in contact),
        "unloaded_ticks": sum(c["unloaded_ticks"] for c in contact),
        "longest_unloaded": max((c["longest_unloaded"] for c in contact), default=None),
    }
