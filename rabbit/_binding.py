"""Call generated functions: ctypes over the compiled library, or CasADi as a fallback.

Both backends take numpy-compatible inputs in the manifest's shapes and return a tuple of
float arrays (vectors flattened, matrices as (rows, cols)).

Thread safety. The C keeps no state; the native backend's input, output and work buffers
are **per thread** (`threading.local`): one `NativeFunction` (and so one `Library`, one
`Model`) can be called from any number of threads at once, and ctypes releases the GIL
during the C call. Batched calls (`BatchedCall`) allocate their pointer arrays per call.

Cost of a call (the native backend). The function pointer has no `argtypes`: the call
passes prebuilt `byref` pointers to the argument arrays, so ctypes converts nothing. Inputs
are copied into the thread's buffers by one-dimensional memoryview assignment, which
accepts only a C-compatible float64 array of exactly the port's length and raises
otherwise; lists, column vectors, other dtypes and wrong sizes take the slow path
(`np.asarray`, the size check and its message). Non-finite inputs are refused with the
port's name (a ValueError).
"""

from __future__ import annotations

import ctypes
import math
import threading
from dataclasses import dataclass

import numpy as np

_ASSIGN_ERRORS = (TypeError, ValueError, NotImplementedError, BufferError)
_SMALL_BLOCK = 64  # inputs up to this many values are checked for NaN/inf in pure Python
_ALL = slice(None)  # mv[_ALL] = a: the slice prebuilt (saves building one per copy)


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


def output_index(fn, name: str) -> int:
    """Index of fn's output `name`: the position the generated header names
    F_RES_<NAME> (both come from the manifest's port list), so callers pick outputs by
    name, not by position."""
    for i, spec in enumerate(fn.outputs):
        if spec.name == name:
            return i
    raise KeyError(f"{fn.name} has no output {name!r}; outputs: {[s.name for s in fn.outputs]}")


def named(fn, result: tuple, *names: str) -> tuple:
    """The outputs `names` of fn's result tuple, by port name."""
    return tuple(result[output_index(fn, n)] for n in names)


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


def _flat_views(block: np.ndarray, specs: list[PortSpec]) -> list[memoryview]:
    """One-dimensional memoryviews of the same slices: `mv[:] = a` checks length and dtype."""
    out, start = [], 0
    for s in specs:
        out.append(memoryview(block[start : start + s.size]))
        start += s.size
    return out


def _all_finite(block: np.ndarray) -> bool:
    if block.size <= _SMALL_BLOCK and math.isfinite(sum(block.tolist())):
        return True  # (a finite sum of finite values; an overflowing sum takes the exact check)
    return bool(np.isfinite(block).all())


def _pointer_array(arrays: list[np.ndarray], size: int) -> ctypes.Array:
    ptrs = (ctypes.c_void_p * max(size, 1))()
    for i, a in enumerate(arrays):
        ptrs[i] = a.ctypes.data
    return ptrs


class _Buffers:
    """One thread's input, output and work buffers for one function, and its call arguments."""

    __slots__ = (
        "in_block",
        "inputs",
        "assign",
        "out_block",
        "outputs",
        "arg",
        "res",
        "iw",
        "w",
        "call_args",
    )

    def __init__(self, fn: NativeFunction):
        self.in_block = np.zeros(max(sum(s.size for s in fn.inputs), 1))
        self.inputs = _views(self.in_block, fn.inputs)
        self.assign = _flat_views(self.in_block, fn.inputs)
        self.out_block = np.zeros(max(sum(s.size for s in fn.outputs), 1))
        self.outputs = _views(self.out_block, fn.outputs)
        self.arg = _pointer_array(self.inputs, fn.sizes["sz_arg"])
        self.res = _pointer_array(self.outputs, fn.sizes["sz_res"])
        self.iw = (ctypes.c_longlong * max(fn.sizes["sz_iw"], 1))()  # casadi_int: long long
        self.w = (ctypes.c_double * max(fn.sizes["sz_w"], 1))()
        byref = ctypes.byref
        self.call_args = (byref(self.arg), byref(self.res), byref(self.iw), byref(self.w), 0)


