"""The optional CPython extension for the hot path of Model.forward_dynamics.

`extension()` compiles rabbit/_fastcall.c once per Python, NumPy, compiler and source
(cached like librabbit, in $RABBIT_CACHE_DIR/ext/) and imports it; it returns None, and the
runtime keeps its ctypes path, when there is no compiler, no Python or NumPy headers, the
build fails, or RABBIT_NO_EXTENSION is set. The results are the same either way (the same
generated C does the work); only the call overhead differs.
"""

from __future__ import annotations

import ctypes
import hashlib
import importlib.machinery
import importlib.util
import logging
import os
import sys
import sysconfig
from functools import cache
from pathlib import Path

import numpy as np

from . import _paths
from ._native import compile_into, find_compiler, verify

log = logging.getLogger("rabbit")
SOURCE = Path(__file__).with_name("_fastcall.c")
NAME = "_rabbit_fastcall"


def _flags() -> list[str]:
    flags = ["-O2", "-fPIC", "-shared"]
    if sys.platform == "darwin":
        flags += ["-undefined", "dynamic_lookup"]
    return [*flags, f"-I{sysconfig.get_paths()['include']}", f"-I{np.get_include()}"]


def _build(compiler: str) -> Path | None:
    if not SOURCE.is_file():
        return None
    key = hashlib.sha256(
        "\0".join(
            [compiler, sys.version, np.__version__, " ".join(_flags()), SOURCE.read_text()]
        ).encode()
    ).hexdigest()[:24]
    target = _paths.cache_dir() / "ext" / key / f"{NAME}{sysconfig.get_config_var('EXT_SUFFIX')}"
    problem = verify(target)
    if problem is None:
        return target
    if target.exists():
        log.warning("the cached extension %s %s: rebuilding it", target, problem)
    if not (Path(sysconfig.get_paths()["include"]) / "Python.h").is_file():
        log.debug("fast call extension skipped: no Python.h (install the Python headers)")
        return None
    proc = compile_into(target, [compiler, *_flags()], [str(SOURCE)])
    if proc.returncode != 0:
        log.debug("fast call extension skipped: %s\n%s", " ".join(proc.args), proc.stderr)
        return None
    problem = verify(target)
    if problem is not None:  # rewritten by someone else meanwhile: the ctypes path serves
        log.warning("the cached extension %s %s: not loaded", target, problem)
        return None
    return target


@cache
def extension():
    """The compiled _rabbit_fastcall module, or None (the ctypes path then serves)."""
    if os.environ.get("RABBIT_NO_EXTENSION"):
        return None
    compiler = find_compiler()
    path = _build(compiler) if compiler else None
    if path is None:
        return None
    try:
        loader = importlib.machinery.ExtensionFileLoader(NAME, str(path))
        spec = importlib.util.spec_from_file_location(NAME, path, loader=loader)
        module = importlib.util.module_from_spec(spec)
        loader.exec_module(module)
    except ImportError as exc:
        log.debug("fast call extension skipped: %s", exc)
        return None
    return module


def forward_dynamics_call(fn):
    """Model.forward_dynamics through the extension for `fn` (a NativeFunction), or None.

    The extension takes finite float64 vectors of the ports' lengths (u and tau_dist may be
    None) and returns None for anything else, which goes to `fn`, the checked binding."""
    ext = extension()
    if ext is None:
        return None
    address = ctypes.cast(fn._cfun, ctypes.c_void_p).value
    sizes = tuple(s.size for s in fn.inputs)
    z = fn.sizes
    spec = ext.bind(
        address, sizes, 2, fn.outputs[0].size, z["sz_arg"], z["sz_res"], z["sz_iw"], z["sz_w"]
    )
    call = ext.call
    zeros = [np.zeros(s.size) for s in fn.inputs[2:]]

    def forward_dynamics(q, dq, u=None, tau_dist=None):
        out = call(spec, q, dq, u, tau_dist)
        if out is None:
            return fn(
                q, dq, zeros[0] if u is None else u, zeros[1] if tau_dist is None else tau_dist
            )[0]
        return out

    forward_dynamics.spec = spec  # keeps the binding alive with the function
    return forward_dynamics
