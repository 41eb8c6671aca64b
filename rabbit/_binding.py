"""Call generated functions: ctypes over the compiled library, or CasADi as a fallback.

Both backends take numpy-compatible inputs in the manifest's shapes and return a tuple of
float arrays (vectors flattened, matrices as (rows, cols)). The native backend keeps
preallocated input, output and work buffers per function, so a call costs a few copies
and one ctypes call. An instance is not meant to be shared between threads; create one
library per thread (the C itself keeps no state).
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PortSpec:
    name: str
    rows: int
    cols: int

    @property
    def size(self) -> int:
        return self.rows * self.cols

    @property
    def shape(self) -> tuple[int, ...]:
        return (self.rows,) if self.cols == 1 else (self.rows, self.cols)


def ports(entries: list[dict]) -> list[PortSpec]:
    return [PortSpec(e["name"], e["rows"], e["cols"]) for e in entries]


def _prepare(fname: str, spec: PortSpec, value) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    if a.size != spec.size:
        raise ValueError(
            f"{fname}: input '{spec.name}' needs {spec.size} values "
            f"(shape {spec.shape}), got shape {a.shape}"
        )
    if not np.isfinite(a).all():
        raise ValueError(f"{fname}: input '{spec.name}' contains NaN or inf: {a.ravel()}")
    return a.reshape(spec.shape, order="F") if a.shape != spec.shape else a


def _views(block: np.ndarray, specs: list[PortSpec]) -> list[np.ndarray]:
    """Consecutive column-major views of one contiguous block, one per port."""
    out, start = [], 0
    for s in specs:
        out.append(block[start : start + s.size].reshape(s.shape, order="F"))
        start += s.size
    return out


class NativeFunction:
    """One generated C function, called through ctypes with preallocated buffers."""

    def __init__(self, lib: ctypes.CDLL, name: str, entry: dict):
        self.name = name
        self.inputs = ports(entry["inputs"])
        self.outputs = ports(entry["outputs"])
        self._cfun = getattr(lib, name)
        self._cfun.restype = ctypes.c_int
        self._cfun.argtypes = [ctypes.c_void_p] * 4 + [ctypes.c_int]
        self._in_block = np.zeros(max(sum(s.size for s in self.inputs), 1))
        self._in = _views(self._in_block, self.inputs)
        self._out_block = np.zeros(max(sum(s.size for s in self.outputs), 1))
        self._out = _views(self._out_block, self.outputs)
        arg = (ctypes.c_void_p * max(entry["sz_arg"], 1))()
        res = (ctypes.c_void_p * max(entry["sz_res"], 1))()
        for i, buf in enumerate(self._in):
            arg[i] = buf.ctypes.data
        for i, buf in enumerate(self._out):
            res[i] = buf.ctypes.data
        self._iw = np.zeros(max(entry["sz_iw"], 1), dtype=np.int64)
        self._w = np.zeros(max(entry["sz_w"], 1))
        self._call_args = (arg, res, self._iw.ctypes.data, self._w.ctypes.data, 0)
        self._arg, self._res = arg, res

    def __call__(self, *args) -> tuple[np.ndarray, ...]:
        if len(args) != len(self.inputs):
            raise TypeError(f"{self.name} takes {len(self.inputs)} inputs, got {len(args)}")
        for buf, spec, value in zip(self._in, self.inputs, args, strict=True):
            a = np.asarray(value, dtype=float)
            if a.shape == buf.shape:
                buf[...] = a
            elif a.size == spec.size:
                buf[...] = a.reshape(spec.shape, order="F")
            else:
                _prepare(self.name, spec, a)
        if not np.isfinite(self._in_block).all():
            for spec, value in zip(self.inputs, args, strict=True):
                _prepare(self.name, spec, value)
        status = self._cfun(*self._call_args)
        if status != 0:
            raise RuntimeError(f"{self.name} returned error status {status}")
        return tuple(out.copy() for out in self._out)


class CasadiFunction:
    """The same function evaluated by CasADi's virtual machine (fallback without a compiler)."""

    def __init__(self, function, entry: dict):
        self.name = function.name()
        self.inputs = ports(entry["inputs"])
        self.outputs = ports(entry["outputs"])
        self._f = function

    def __call__(self, *args) -> tuple[np.ndarray, ...]:
        if len(args) != len(self.inputs):
            raise TypeError(f"{self.name} takes {len(self.inputs)} inputs, got {len(args)}")
        prepared = [
            _prepare(self.name, s, v).reshape((s.rows, s.cols), order="F")
            for s, v in zip(self.inputs, args, strict=True)
        ]
        result = self._f.call(prepared)
        return tuple(
            np.array(r, dtype=float).reshape(s.shape, order="F")
            for r, s in zip(result, self.outputs, strict=True)
        )