class NativeFunction:
    """One generated C function, called through ctypes with per-thread preallocated buffers."""

    def __init__(self, lib: ctypes.CDLL, name: str, entry: dict):
        self.name = name
        self.inputs = ports(entry["inputs"])
        self.outputs = ports(entry["outputs"])
        self.sizes = {k: int(entry[k]) for k in ("sz_arg", "sz_res", "sz_iw", "sz_w")}
        self._n_in = len(self.inputs)
        self._cfun = getattr(lib, name)
        self._cfun.restype = ctypes.c_int
        self._cfun.argtypes = None  # the call passes prebuilt byref() pointers and an int
        self._local = threading.local()

    def buffers(self) -> _Buffers:
        """The calling thread's buffers (created on its first call)."""
        try:
            return self._local.buffers
        except AttributeError:
            self._local.buffers = _Buffers(self)
            return self._local.buffers

    # The calling thread's buffers under short names (for instrumentation).
    _in = property(lambda self: self.buffers().inputs)
    _out = property(lambda self: self.buffers().outputs)
    _in_block = property(lambda self: self.buffers().in_block)
    _out_block = property(lambda self: self.buffers().out_block)
    _call_args = property(lambda self: self.buffers().call_args)
    _arg = property(lambda self: self.buffers().arg)
    _res = property(lambda self: self.buffers().res)

    def __call__(self, *args) -> tuple[np.ndarray, ...]:
        try:
            b = self._local.buffers
        except AttributeError:
            b = self.buffers()
        if len(args) != self._n_in:
            raise TypeError(f"{self.name} takes {self._n_in} inputs, got {len(args)}")
        try:
            for mv, value in zip(b.assign, args):
                mv[_ALL] = value
        except _ASSIGN_ERRORS:  # a matrix in its own shape (beta as 4 x (M+1)) is copied as is
            for buf, spec, value in zip(b.inputs, self.inputs, args, strict=True):
                if type(value) is np.ndarray and value.shape == buf.shape:
                    buf[...] = value
                else:
                    buf[...] = _prepare(self.name, spec, value)
        if not _all_finite(b.in_block):
            for spec, value in zip(self.inputs, args, strict=True):
                _prepare(self.name, spec, value)
        status = self._cfun(*b.call_args)
        if status != 0:
            raise RuntimeError(f"{self.name} returned error status {status}")
        return tuple([out.copy() for out in b.outputs])


def forward_dynamics_call(fn: NativeFunction):
    """The fast path of `Model.forward_dynamics`: f(q, dq, u=None, tau_dist=None) -> ddq.

    For rabbit_forward_dynamics (four vector inputs, one vector output). Per call: four
    memoryview copies (which accept only float64 arrays of the exact length), one ctypes
    call on prebuilt pointers (a missing u or tau_dist is a null pointer, which the
    generated code reads as zeros), and one copy out. Anything else (lists, column
    vectors, other dtypes, wrong sizes) is handed to `fn`, the checked binding, which
    converts or raises.

    Non-finite inputs are detected through the result: every input reaches ddq[0] in the
    generated expression (its Jacobian row is structurally dense), and NaN and inf
    propagate through the IEEE arithmetic of the generated C (+, -, *, /, sin, cos, sqrt;
    no comparisons, no -ffast-math), so ddq[0] is not finite whenever an input is not. A
    non-finite ddq[0] sends the call to `fn`, which names the offending input, or returns
    the result when the inputs were finite (tests/unit/test_threads.py checks every entry).

    Buffers are per thread (and per returned function).
    """
    if len(fn.inputs) != 4 or len(fn.outputs) != 1:
        raise ValueError(f"{fn.name}: forward_dynamics_call needs 4 inputs and 1 output")
    if any(s.cols != 1 for s in fn.inputs + fn.outputs):
        raise ValueError(f"{fn.name}: forward_dynamics_call needs vector ports")
    from ._fastcall import forward_dynamics_call as extension_call

    fast = extension_call(fn)
    if fast is not None:
        return fast
    local = threading.local()
    zeros = [np.zeros(s.size) for s in fn.inputs[2:]]
    byref = ctypes.byref
    ALL = _ALL

    def thread_state():
        b = _Buffers(fn)
        ptr = [b.arg[i] for i in range(4)]
        variants, keep = [], [b]
        for with_u in (False, True):
            for with_tau in (False, True):
                arg = (ctypes.c_void_p * len(b.arg))(
                    ptr[0], ptr[1], ptr[2] if with_u else None, ptr[3] if with_tau else None
                )
                keep.append(arg)
                variants.append((byref(arg), byref(b.res), byref(b.iw), byref(b.w), 0))
        out = b.outputs[0]
        state = (*b.assign, out, ctypes.c_double.from_buffer(out), fn._cfun, *variants)
        local.keep, local.state = keep, state
        return state

    def forward_dynamics(q, dq, u=None, tau_dist=None):
        try:
            mq, mdq, mu, mtau, ddq, first, cfun, a00, a01, a10, a11 = local.state
        except AttributeError:
            mq, mdq, mu, mtau, ddq, first, cfun, a00, a01, a10, a11 = thread_state()
        try:
            mq[ALL] = q
            mdq[ALL] = dq
            if u is None:
                if tau_dist is None:
                    status = cfun(*a00)
                else:
                    mtau[ALL] = tau_dist
                    status = cfun(*a01)
            else:
                mu[ALL] = u
                if tau_dist is None:
                    status = cfun(*a10)
                else:
                    mtau[ALL] = tau_dist
                    status = cfun(*a11)
        except _ASSIGN_ERRORS:
            status = -1
        x = first.value
        if status or x - x != 0.0:  # (x - x is NaN for NaN and +-inf)
            return fn(
                q, dq, zeros[0] if u is None else u, zeros[1] if tau_dist is None else tau_dist
            )[0]
        return ddq.copy()

    return forward_dynamics


