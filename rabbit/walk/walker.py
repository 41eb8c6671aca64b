"""`Walker`: one `rabbit_walk` struct of the C core, in memory this object owns (so walkers in
different threads never share a buffer). A run goes in C until a step ends, an output buffer
fills, the run is done or the robot falls; samples and step records come back in
preallocated numpy arrays of the dtypes the C core describes (`Core.sample_dtype`,
`Core.step_dtype`)."""

from __future__ import annotations

import ctypes
import math
from collections.abc import Callable

import numpy as np

from .._library import Library
from ._abi import (
    DONE,
    FALL_NAMES,
    FELL,
    FULL,
    N_PLANT_PARAMS,
    PLANT_FUNCTIONS,
    PLANT_PARAM_FUNCTIONS,
    PLANT_PARAM_SLIDING_FUNCTIONS,
    PLANT_SLIDING_FUNCTIONS,
    TICK,
    UPDATE,
    Output,
    WalkError,
)
from ._layout import Rows, ptr
from .core import Config, Core, ScenarioDriver
from .data import Command, Fall, Hook, Tick, WalkOutput


def _plant_struct(lib, functions, params, sliding) -> ctypes.Array:
    """A rabbit_walk_plant: the five functions of `lib`, params (an address or None), the four
    contact functions (sliding, in the air)."""
    address = [ctypes.cast(getattr(lib, n), ctypes.c_void_p).value for n in functions]
    slide = [ctypes.cast(getattr(lib, n), ctypes.c_void_p).value for n in sliding]
    return (ctypes.c_void_p * (len(address) + 1 + len(slide)))(*address, params, *slide)


