"""The MuJoCo plant's C loop (rabbit/mujoco/c/rabbit_mj_loop.c): built against MuJoCo's C
library, cached, bound with ctypes.

The `mujoco` wheel ships MuJoCo's shared library and its headers (`include/mujoco/`). The
driver is compiled once with the runtime's flags (rabbit._native.CFLAGS) plus -Wall -Wextra
and -ffp-contract=off (no fused multiply-adds: the same roundings as the Python loop), linked
to the wheel's libmujoco with an rpath to it, and cached like librabbit (a content hash of
the sources, the compiler, the flags and the MuJoCo build; a size/sha256 sidecar checked
before every load). Python's `mujoco` module loads the same libmujoco first, so the driver
steps the very MjModel and MjData the Python side built (their addresses are passed).

`c_loop()` returns the bound library, or None with the reason (no compiler, no headers or
library in the wheel, a failed build): the plant then runs its Python loop and says so in
the run's notes. RABBIT_MUJOCO_LOOP=python forces the Python loop.
"""

from __future__ import annotations

import ctypes
import hashlib
import logging
import os
import sys
from pathlib import Path

from .. import _native, _paths

log = logging.getLogger("rabbit")

SOURCE_DIR = Path(__file__).resolve().parent / "c"
FLAGS = ("-Wall", "-Wextra", "-ffp-contract=off")


class Config(ctypes.Structure):
    """rabbit_mj_config."""

    _fields_ = [
        ("control", ctypes.c_void_p),
        ("touchdown", ctypes.c_void_p),
        ("get_state", ctypes.c_void_p),
        ("tibia", ctypes.c_double),
        ("femur", ctypes.c_double),
        ("torso", ctypes.c_double),
        ("friction", ctypes.c_double),
        ("contact", ctypes.c_int),
        ("max_slip", ctypes.c_double),
        ("slip_speed", ctypes.c_double),
        ("strike_window", ctypes.c_double),
        ("liftoff_grace", ctypes.c_double),
        ("lift_height", ctypes.c_double),
        ("cone_tolerance", ctypes.c_double),
        ("max_unloaded", ctypes.c_double),
        ("touch", ctypes.c_int * 2),
        ("geom", ctypes.c_int * 2),
        ("floor", ctypes.c_int),
        ("dofs", ctypes.c_int * 4),
        ("gears", ctypes.c_double * 4),
        ("points", ctypes.c_int * 3),
        ("bad", ctypes.c_int * 4),
    ]


STATS_FIELDS = (
    "step",
    "max_speed",
    "travel",
    "cone",
    "min_force",
    "strike_steps",
    "slip_ticks",
    "unloaded_ticks",
    "unloaded_max",
)


class Stats(ctypes.Structure):
    """rabbit_mj_stats."""

    _fields_ = [(n, ctypes.c_double) for n in STATS_FIELDS]


class Event(ctypes.Structure):
    """rabbit_mj_event."""

    _fields_ = [(n, ctypes.c_double) for n in ("kind", "step", "t", "a", "b")]


class State(ctypes.Structure):
    """rabbit_mj_state."""

    _fields_ = [
        ("stance", ctypes.c_int),
        ("step", ctypes.c_int),
        ("started", ctypes.c_int),
        ("sub", ctypes.c_int),
        ("t", ctypes.c_double),
        ("dt", ctypes.c_double),
        ("h", ctypes.c_double),
        ("t_step_start", ctypes.c_double),
        ("mj_steps", ctypes.c_long),
        ("pending", ctypes.c_int),
        ("pending_stance", ctypes.c_int),
        ("t_impact", ctypes.c_double),
        ("x_pre", ctypes.c_double * 10),
        ("v_strike", ctypes.c_double * 2),
        ("hold_set", ctypes.c_int),
        ("foot_hold", ctypes.c_double),
        ("load_seen", ctypes.c_double),
        ("unloaded", ctypes.c_int),
        ("stats", Stats),
        ("fn", ctypes.c_double),
        ("ft", ctypes.c_double),
    ]


class Buffers(ctypes.Structure):
    """rabbit_mj_buffers."""

    _fields_ = [
        ("out", ctypes.c_void_p),
        ("events", ctypes.c_void_p),
        ("events_cap", ctypes.c_long),
        ("n_events", ctypes.c_long),
        ("stats", ctypes.c_void_p),
        ("stats_cap", ctypes.c_long),
        ("n_stats", ctypes.c_long),
    ]


