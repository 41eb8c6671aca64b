"""One closed-loop run for a study trial, with everything that does not change between
trials (the gait family, its knob map, the reachable speed range, the C core) loaded once
per process and kept.

`run(scenario, steps)` walks a `rabbit.scenario.Scenario` in the generated C core exactly
as `rabbit.simulate.simulate` does (same configuration of the core), but without the files,
figures, progress lines and provenance of a single run, and returns a small `Outcome`: the
fall (if any), the per-step walked and demanded speeds, peak torque and friction ratio.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from ..scenario import HighLevel, Scenario


@dataclass(frozen=True)
class Outcome:
    """What a study needs from one run.

    fell: the run ended in a fall; fall_cause, fall_step, fall_time, fall_detail describe
    it ("" / -1 / nan when it did not fall). v_actual, v_desired: walked and demanded
    average speed [m/s] of each completed step; disturbed: 1 where a disturbance pulse
    acted in the step. peak_abs_u [N m]: largest |u| of the
    controller at the control ticks of the whole run (the falling step too; the plant
    applies u clipped to +-torque_limit, so the applied peak is min(peak_abs_u, limit));
    max_friction_ratio: largest |F_x| / F_y of the stance foot over the completed steps (as
    in a run's summary.json).
    """

    fell: bool
    fall_cause: str
    fall_step: int
    fall_time: float
    fall_detail: str
    v_actual: tuple[float, ...]
    v_desired: tuple[float, ...]
    disturbed: tuple[int, ...]
    peak_abs_u: float
    max_friction_ratio: float
    slip_steps: int = 0  # completed steps with a friction-cone violation (contact = report)

    @property
    def steps_completed(self) -> int:
        return len(self.v_actual)


@functools.lru_cache(maxsize=8)
def gait(name: str, model: str = "rabbit"):
    """The gait or gait family `name` on `model` (rabbit.gait.load_gait), loaded once per
    process."""
    from ..gait import load_gait

    return load_gait(name, model=model)


@functools.lru_cache(maxsize=32)
def knobs_and_range(
    gait_name: str, high_level: HighLevel, active: tuple[str, ...], model: str = "rabbit"
):
    """(knob map, reachable speed range) of a gait under high-level settings, once per
    process (the range is a march along the valid region: tens of milliseconds)."""
    from ..knobs import scenario_knobs
    from ..reachable import reachable_range

    knobs = scenario_knobs(gait(gait_name, model), high_level, active)
    return knobs, reachable_range(knobs, active, high_level)


@functools.lru_cache(maxsize=8)
def core(gait_name: str, model: str = "rabbit"):
    """The C core (rabbit.walk.Core) of the gait's generated library, once per process."""
    from ..walk import Core

    return Core.of(gait(gait_name, model).library)


def warm(
    gait_name: str = "family",
    high_level: HighLevel | None = None,
    active=("pace",),
    model: str = "rabbit",
    engine: str = "rigid",
):
    """Load the gait, its knob map, reachable range and the C core into this process (and,
    for the MuJoCo engine, its C loop: built once, rabbit.mujoco.native)."""
    core(gait_name, model)
    knobs_and_range(gait_name, high_level or HighLevel(), tuple(active), model)
    if engine == "mujoco":
        from ..mujoco.native import c_loop

        c_loop()


def walker(sc: Scenario):
    """A Walker of scenario `sc` in the C core (the process's cached gait, knobs and range)."""
    from .. import walk_config
    from ..walk import Walker

    knobs, reachable = knobs_and_range(sc.gait, sc.high_level, tuple(sc.knobs), sc.model)
    options = walk_config.hybrid_options(sc)
    cfg = walk_config.scenario(core(sc.gait, sc.model), sc, knobs, options, reachable)
    return Walker(gait(sc.gait, sc.model).library, cfg)


def _mujoco(walker_, sc: Scenario, steps: int):
    """The run on the MuJoCo plant (rabbit.mujoco.plant, its C loop when available) and its
    per-step contact as MuJoCo measured it."""
    from ..mujoco.plant import run_mujoco

    out = run_mujoco(
        walker_,
        gait(sc.gait, sc.model).library.params,
        int(steps),
        friction=sc.plant.friction,
        torque_limit=sc.plant.saturation,
        contact=sc.plant.contact,
        max_slip=sc.plant.max_slip,
    )
    if out.interrupted:
        raise KeyboardInterrupt
    return out, {int(c["step"]): c for c in out.contact}


def run(sc: Scenario, steps: int, plant_params=None) -> Outcome:
    """Walk scenario `sc` for `steps` steps (or to a fall) in the C core, on its plant
    engine (rigid, or MuJoCo: the friction ratio and slips are then MuJoCo's own contact's,
    as in a run's steps.csv); the outcome. plant_params: the 12 link parameters of a
    parametric plant (Walker.set_plant_params), None for the controller's own model."""
    walker_ = walker(sc)
    if plant_params is not None:
        walker_.set_plant_params(plant_params)
    if sc.plant.engine == "mujoco":
        out, contact = _mujoco(walker_, sc, steps)
    else:
        out, contact = walker_.run(int(steps)), None
    rows = out.steps
    f = out.fall
    if contact is not None:  # the plant's own contact, not the controller's prediction
        ratio = [contact[int(i)]["max_cone_ratio"] for i in rows["index"] if int(i) in contact]
        slips = [contact[int(i)]["slip_ticks"] > 0 for i in rows["index"] if int(i) in contact]
    else:
        ratio = rows["max_friction_ratio"].tolist()
        slips = ((rows["slip_ticks"] > 0) | (rows["impact_slip"] != 0)).tolist()

    samples = out.samples
    u = np.asarray(samples["x"]).reshape(len(samples), -1)[:, 10:14] if len(samples) else None

    return Outcome(
        fell=f is not None,
        fall_cause=f.cause if f is not None else "",
        fall_step=int(f.step) if f is not None else -1,
        fall_time=float(f.time) if f is not None else math.nan,
        fall_detail=f.detail if f is not None else "",
        v_actual=tuple(float(v) for v in rows["average_speed"]),
        v_desired=tuple(float(v) for v in rows["v_desired"]),
        disturbed=tuple(int(v == 1.0) for v in rows["disturbed"]),
        peak_abs_u=float(np.abs(u).max()) if u is not None else math.nan,
        max_friction_ratio=float(np.max(ratio)) if ratio else math.nan,
        slip_steps=int(sum(slips)),
    )