def _copy(driver: ScenarioDriver) -> ScenarioDriver:
    twin = ScenarioDriver(driver.core)
    twin.record[...] = driver.record
    return twin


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
        rc = core.lib.rabbit_walk_init(self._w, config.address, ptr(x))
        if rc != 0:
            raise WalkError(f"rabbit_walk_init: {self._strerror(rc)}: {self._detail()}")
        self._driver = config.driver
        if self._driver is not None:  # the C scenario driver feeds the live inputs every tick
            self._driver.check()
            self._driver = _copy(self._driver)  # owned by this walker, as the C side keeps it
            fn = ctypes.cast(core.lib.rabbit_walk_scenario_input, ctypes.c_void_p)
            core.lib.rabbit_walk_set_input(self._w, fn, self._driver.address)
        self._one = np.zeros(1, dtype=core.sample_dtype)

    def _strerror(self, rc: int) -> str:
        return self.core.lib.rabbit_walk_strerror(rc).decode()

    def _detail(self) -> str:
        detail = ctypes.c_char_p()
        self.core.lib.rabbit_walk_fall(self._w, None, None, ctypes.byref(detail))
        return (detail.value or b"").decode()

    def fall(self) -> Fall | None:
        t, step, detail = ctypes.c_double(), ctypes.c_int(), ctypes.c_char_p()
        cause = self.core.lib.rabbit_walk_fall(
            self._w, ctypes.byref(t), ctypes.byref(step), ctypes.byref(detail)
        )
        if cause == 0:
            return None
        return Fall(float(t.value), int(step.value), FALL_NAMES[cause], detail.value.decode())

    def set_state(self, t, x, beta, dbeta, step: int, t_step_start: float, complete: bool):
        x = np.ascontiguousarray(x, dtype=float)
        b = np.asfortranarray(beta, dtype=float)
        db = np.asfortranarray(dbeta, dtype=float)
        rc = self.core.lib.rabbit_walk_set_state(
            self._w, t, ptr(x), ptr(b), ptr(db), int(step), float(t_step_start), int(complete)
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
            ptr(x),
            ptr(beta),
            ptr(dbeta),
            ptr(tau),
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
        self.core.lib.rabbit_walk_command(self._w, ptr(b), ptr(db), ptr(t))

    def set_demand(self, v: float, dv: float = 0.0) -> None:
        """The live speed demand [m/s] and its rate [m/s^2] from the next tick on
        (rabbit_walk_set_demand; the step's record reports v)."""
        self.core.lib.rabbit_walk_set_demand(self._w, float(v), float(dv))

    def set_disturbance(self, tau=None) -> None:
        """A joint disturbance (4 torques [N m]) from the next tick on; None: none."""
        t = None if tau is None else np.ascontiguousarray(tau, dtype=float).reshape(4)
        self.core.lib.rabbit_walk_set_disturbance(self._w, ptr(t))

    def knobs(self, k) -> tuple[np.ndarray, float, np.ndarray]:
        """(beta, F, dF/dk) of the knob map at k."""
        k3 = np.zeros(3)
        k3[: len(k)] = k
        beta, F, dF = np.zeros(self.nb), np.zeros(1), np.zeros(3)
        rc = self.core.lib.rabbit_walk_knobs(self._w, ptr(k3), ptr(beta), ptr(F), ptr(dF))
        if rc != 0:
            raise WalkError(f"rabbit_walk_knobs: {self._strerror(rc)}")
        return beta.reshape((4, self.M + 1), order="F"), float(F[0]), dF[: len(k)]

    def valid(self, k) -> bool:
        k3 = np.zeros(3)
        k3[: len(k)] = k
        rc = self.core.lib.rabbit_walk_valid(self._w, ptr(k3))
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
        self._plant = _plant_struct(lib, names, None, PLANT_SLIDING_FUNCTIONS)
        self._plant_lib = lib
        self.core.lib.rabbit_walk_set_plant(self._w, ctypes.addressof(self._plant))

    def set_plant_params(self, params) -> None:
        """Walk the parametric plant of this walker's own library with the 12 link parameters
        `params` ((torso, femur, tibia) x (length, mass, inertia, com), the order of
        rabbit_codegen.params.PLANT_PARAM_NAMES; gravity and actuators stay the model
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
        self._plant = _plant_struct(
            lib,
            PLANT_PARAM_FUNCTIONS,
            ctypes.addressof(self._plant_params),
            PLANT_PARAM_SLIDING_FUNCTIONS,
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
        self.core.lib.rabbit_walk_critic(self._w, e_psi, dt, ptr(psi), ptr(alpha))
        return float(psi[0]), alpha

    def locate_impact(self, x, h: float, g0: float, g1: float) -> float:
        x = np.ascontiguousarray(x, dtype=float)
        s = np.zeros(1)
        rc = self.core.lib.rabbit_walk_locate_impact(self._w, ptr(x), h, g0, g1, ptr(s))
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
        on_tick: Callable[[Walker], None] | None = None,
        chunk: int = 16384,
    ) -> WalkOutput:
        """Walk until n_steps steps are closed, t_end, or a fall.

        hook: an external high level, called at every UPDATE with (Tick, Command); on_step:
        called with the step records closed so far (for progress); on_tick: called with this
        walker after every tick, to set live inputs (set_demand, set_disturbance) for the
        next one. Ctrl-C between two C spans (each at most one step) returns what was
        computed, `interrupted` set.
        """
        core = self.core
        samples, steps = Rows(core.sample_dtype, chunk), Rows(core.step_dtype, 64)
        out = Output()
        out.stop_each_step = 1 if on_step is not None else 0
        out.stop_each_tick = 1 if on_tick is not None else 0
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
                elif rc == TICK:
                    on_tick(self)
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
                self._w, ptr(x), ptr(u_now), ptr(u_next), ptr(tau), out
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
                self._w, float(t_impact), ptr(pre), ptr(post), out
            )
        )
        return rc != FELL

    def external_output(self) -> WalkOutput:
        """Samples and step records of the external-plant calls so far."""
        ext = self._ext_buffers()
        return WalkOutput(ext[0].array(), ext[1].array(), self.fall())

    def external_plant(self) -> tuple[int, Rows, Rows]:
        """For a driver in C that calls rabbit_walk_control / _touchdown itself (the MuJoCo
        plant's C loop): this walker's rabbit_walk address and the rows (samples, steps) that
        `external_output` reads; the driver adds what it wrote to their counts."""
        return (self._w, *self._ext_buffers())

    def error(self, rc: int) -> WalkError:
        """The WalkError of the C core's error code rc (< 0), with its explanation."""
        return WalkError(f"{self._strerror(rc)}: {self._detail()}")

    def _ext_buffers(self):
        if not hasattr(self, "_ext"):
            self._ext = (Rows(self.core.sample_dtype, 4096), Rows(self.core.step_dtype, 64))
        return self._ext

    def _external(self, fn) -> int:
        samples, steps = self._ext_buffers()
        out = Output()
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
