"""The C core of one loaded librabbit (`Core`, shared by walkers), its configuration struct
rabbit_walk_config (`Config`) and the scenario driver's rabbit_walk_scenario
(`ScenarioDriver`) as named, typed fields."""

from __future__ import annotations

import ctypes
from collections.abc import Iterator

import numpy as np

from .. import _paths
from .._library import Library
from .._native import build_library, find_compiler
from ._abi import WalkError, declare
from ._layout import CONFIG, INT, SAMPLE, SCENARIO, STEP_RECORD, read_layout


class Core:
    """The C core's entry points in one loaded librabbit (shared by walkers: no state)."""

    _BY_PATH: dict = {}

    def __init__(self, cdll: ctypes.CDLL):
        declare(cdll)
        self.lib = cdll
        self.layouts = tuple(
            read_layout(cdll, which) for which in (CONFIG, SAMPLE, STEP_RECORD, SCENARIO)
        )
        self.sample_dtype = self.layouts[SAMPLE].dtype()
        self.step_dtype = self.layouts[STEP_RECORD].dtype()
        self.sizeof = int(cdll.rabbit_walk_sizeof())

    @classmethod
    def of(cls, library: Library) -> Core:
        """The core of a native library (the C closed loop needs a C compiler)."""
        if library.backend != "native":
            raise WalkError(
                "the closed loop runs in the generated C core, which needs a C compiler: "
                "install gcc (or set RABBIT_CC) and run again"
            )
        compiler = find_compiler()
        path = build_library(library.generated_dir, _paths.cache_dir(), compiler, verbose=False)
        core = cls._BY_PATH.get(path)
        if core is None:
            core = cls._BY_PATH[path] = cls(ctypes.CDLL(str(path)))
        return core


class Struct:
    """One C struct of a field table as named, typed fields (a one-record numpy array in C
    layout, filled with the C defaults)."""

    TABLE = CONFIG
    DEFAULTS = "rabbit_walk_default_config"
    WHAT = "rabbit_walk_config"

    def __init__(self, core: Core):
        self.core = core
        self.layout = core.layouts[self.TABLE]
        self.record = np.zeros(1, dtype=self.layout.dtype())
        getattr(core.lib, self.DEFAULTS)(self.record.ctypes.data)

    @property
    def address(self) -> int:
        """The struct's address, for the C functions that take it."""
        return self.record.ctypes.data

    def __setitem__(self, name: str, value) -> None:
        field = self._field(name)
        v = np.asarray(value).ravel(order="F")
        if v.size > field.length:
            n = field.length
            raise ValueError(f"{self.WHAT} field {name!r} holds {n} values, got {v.size}")
        if field.type == INT:
            as_int = np.asarray(v, dtype=float).astype(np.intc)
            if not np.array_equal(as_int, np.asarray(v, dtype=float)):
                raise ValueError(f"{self.WHAT} field {name!r} holds integers, got {value!r}")
            v = as_int
        else:
            v = np.asarray(v, dtype=float)
        if field.length == 1:
            self.record[name] = v[0]
        else:
            self.record[name][0, : v.size] = v

    def __getitem__(self, name: str):
        field = self._field(name)
        value = self.record[name][0]
        if field.length > 1:
            return value.copy()
        return int(value) if field.type == INT else float(value)

    def _field(self, name: str):
        try:
            return self.layout.fields[name]
        except KeyError:
            raise KeyError(
                f"no field {name!r} in {self.WHAT}; fields: {', '.join(self.layout.fields)}"
            ) from None

    def items(self) -> Iterator[tuple[str, int | float | np.ndarray]]:
        for name in self.layout.fields:
            yield name, self[name]

    def tobytes(self) -> bytes:
        return self.record.tobytes()


class ScenarioDriver(Struct):
    """rabbit_walk_scenario: the demand schedule and disturbance pulses the C scenario driver
    (rabbit_walk_scenario_input) feeds a walker through its live inputs every tick."""

    TABLE = SCENARIO
    DEFAULTS = "rabbit_walk_scenario_default"
    WHAT = "rabbit_walk_scenario"

    def check(self) -> None:
        problem = self.core.lib.rabbit_walk_scenario_check(self.address)
        if problem is not None:
            raise WalkError(f"rabbit_walk_scenario: {problem.decode()}")


class Config(Struct):
    """A rabbit_walk_config as named, typed fields, and the scenario driver that feeds the
    walker its demand and disturbance (`driver`; None: the caller sets them, e.g.
    Walker.set_demand between ticks)."""

    def __init__(self, core: Core):
        super().__init__(core)
        self.driver: ScenarioDriver | None = None
