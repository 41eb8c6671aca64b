"""The C core of one loaded librabbit (`Core`, shared by walkers) and its configuration
struct rabbit_walk_config as named fields (`Config`)."""

from __future__ import annotations

import ctypes
from collections.abc import Iterator

import numpy as np

from .. import _paths
from .._library import Library
from .._native import build_library, find_compiler
from ._abi import WalkError, declare
from ._layout import CONFIG, SAMPLE, STEP_RECORD, read_layout


class Core:
    """The C core's entry points in one loaded librabbit (shared by walkers: no state)."""

    _BY_PATH: dict = {}

    def __init__(self, cdll: ctypes.CDLL):
        declare(cdll)
        self.lib = cdll
        self.layouts = tuple(read_layout(cdll, which) for which in (CONFIG, SAMPLE, STEP_RECORD))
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


class Config:
    """A rabbit_walk_config as named fields (a float64 array in C layout)."""

    def __init__(self, core: Core):
        self.core = core
        self.layout = core.layouts[CONFIG]
        self.array = np.zeros(self.layout.size)
        core.lib.rabbit_walk_default_config(self.array.ctypes.data)

    def __setitem__(self, name: str, value) -> None:
        off, n = self._field(name)
        v = np.asarray(value, dtype=float).ravel(order="F")
        if v.size > n:
            raise ValueError(f"config field {name!r} holds {n} values, got {v.size}")
        self.array[off : off + v.size] = v

    def __getitem__(self, name: str):
        off, n = self._field(name)
        return float(self.array[off]) if n == 1 else self.array[off : off + n].copy()

    def _field(self, name: str) -> tuple[int, int]:
        try:
            return self.layout.fields[name]
        except KeyError:
            raise KeyError(
                f"no field {name!r} in rabbit_walk_config; fields: {', '.join(self.layout.fields)}"
            ) from None

    def items(self) -> Iterator[tuple[str, float | np.ndarray]]:
        for name in self.layout.fields:
            yield name, self[name]
