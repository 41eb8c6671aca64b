"""The C structs as numpy dtypes, from the field tables the C core describes itself
(`rabbit_walk_fields`: name, offset, length and type of each field), and the growing row
buffers the C core writes into."""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

from ._abi import WalkError

CONFIG, SAMPLE, STEP_RECORD, SCENARIO = 0, 1, 2, 3
"""The struct tables of rabbit_walk_fields: rabbit_walk_config, _sample, _step, _scenario."""

DOUBLE, INT = 0, 1
"""Element types of rabbit_walk_fields (rabbit_walk_type)."""

_FORMATS = {DOUBLE: np.dtype(np.float64), INT: np.dtype(np.intc)}


@dataclass(frozen=True)
class Field:
    """One field of a C struct: offset [bytes], length (elements), element type."""

    offset: int
    length: int
    type: int

    @property
    def dtype(self) -> np.dtype:
        return _FORMATS[self.type]

    @property
    def end(self) -> int:
        return self.offset + self.length * self.dtype.itemsize


@dataclass(frozen=True)
class Layout:
    """Field name -> Field, and the struct's size in bytes."""

    fields: dict[str, Field]
    size: int

    def dtype(self) -> np.dtype:
        names = list(self.fields)
        return np.dtype(
            {
                "names": names,
                "formats": [
                    f.dtype if f.length == 1 else (f.dtype, (f.length,))
                    for f in (self.fields[n] for n in names)
                ],
                "offsets": [self.fields[n].offset for n in names],
                "itemsize": self.size,
            }
        )


def read_layout(lib: ctypes.CDLL, which: int) -> Layout:
    """The layout of struct table `which`; WalkError unless its fields cover the struct (in
    order, apart from alignment padding) without overlapping."""
    name = ctypes.c_char_p()
    off, length, kind = ctypes.c_long(), ctypes.c_long(), ctypes.c_int()
    refs = (ctypes.byref(name), ctypes.byref(off), ctypes.byref(length), ctypes.byref(kind))
    n = lib.rabbit_walk_fields(which, -1, *refs)
    fields = {}
    for i in range(n):
        lib.rabbit_walk_fields(which, i, *refs)
        if kind.value not in _FORMATS:
            raise WalkError(f"the C core's field table {which}: unknown type {kind.value}")
        fields[name.value.decode()] = Field(int(off.value), int(length.value), int(kind.value))
    size = int(lib.rabbit_walk_struct_size(which))
    spans = sorted((f.offset, f.end, f.dtype.itemsize) for f in fields.values())
    gaps = [b[0] - a[1] for a, b in zip(spans, spans[1:])] + [size - spans[-1][1]]
    if spans[0][0] != 0 or any(g < 0 or g >= 8 for g in gaps):
        raise WalkError(f"the C core's field table {which} does not cover its struct")
    return Layout(fields, size)


class Rows:
    """A growing structured array the C core writes into (capacity doubles when needed)."""

    def __init__(self, dtype: np.dtype, capacity: int):
        self._a = np.zeros(max(capacity, 1), dtype=dtype)
        self.n = 0

    def free(self, at_least: int) -> tuple[int, int]:
        """(address, count) of the free rows after the filled ones, at least `at_least`."""
        if len(self._a) - self.n < at_least:
            grown = np.zeros(max(self.n + at_least, 2 * len(self._a)), dtype=self._a.dtype)
            grown[: self.n] = self._a[: self.n]
            self._a = grown
        return self._a.ctypes.data + self.n * self._a.itemsize, len(self._a) - self.n

    def array(self) -> np.ndarray:
        return self._a[: self.n]


def ptr(a: np.ndarray | None) -> int | None:
    """The address of a's data for a C pointer argument (None: NULL)."""
    return None if a is None else a.ctypes.data
