"""The C structs as numpy dtypes, from the field tables the C core describes itself
(`rabbit_walk_fields`), and the growing row buffers the C core writes into."""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

from ._abi import WalkError

CONFIG, SAMPLE, STEP_RECORD = 0, 1, 2
"""The struct tables of rabbit_walk_fields: rabbit_walk_config, _sample, _step."""


@dataclass(frozen=True)
class Layout:
    """Field name -> (offset, length) in doubles, and the struct's size in doubles."""

    fields: dict[str, tuple[int, int]]
    size: int

    def dtype(self) -> np.dtype:
        names = list(self.fields)
        return np.dtype(
            {
                "names": names,
                "formats": [
                    np.float64 if self.fields[n][1] == 1 else (np.float64, (self.fields[n][1],))
                    for n in names
                ],
                "offsets": [8 * self.fields[n][0] for n in names],
                "itemsize": 8 * self.size,
            }
        )


def read_layout(lib: ctypes.CDLL, which: int) -> Layout:
    """The layout of struct table `which`; WalkError unless its fields tile the struct."""
    name = ctypes.c_char_p()
    off, length = ctypes.c_long(), ctypes.c_long()
    refs = (ctypes.byref(name), ctypes.byref(off), ctypes.byref(length))
    n = lib.rabbit_walk_fields(which, -1, *refs)
    fields = {}
    for i in range(n):
        lib.rabbit_walk_fields(which, i, *refs)
        fields[name.value.decode()] = (int(off.value), int(length.value))
    size = int(lib.rabbit_walk_struct_doubles(which))
    covered = sorted((o, o + n) for o, n in fields.values())
    if (
        covered[0][0] != 0
        or covered[-1][1] != size
        or any(a[1] != b[0] for a, b in zip(covered, covered[1:]))
    ):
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
