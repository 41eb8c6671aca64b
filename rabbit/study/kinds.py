"""The registry of study kinds and the one entry point a worker runs: `run_trial`.

A study kind is a `Kind`: its parameters (a frozen dataclass, the same for every trial),
a pure trial function `trial(params, index, seed) -> dict` (one row of trials.csv), the
row's columns and how the rows are grouped into classes for the survival statistics.
Kinds live in their own modules, each defining a module attribute `KIND`; `KIND_MODULES`
maps a kind's name to its module, which is imported only when the kind is used. A worker
(a local process or a Dask worker) receives the module's name, not a function object, so a
kind works on any worker where its module can be imported. A new kind is one module and one
line in `KIND_MODULES` (or a `register(name, module)` call before the study starts).

Seeds: trial `index` of a study with seed `seed` draws its random numbers from
`trial_rng(seed, index)`, a generator seeded by `trial_seed(seed, index)`, the first 64-bit
word of `numpy.random.SeedSequence(seed, spawn_key=(index,))` (the same stream as
`SeedSequence(seed).spawn(n)[index]` for any n > index). A trial's row depends on
(params, index, seed) alone, so it is the same whichever worker runs it, in whatever order.
"""

from __future__ import annotations

import importlib
import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

KIND_MODULES: dict[str, str] = {
    "push": "rabbit.study.push",
    "mismatch": "rabbit.study.mismatch",
}
"""Study kinds: name -> the module defining `KIND`."""


@dataclass(frozen=True)
class Kind:
    """One kind of study.

    name, description: for the command line and summary.json. defaults: a frozen dataclass
    of the kind's parameters with at least `steps` (steps walked per trial; --steps
    overrides it). trial(params, index, seed) -> dict: a pure function giving one row with
    at least the columns trial, seed, class, survived (0/1), fall_cause and speed_error
    (nan for a fall); columns: the row's keys in trials.csv order. `class` holds the centre
    of the trial's class on the x axis of the survival curve (x_label, x_unit), e.g. the
    pulse magnitude [N m]. series: a column splitting the trials into separate curves (e.g.
    a feedback mode) or None. check(params): raises ValueError on parameters the kind cannot
    run. warm(params): loads what every trial needs, once per worker process (optional).
    extra(rows, params) -> dict: more entries for summary.json (optional).
    """

    name: str
    description: str
    defaults: Any
    trial: Callable[[Any, int, int], dict]
    columns: tuple[str, ...]
    x_label: str
    x_unit: str = ""
    series: str | None = None
    check: Callable[[Any], None] | None = None
    warm: Callable[[Any], None] | None = None
    extra: Callable[[list[dict], Any], dict] | None = None


def kind_names() -> list[str]:
    """The registered kinds' names, sorted."""
    return sorted(KIND_MODULES)


def register(name: str, module: str) -> None:
    """Register kind `name`, defined as `KIND` in the importable module `module`."""
    KIND_MODULES[name] = module


def get_kind(name: str) -> Kind:
    """The registered kind `name` (KeyError naming the known kinds otherwise)."""
    if name not in KIND_MODULES:
        raise KeyError(f"unknown study kind {name!r}; the kinds are {', '.join(kind_names())}")
    return load_kind(KIND_MODULES[name])


def load_kind(module: str) -> Kind:
    """The `KIND` of a module, imported by name."""
    kind = importlib.import_module(module).KIND
    if not isinstance(kind, Kind):
        raise TypeError(f"{module}.KIND is not a rabbit.study.kinds.Kind")
    return kind


def trial_seed(seed: int, index: int) -> int:
    """The 64-bit seed of trial `index` in a study with seed `seed`."""
    ss = np.random.SeedSequence(int(seed), spawn_key=(int(index),))
    return int(ss.generate_state(1, np.uint64)[0])


def trial_rng(seed: int, index: int) -> np.random.Generator:
    """The random generator of trial `index` in a study with seed `seed`."""
    return np.random.default_rng(trial_seed(seed, index))


_WARM: set = set()


def run_trial(module: str, params: Any, index: int, seed: int) -> dict:
    """One trial: the row of trial `index` of the kind in `module` (what a worker runs).

    The kind's `warm` runs once per process and parameter set before the first trial.
    """
    kind = load_kind(module)
    key = (module, params)
    if kind.warm is not None and key not in _WARM:
        kind.warm(params)
        _WARM.add(key)
    return kind.trial(params, int(index), int(seed))


def init_worker() -> None:
    """A local pool worker's start: ignore Ctrl-C (the parent stops the study and keeps
    what is done) and die with the parent (rabbit._signals.die_with_parent). What every
    trial needs is loaded by the first trial (run_trial), so an
    error there comes back as that trial's exception."""
    import signal

    from .._signals import die_with_parent

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent()


def trial_scenario(p, kind: str, **plant):
    """The scenario of a study's trials before their random part: p.scenario on p's gait,
    model and knobs, a constant steps demand at p.speed, no disturbance, and its plant with p's
    torque_limit and friction and the kind's `plant` fields (rabbit.scenario.Plant)."""
    from dataclasses import replace

    from ..scenario import Demand, load_scenario

    sc = load_scenario(p.scenario)
    return replace(
        sc,
        name=f"{sc.name}/{kind}",
        gait=p.gait,
        model=p.model,
        knobs=tuple(p.knobs),
        demand=Demand(kind="steps", initial=float(p.speed)),
        plant=replace(sc.plant, torque_limit=p.torque_limit, friction=p.friction, **plant),
        disturbance=None,
    )


def error_row(row: dict, columns: tuple[str, ...], error: Exception, **fixed) -> dict:
    """The row of a trial whose run the C core refused or failed (WalkError: recorded, not
    fatal), in `columns` order: the trial's own `row`, survived 0, fall_cause "error",
    fall_step -1, steps_completed 0, the kind's `fixed` values, nan in every other column and
    the error as fall_detail."""
    known = {
        **row,
        "survived": 0,
        "fall_cause": "error",
        "fall_step": -1,
        "steps_completed": 0,
        **fixed,
        "fall_detail": str(error),
    }
    return {c: known.get(c, math.nan) for c in columns}