class PreparedForwardDynamics:
    """The unchecked fast path: write q, dq, u, tau_dist in place, call, read ddq.

    The arrays belong to this object (q, dq: (5,); u, tau_dist: (4,), zero at first) and
    the call copies nothing and checks nothing: no shapes (the arrays are fixed), no NaN
    (a NaN input gives NaN in ddq). `ddq` is overwritten by the next call; copy what you
    keep. One object per thread: it is not shared safely (create one per thread).
    """

    __slots__ = ("q", "dq", "u", "tau_dist", "ddq", "_cfun", "_args", "_buffers", "_name")

    def __init__(self, fn: NativeFunction):
        b = _Buffers(fn)
        self.q, self.dq, self.u, self.tau_dist = b.inputs
        self.ddq = b.outputs[0]
        self._cfun, self._args, self._buffers, self._name = fn._cfun, b.call_args, b, fn.name

    def __call__(self) -> np.ndarray:
        """Evaluate at the current inputs; returns `ddq` (this object's array)."""
        if self._cfun(*self._args):
            raise RuntimeError(f"{self._name} returned an error status")
        return self.ddq


class BatchedCall:
    """A vector function over N states with generated chunk functions.

    `chunks` maps K to the generated function over K states (ports rows x K, column k is
    state k). A call fills `outputs` (C-contiguous float64 (N, rows) arrays) from `inputs`
    (the same, or None for zeros: a null pointer) with the largest chunk while it fits,
    then the smaller ones; the last states (fewer than the smallest chunk) go through the
    smallest chunk on zero-padded copies, so that every row comes from the same kernel.
    Without chunks, `single` is called per state. The pointer and work arrays are
    allocated per call, so concurrent calls share nothing; ctypes releases the GIL during
    every chunk.
    """

    def __init__(self, single: NativeFunction, chunks: dict[int, NativeFunction]):
        for k, f in chunks.items():
            shapes = [(s.rows, s.cols) for s in f.inputs + f.outputs]
            want = [(s.rows, k) for s in single.inputs + single.outputs]
            if shapes != want:
                raise ValueError(f"{f.name} is not {single.name} over {k} states")
        self.single = single
        self.chunks = sorted(chunks.items(), reverse=True) or [(1, single)]
        fns = [single, *chunks.values()]
        self._sizes = {key: max(f.sizes[key] for f in fns) for key in single.sizes}
        self._rows_in = [s.rows for s in single.inputs]
        self._rows_out = [s.rows for s in single.outputs]

    def __call__(self, inputs: list, outputs: list[np.ndarray]) -> None:
        n = outputs[0].shape[0]
        sz = self._sizes
        arg = (ctypes.c_void_p * max(sz["sz_arg"], 1))()
        res = (ctypes.c_void_p * max(sz["sz_res"], 1))()
        iw = (ctypes.c_longlong * max(sz["sz_iw"], 1))()
        w = (ctypes.c_double * max(sz["sz_w"], 1))()
        byref = ctypes.byref
        call_args = (byref(arg), byref(res), byref(iw), byref(w), 0)

        def run(ins, outs, pos, end):
            ports = [
                (arg, i, None if a is None else a.ctypes.data, 8 * r)
                for i, (a, r) in enumerate(zip(ins, self._rows_in, strict=True))
            ] + [
                (res, j, a.ctypes.data, 8 * r)
                for j, (a, r) in enumerate(zip(outs, self._rows_out, strict=True))
            ]
            for k, fn in self.chunks:
                cfun = fn._cfun
                while end - pos >= k:
                    for array, i, base, stride in ports:
                        array[i] = None if base is None else base + pos * stride
                    status = cfun(*call_args)
                    if status != 0:
                        raise RuntimeError(f"{fn.name} returned error status {status}")
                    pos += k
            return pos

        pos = run(inputs, outputs, 0, n)
        if pos < n:  # the last states, zero-padded to the smallest chunk
            k = self.chunks[-1][0]
            ins = [None if a is None else np.zeros((k, a.shape[1])) for a in inputs]
            outs = [np.zeros((k, a.shape[1])) for a in outputs]
            for pad, a in zip(ins, inputs, strict=True):
                if a is not None:
                    pad[: n - pos] = a[pos:]
            run(ins, outs, 0, k)
            for a, pad in zip(outputs, outs, strict=True):
                a[pos:] = pad[: n - pos]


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
