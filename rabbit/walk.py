"""rabbit.walk: the closed loop's C core (generated/rabbit_walk.c) driven from Python.

One `Walker` is one `rabbit_walk` struct of the C core, in memory this object owns (so
walkers in different threads never share a buffer). Python hands it whole spans: a run goes
in C until a step ends, an output buffer fills, the run is done or the robot falls, and the
samples and step records come back in preallocated numpy arrays whose fields the C library
describes itself (`rabbit_walk_fields`), so nothing here retypes the C layouts.

The configuration is the C struct `rabbit_walk_config`, viewed as named fields
(`Walker.config_fields()`); `rabbit.walk_config` fills it from a scenario.

A research hook (`high_level = external`): the C core returns every update period, the
hook gets the `Tick` and sets the `Command` (beta, dbeta, tau_dist) for the next period.
"""

from __future__ import annotations

import ctypes
import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from . import _paths
from ._library import Library
from ._native import build_library, find_compiler

DONE, FULL, STEP, UPDATE, FELL = 0, 1, 2, 3, 4
KNOBS_GAIT, KNOBS_FAMILY = 0, 1
HL_INTERNAL, HL_EXTERNAL = 0, 1
DEMAND_STEPS, DEMAND_SINE = 0, 1

PLANT_FUNCTIONS = (
    "rabbit_forward_dynamics",
    "rabbit_stance_force",
    "rabbit_swing_foot",
    "rabbit_kinematics",
    "rabbit_impact_map",
)
"""The members of rabbit_walk_plant, in order."""

PLANT_PARAM_FUNCTIONS = tuple(n.replace("rabbit_", "rabbit_plant_", 1) for n in PLANT_FUNCTIONS)
"""The parametric plant functions (link parameters as the last input), in the same order."""
N_PLANT_PARAMS = 12
"""rabbit_walk_plant.params: (torso, femur, tibia) x (length, mass, inertia, com)."""

FALL_NAMES = (  # indexed by the C core's RABBIT_WALK_FALL_* (rabbit_walk_fall_name)
    "none",
    "hip_low",
    "theta_dot_reversed",
    "normal_force",
    "no_impact",
    "scuff",
    "diverged",
    "slip",
)


class WalkError(RuntimeError):
    """The C core refused a configuration or a generated function failed."""


class _Output(ctypes.Structure):
    _fields_ = [
        ("samples", ctypes.c_void_p),
        ("samples_cap", ctypes.c_long),
        ("n_samples", ctypes.c_long),
        ("steps", ctypes.c_void_p),
        ("steps_cap", ctypes.c_long),
        ("n_steps", ctypes.c_long),
        ("stop_each_step", ctypes.c_int),
    ]


_P = ctypes.c_void_p
_D = ctypes.c_double


def _signatures(cdll) -> None:
    sig = {
        "rabbit_walk_sizeof": (ctypes.c_size_t, []),
        "rabbit_walk_struct_doubles": (ctypes.c_long, [ctypes.c_int]),
        "rabbit_walk_fields": (
            ctypes.c_int,
            [ctypes.c_int, ctypes.c_int, ctypes.POINTER(ctypes.c_char_p), _P, _P],
        ),
        "rabbit_walk_default_config": (None, [_P]),
        "rabbit_walk_init": (ctypes.c_int, [_P, _P, _P]),
        "rabbit_walk_set_state": (
            ctypes.c_int,
            [_P, _D, _P, _P, _P, ctypes.c_int, _D, ctypes.c_int],
        ),
        "rabbit_walk_run": (ctypes.c_int, [_P, ctypes.c_long, _D, _P]),
        "rabbit_walk_command": (None, [_P, _P, _P, _P]),
        "rabbit_walk_peek": (None, [_P, _P]),
        "rabbit_walk_get_state": (None, [_P, _P, _P, _P, _P, _P, _P, _P, _P, _P]),
        "rabbit_walk_fall": (
            ctypes.c_int,
            [_P, _P, _P, ctypes.POINTER(ctypes.c_char_p)],
        ),
        "rabbit_walk_knobs": (ctypes.c_int, [_P, _P, _P, _P, _P]),
        "rabbit_walk_valid": (ctypes.c_int, [_P, _P]),
        "rabbit_walk_hzd": (ctypes.c_int, [_P, _P, _P, _P]),
        "rabbit_walk_locate_impact": (ctypes.c_int, [_P, _P, _D, _D, _D, _P]),
        "rabbit_walk_strerror": (ctypes.c_char_p, [ctypes.c_int]),
        "rabbit_walk_critic": (None, [_P, _D, _D, _P, _P]),
        "rabbit_walk_calls": (ctypes.c_int, [_P, _P]),
        "rabbit_walk_set_plant": (None, [_P, _P]),
        "rabbit_walk_control": (ctypes.c_int, [_P, _P, _P, _P, _P, _P]),
        "rabbit_walk_touchdown": (ctypes.c_int, [_P, _D, _P, _P, _P]),
        "rabbit_walk_call_name": (ctypes.c_char_p, [ctypes.c_int]),
        "rabbit_walk_follow": (None, [_P, _P, _D, _D, _D]),
    }
    for name, (res, args) in sig.items():
        fn = getattr(cdll, name)
        fn.restype = res
        fn.argtypes = args


