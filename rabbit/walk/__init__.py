"""rabbit.walk: the closed loop's C core (core/rabbit_walk_*.c) driven from Python.

One `Walker` is one `rabbit_walk` struct of the C core, in memory this object owns (so
walkers in different threads never share a buffer). Python hands it whole spans: a run goes
in C until a step ends, an output buffer fills, the run is done or the robot falls, and the
samples and step records come back in preallocated numpy arrays whose fields the C library
describes itself (`rabbit_walk_fields`), so nothing here retypes the C layouts.

The configuration is the C struct `rabbit_walk_config`, viewed as named, typed fields
(`Config`); the speed demand and disturbance are live inputs, set between ticks
(`Walker.set_demand`, `run(on_tick=...)`) or by the C scenario driver from a
`ScenarioDriver` (rabbit_walk_scenario) attached as `Config.driver`; `rabbit.walk_config`
fills both from a scenario.

A research hook (`high_level = external`): the C core returns every update period, the
hook gets the `Tick` and sets the `Command` (beta, dbeta, tau_dist) for the next period.

Modules: `_abi` (return codes, modes, entry-point types), `_layout` (struct dtypes, row
buffers), `core` (`Core`, `Config`), `data` (hook and output records), `walker` (`Walker`).
"""

from ._abi import (
    DEMAND_SINE,
    DEMAND_STEPS,
    DONE,
    FALL_NAMES,
    FEEDBACK_MEASURED,
    FEEDBACK_MODEL,
    FELL,
    FULL,
    HL_EXTERNAL,
    HL_INTERNAL,
    KNOBS_FAMILY,
    KNOBS_GAIT,
    N_PLANT_PARAMS,
    PLANT_FUNCTIONS,
    PLANT_PARAM_FUNCTIONS,
    STEP,
    TICK,
    UPDATE,
    WalkError,
)
from .core import Config, Core, ScenarioDriver
from .data import Command, Fall, Hook, Tick, WalkOutput
from .walker import Walker

__all__ = [
    "DEMAND_SINE",
    "DEMAND_STEPS",
    "DONE",
    "FALL_NAMES",
    "FEEDBACK_MEASURED",
    "FEEDBACK_MODEL",
    "FELL",
    "FULL",
    "HL_EXTERNAL",
    "HL_INTERNAL",
    "KNOBS_FAMILY",
    "KNOBS_GAIT",
    "N_PLANT_PARAMS",
    "PLANT_FUNCTIONS",
    "PLANT_PARAM_FUNCTIONS",
    "STEP",
    "TICK",
    "UPDATE",
    "Command",
    "Config",
    "Core",
    "Fall",
    "Hook",
    "ScenarioDriver",
    "Tick",
    "WalkError",
    "WalkOutput",
    "Walker",
]