STEP, FULL, FELL, WALKER_FELL, ERR_TIMESTEP = 1, 2, 3, 4, -100
EVENT_KINDS = {
    1: "slip_speed",
    2: "slip_cone",
    3: "hip_low",
    4: "lift",
    5: "no_load",
    6: "scuff",
    7: "not_finite",
    8: "diverged",
    9: "diverged_step",
    10: "slide",
}
"""rabbit_mj_loop.h's RABBIT_MJ_EV_* (rabbit.mujoco.cloop turns them into the events' text)."""


def mujoco_files() -> tuple[Path, Path] | str:
    """(include folder, shared library) of the installed mujoco wheel, or why not."""
    try:
        import mujoco
    except ImportError as exc:
        return f"no mujoco package ({exc})"
    root = Path(mujoco.__file__).resolve().parent
    include = root / "include"
    if not (include / "mujoco" / "mujoco.h").is_file():
        return f"the mujoco wheel at {root} has no C headers (include/mujoco/mujoco.h)"
    libs = sorted(root.glob("libmujoco.so*")) + sorted(root.glob("libmujoco*.dylib"))
    libs = [p for p in libs if "filament" not in p.name]
    if not libs:
        return f"the mujoco wheel at {root} has no libmujoco shared library"
    return include, libs[0]


def _sources() -> list[Path]:
    core = _paths.core_dir()
    gen = _paths.generated_dir()
    own = sorted(SOURCE_DIR.glob("rabbit_mj_*.[ch]"))
    return own + sorted(core.glob("rabbit_walk*.h")) + [gen / "rabbit.h"]


def _digest(compiler: str, include: Path, lib: Path) -> str:
    h = hashlib.sha256()
    h.update(" ".join((compiler, *_native.CFLAGS, *FLAGS, str(lib))).encode() + b"\0")
    h.update((include / "mujoco" / "mujoco.h").read_bytes())
    for path in _sources():
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:24]


def build() -> Path | str:
    """The cached driver library (compiled if needed), or why it cannot be built."""
    found = mujoco_files()
    if isinstance(found, str):
        return found
    include, lib = found
    compiler = _native.find_compiler()
    if compiler is None:
        return "no C compiler (install gcc or set RABBIT_CC)"
    suffix = ".dylib" if sys.platform == "darwin" else ".so"
    target = _paths.cache_dir() / "lib" / f"mujoco-{_digest(compiler, include, lib)}"
    target = target / f"librabbit_mujoco{suffix}"
    if _native.verify(target) is None:
        return target
    log.info("compiling the MuJoCo loop (once; cached in %s)", target.parent)
    head = [
        compiler,
        *_native.CFLAGS,
        *FLAGS,
        f"-I{SOURCE_DIR}",
        f"-I{_paths.core_dir()}",
        f"-I{_paths.generated_dir()}",
        f"-I{include}",
    ]
    tail = [str(SOURCE_DIR / "rabbit_mj_loop.c"), str(lib), f"-Wl,-rpath,{lib.parent}", "-lm"]
    proc = _native.compile_into(target, head, tail)
    if proc.returncode != 0:
        text = (proc.stdout + proc.stderr).strip().splitlines()
        return f"compiling {SOURCE_DIR / 'rabbit_mj_loop.c'} failed: {' / '.join(text[:3])}"
    problem = _native.verify(target)
    return target if problem is None else f"the built {target} {problem}"


_LOADED: dict[str, object] = {}


def c_loop():
    """(the bound driver library, None) or (None, why the C loop is not available)."""
    if os.environ.get("RABBIT_MUJOCO_LOOP", "").lower() == "python":
        return None, "RABBIT_MUJOCO_LOOP=python"
    if "lib" in _LOADED:
        return _LOADED["lib"], None
    if "why" in _LOADED:
        return None, _LOADED["why"]
    path = build()
    if isinstance(path, str):
        _LOADED["why"] = path
        return None, path
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as exc:
        _LOADED["why"] = f"cannot load {path} ({exc})"
        return None, _LOADED["why"]
    lib.rabbit_mj_run.restype = ctypes.c_int
    lib.rabbit_mj_run.argtypes = [ctypes.c_void_p] * 6
    lib.rabbit_mj_sizeof.restype = ctypes.c_long
    lib.rabbit_mj_sizeof.argtypes = [ctypes.c_int]
    for i, struct in enumerate((Config, State, Stats, Event, Buffers)):
        if lib.rabbit_mj_sizeof(i) != ctypes.sizeof(struct):
            _LOADED["why"] = f"{path}: struct {struct.__name__} has another layout in C"
            return None, _LOADED["why"]
    _LOADED["lib"] = lib
    return lib, None