@dataclass(frozen=True)
class _Layout:
    """Field name -> (offset, length) in doubles, and the struct's size in doubles."""

    fields: dict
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


class Core:
    """The C core's entry points in one loaded librabbit (shared by walkers: no state)."""

    _BY_PATH: dict = {}

    def __init__(self, cdll):
        _signatures(cdll)
        self.lib = cdll
        self.layouts = tuple(self._layout(which) for which in range(3))
        self.sample_dtype = self.layouts[1].dtype()
        self.step_dtype = self.layouts[2].dtype()
        self.sizeof = int(cdll.rabbit_walk_sizeof())

    def _layout(self, which: int) -> _Layout:
        name = ctypes.c_char_p()
        off, length = ctypes.c_long(), ctypes.c_long()
        n = self.lib.rabbit_walk_fields(
            which, -1, ctypes.byref(name), ctypes.byref(off), ctypes.byref(length)
        )
        fields = {}
        for i in range(n):
            self.lib.rabbit_walk_fields(
                which, i, ctypes.byref(name), ctypes.byref(off), ctypes.byref(length)
            )
            fields[name.value.decode()] = (int(off.value), int(length.value))
        size = int(self.lib.rabbit_walk_struct_doubles(which))
        covered = sorted((o, o + n) for o, n in fields.values())
        if (
            covered[0][0] != 0
            or covered[-1][1] != size
            or any(a[1] != b[0] for a, b in zip(covered, covered[1:]))
        ):
            raise WalkError(f"the C core's field table {which} does not cover its struct")
        return _Layout(fields, size)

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
        self.layout = core.layouts[0]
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

    def items(self):
        for name in self.layout.fields:
            yield name, self[name]


@dataclass(frozen=True)
class Tick:
    """What a research hook sees at an update (read-only; arrays must not be modified)."""

    t: float
    step: int
    t_step_start: float
    x: np.ndarray
    y: np.ndarray
    dy: np.ndarray
    S_L: np.ndarray
    V_L: float
    foot_p: np.ndarray
    foot_v: np.ndarray
    grf: np.ndarray
    impact: bool  # an impact happened during the previous tick


@dataclass
class Command:
    """What a hook may change before the next period: beta, dbeta (4 x (M+1)), tau_dist (4)."""

    beta: np.ndarray
    dbeta: np.ndarray
    tau_dist: np.ndarray


Hook = Callable[[Tick, Command], None]


@dataclass
class WalkFall:
    time: float
    step: int
    cause: str
    detail: str


@dataclass
class WalkOutput:
    """Samples (structured array, Core.sample_dtype) and step records (Core.step_dtype)."""

    samples: np.ndarray
    steps: np.ndarray
    fall: WalkFall | None
    interrupted: bool = False


class Walker:
    """One robot and its controller in the C core."""

    def __init__(self, library: Library, config: Config, x0=None):
        self.core = core = config.core
        self.library = library
        self.M = int(config["M"])
        self.nb = 4 * (self.M + 1)
        self._mem = np.zeros(core.sizeof // 8 + 8)
        self._w = self._mem.ctypes.data
        x = None if x0 is None else np.ascontiguousarray(x0, dtype=float)
        rc = core.lib.rabbit_walk_init(self._w, config.array.ctypes.data, _ptr(x))
        if rc != 0:
            raise WalkError(f"rabbit_walk_init: {self._strerror(rc)}: {self._detail()}")
        self._one = np.zeros(1, dtype=core.sample_dtype)

    def _strerror(self, rc: int) -> str:
        return self.core.lib.rabbit_walk_strerror(rc).decode()

    def _detail(self) -> str:
        detail = ctypes.c_char_p()
        self.core.lib.rabbit_walk_fall(self._w, None, None, ctypes.byref(detail))
        return (detail.value or b"").decode()

    def fall(self) -> WalkFall | None:
        t, step, detail = ctypes.c_double(), ctypes.c_int(), ctypes.c_char_p()
        cause = self.core.lib.rabbit_walk_fall(
            self._w, ctypes.byref(t), ctypes.byref(step), ctypes.byref(detail)
        )
        if cause == 0:
            return None
        return WalkFall(float(t.value), int(step.value), FALL_NAMES[cause], detail.value.decode())

    def set_state(self, t, x, beta, dbeta, step: int, t_step_start: float, complete: bool):
        x = np.ascontiguousarray(x, dtype=float)
        b = np.asfortranarray(beta, dtype=float)
        db = np.asfortranarray(dbeta, dtype=float)
        rc = self.core.lib.rabbit_walk_set_state(
            self._w, t, _ptr(x), _ptr(b), _ptr(db), int(step), float(t_step_start), int(complete)
        )
        if rc != 0:
            raise WalkError(f"rabbit_walk_set_state: {self._strerror(rc)}")

    def state(self) -> dict:
        """t, x, beta, dbeta, tau, step, t_step_start, complete, ticks."""
        t, step, ts, comp, ticks = (
            ctypes.c_double(),
            ctypes.c_int(),
            ctypes.c_double(),
            ctypes.c_int(),
            ctypes.c_long(),
        )
        x, beta, dbeta, tau = np.zeros(14), np.zeros(self.nb), np.zeros(self.nb), np.zeros(4)
        self.core.lib.rabbit_walk_get_state(
            self._w,
            ctypes.byref(t),
            _ptr(x),
            _ptr(beta),
            _ptr(dbeta),
            _ptr(tau),
            ctypes.byref(step),
            ctypes.byref(ts),
            ctypes.byref(comp),
            ctypes.byref(ticks),
        )
        shape = (4, self.M + 1)
        return {
            "t": float(t.value),
            "x": x,
            "beta": beta.reshape(shape, order="F"),
            "dbeta": dbeta.reshape(shape, order="F"),
            "tau": tau,
            "step": int(step.value),
            "t_step_start": float(ts.value),
            "complete": bool(comp.value),
            "ticks": int(ticks.value),
        }

    def peek(self) -> np.void:
        self.core.lib.rabbit_walk_peek(self._w, self._one.ctypes.data)
        return self._one[0].copy()

    def command(self, beta=None, dbeta=None, tau=None) -> None:
        b = None if beta is None else np.asfortranarray(beta, dtype=float)
        db = None if dbeta is None else np.asfortranarray(dbeta, dtype=float)
        t = None if tau is None else np.ascontiguousarray(tau, dtype=float)
        self.core.lib.rabbit_walk_command(self._w, _ptr(b), _ptr(db), _ptr(t))

    def knobs(self, k) -> tuple[np.ndarray, float, np.ndarray]:
        """(beta, F, dF/dk) of the knob map at k."""
        k3 = np.zeros(3)
        k3[: len(k)] = k
        beta, F, dF = np.zeros(self.nb), np.zeros(1), np.zeros(3)
        rc = self.core.lib.rabbit_walk_knobs(self._w, _ptr(k3), _ptr(beta), _ptr(F), _ptr(dF))
        if rc != 0:
            raise WalkError(f"rabbit_walk_knobs: {self._strerror(rc)}")
        return beta.reshape((4, self.M + 1), order="F"), float(F[0]), dF[: len(k)]

    def valid(self, k) -> bool:
        k3 = np.zeros(3)
        k3[: len(k)] = k
        rc = self.core.lib.rabbit_walk_valid(self._w, _ptr(k3))
        if rc < 0:
            raise WalkError(f"rabbit_walk_valid: {self._strerror(rc)}")
        return bool(rc)

    def set_plant(self, plant: Library | None) -> None:
        """Walk a plant with another model's dynamics, contact and impact map (model
        mismatch); None: the controller's own model. The plant's library must come from the
        same codegen (same function signatures and work sizes)."""
        if plant is None:
            self.core.lib.rabbit_walk_set_plant(self._w, None)
            return
        mine, theirs = self.library.manifest, plant.manifest
        if mine["codegen_sha256"] != theirs["codegen_sha256"]:
            raise WalkError(
                f"the plant model '{plant.params.name}' was generated by other codegen sources "
                "than the controller's: regenerate one of them"
            )
        lib = Core.of(plant).lib
        names = PLANT_FUNCTIONS
        for n in names:
            need = {k: theirs["functions"][n][k] for k in ("sz_arg", "sz_res", "sz_w")}
            have = {k: max(f[k] for f in mine["functions"].values()) for k in need}
            if any(need[k] > have[k] for k in need):
                raise WalkError(f"the plant's {n} needs work sizes {need} > {have}")
        self._plant = (ctypes.c_void_p * (len(names) + 1))(  # the last member: params = NULL
            *[ctypes.cast(getattr(lib, n), ctypes.c_void_p).value for n in names], None
        )
        self._plant_lib = lib
        self.core.lib.rabbit_walk_set_plant(self._w, ctypes.addressof(self._plant))

    def set_plant_params(self, params) -> None:
        """Walk the parametric plant of this walker's own library with the 12 link parameters
        `params` ((torso, femur, tibia) x (length, mass, inertia, com), the order of
        codegen.plant_functions.PLANT_PARAM_NAMES; gravity and actuators stay the model
        file's): model mismatch without generating another model. The values are copied
        into memory this walker owns; None: the controller's own model again."""
        if params is None:
            self.set_plant(None)
            return
        values = np.array(params, dtype=float).ravel()
        if values.shape != (N_PLANT_PARAMS,) or not np.all(np.isfinite(values)):
            raise WalkError(f"plant params: {N_PLANT_PARAMS} finite numbers, got {params!r}")
        lib = self.core.lib
        self._plant_params = (ctypes.c_double * N_PLANT_PARAMS)(*values)
        self._plant = (ctypes.c_void_p * (len(PLANT_PARAM_FUNCTIONS) + 1))(
            *[ctypes.cast(getattr(lib, n), ctypes.c_void_p).value for n in PLANT_PARAM_FUNCTIONS],
            ctypes.addressof(self._plant_params),
        )
        self._plant_lib = lib
        lib.rabbit_walk_set_plant(self._w, ctypes.addressof(self._plant))

    def calls(self) -> dict[str, int]:
        """Calls of each generated function since init (the C core counts them)."""
        counts = np.zeros(64, dtype=np.int64)
        n = self.core.lib.rabbit_walk_calls(self._w, counts.ctypes.data)
        names = [self.core.lib.rabbit_walk_call_name(i).decode() for i in range(n)]
        return dict(zip(names, map(int, counts[:n]), strict=True))

    def critic(self, e_psi: float, dt: float) -> tuple[float, np.ndarray]:
        """Advance the critic alone by dt for the error norm e_psi; (psi, alpha)."""
        psi, alpha = np.zeros(1), np.zeros(2)
        self.core.lib.rabbit_walk_critic(self._w, e_psi, dt, _ptr(psi), _ptr(alpha))
        return float(psi[0]), alpha

    def locate_impact(self, x, h: float, g0: float, g1: float) -> float:
        x = np.ascontiguousarray(x, dtype=float)
        s = np.zeros(1)
        rc = self.core.lib.rabbit_walk_locate_impact(self._w, _ptr(x), h, g0, g1, _ptr(s))
        if rc != 0:
            raise WalkError(f"rabbit_walk_locate_impact: {self._strerror(rc)}")
        return float(s[0])

    def run(
        self,
        n_steps: int | None = None,
        t_end: float = math.inf,
        *,
        hook: Hook | None = None,
        on_step: Callable[[np.ndarray], None] | None = None,
        chunk: int = 16384,
    ) -> WalkOutput:
        """Walk until n_steps steps are closed, t_end, or a fall.

        hook: an external high level, called at every UPDATE with (Tick, Command); on_step:
        called with the step records closed so far (for progress). Ctrl-C between two C
        spans (each at most one step) returns what was computed, `interrupted` set.
        """
        core = self.core
        samples, steps = _Rows(core.sample_dtype, chunk), _Rows(core.step_dtype, 64)
        out = _Output()
        out.stop_each_step = 1 if on_step is not None else 0
        n_limit = -1 if n_steps is None else int(n_steps)
        interrupted = False
        cmd = None

        def point() -> None:  # the C core writes straight into the free rows
            out.samples, out.samples_cap = samples.free(chunk)
            out.steps, out.steps_cap = steps.free(16)
            out.n_samples = out.n_steps = 0

        point()
        try:
            while True:
                rc = core.lib.rabbit_walk_run(self._w, n_limit, float(t_end), ctypes.byref(out))
                samples.n += out.n_samples
                steps.n += out.n_steps
                closed = out.n_steps > 0
                point()
                if rc < 0:
                    raise WalkError(f"rabbit_walk_run: {self._strerror(rc)}: {self._detail()}")
                if closed and on_step is not None:
                    on_step(steps.array())
                if rc == UPDATE:
                    if hook is None:
                        raise WalkError("the C core asks for an external high level: give hook")
                    cmd = self._call_hook(hook, cmd)
                elif rc in (DONE, FELL):
                    break
        except KeyboardInterrupt:
            interrupted = True
        return WalkOutput(samples.array(), steps.array(), self.fall(), interrupted)

    # ------------------------------------------------------- an external plant, tick by tick

    def control(self, x_measured) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The controller alone on a plant the caller integrates (rabbit_walk_control): the
        measured (q, dq) at the walker's time t -> (u_now, u_next, tau_dist). Apply u ramped
        from u_now to u_next plus tau_dist over [t, t + dt]; the walker's time advances by
        dt. Samples and closed steps accumulate (`external_output`). Raises WalkError on an
        error; a fall stops the walker (`fall()`), after which control returns None."""
        x = np.ascontiguousarray(x_measured, dtype=float)
        if x.shape != (10,):
            raise ValueError(f"control needs the 10 measured values (q, dq), got {x.shape}")
        u_now, u_next, tau = np.zeros(4), np.zeros(4), np.zeros(4)
        rc = self._external(
            lambda out: self.core.lib.rabbit_walk_control(
                self._w, _ptr(x), _ptr(u_now), _ptr(u_next), _ptr(tau), out
            )
        )
        return None if rc == FELL else (u_now, u_next, tau)

    def touchdown(self, t_impact: float, x_pre, x_post) -> bool:
        """The swing foot touched down at t_impact: x_pre (q, dq) just before in the old
        stance's coordinates, x_post just after in the new stance's. Closes the step;
        False when the walker has fallen."""
        pre = np.ascontiguousarray(x_pre, dtype=float)
        post = np.ascontiguousarray(x_post, dtype=float)
        rc = self._external(
            lambda out: self.core.lib.rabbit_walk_touchdown(
                self._w, float(t_impact), _ptr(pre), _ptr(post), out
            )
        )
        return rc != FELL

    def external_output(self) -> WalkOutput:
        """Samples and step records of the external-plant calls so far."""
        ext = self._ext_buffers()
        return WalkOutput(ext[0].array(), ext[1].array(), self.fall())

    def _ext_buffers(self):
        if not hasattr(self, "_ext"):
            self._ext = (_Rows(self.core.sample_dtype, 4096), _Rows(self.core.step_dtype, 64))
        return self._ext

    def _external(self, fn) -> int:
        samples, steps = self._ext_buffers()
        out = _Output()
        for _ in range(2):
            out.samples, out.samples_cap = samples.free(1024)
            out.steps, out.steps_cap = steps.free(4)
            out.n_samples = out.n_steps = 0
            rc = fn(ctypes.byref(out))
            samples.n += out.n_samples
            steps.n += out.n_steps
            if rc != FULL:
                break
        if rc < 0:
            raise WalkError(f"{self._strerror(rc)}: {self._detail()}")
        return rc

    def _call_hook(self, hook: Hook, cmd: Command | None) -> Command:
        s = self.peek()
        st = self.state()
        tick = Tick(
            float(s["t"]),
            int(s["step"]),
            float(s["t_step_start"]),
            s["x"].copy(),
            s["y"].copy(),
            s["dy"].copy(),
            s["S_L"].copy(),
            float(s["V_L"]),
            s["foot_p"].copy(),
            s["foot_v"].copy(),
            s["grf"].copy(),
            bool(s["impact"]),
        )
        if cmd is None:
            cmd = Command(st["beta"], st["dbeta"], st["tau"])
        else:
            cmd.beta, cmd.dbeta = st["beta"], st["dbeta"]
            cmd.tau_dist = np.asarray(cmd.tau_dist, dtype=float)
        hook(tick, cmd)
        self.command(
            np.asarray(cmd.beta, dtype=float).reshape(4, self.M + 1),
            np.asarray(cmd.dbeta, dtype=float).reshape(4, self.M + 1),
            np.asarray(cmd.tau_dist, dtype=float).reshape(4),
        )
        return cmd


class _Rows:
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


def _ptr(a: np.ndarray | None):
    return None if a is None else a.ctypes.data
