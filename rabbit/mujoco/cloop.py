"""The MuJoCo plant's closed loop in C (rabbit/mujoco/c/rabbit_mj_loop.c, built and bound by
rabbit.mujoco.native): the loop of rabbit.mujoco.plant with touchdown_at = "tick", without
Python between the controller and mj_step.

`run` hands the C driver the walker (its rabbit_walk and the entry points of its library),
the MjModel and MjData that rabbit.mujoco.plant built and started, and the engine's
thresholds (rabbit.mujoco.limits). The driver returns after every touchdown (the progress
callback and the step count are Python's, as in the Python loop), when a buffer is full,
and at a fall; its events carry numbers, and the texts are written here exactly as the
Python loop writes them. The samples, steps, contact statistics, events and fall are the
Python loop's, bit for bit (tests/closed_loop/test_mujoco_cloop.py): both loops do the same
floating-point operations in the same order (rabbit.mujoco.state).
"""

from __future__ import annotations

import ctypes
import time

from .._cli import InputError
from ..walk import Fall
from ..walk._abi import Output
from . import native
from .health import BAD_WARNINGS, CapturedWarnings, diverged
from .limits import (
    CONE_TOLERANCE,
    LIFT_HEIGHT,
    LIFTOFF_GRACE,
    MAX_UNLOADED,
    SLIP_SPEED,
    STRIKE_WINDOW,
)
from .mjcf import ACTUATOR_GEARS, require_mujoco
from .plant_output import finish
from .state import floor_contact

CONTACT_CODES = {"report": 0, "strict": 1, "slip": 2}
EVENTS = 256
"""Events the driver may write between two returns (it returns when fewer than 4 are left)."""


def library():
    """(the C loop's library, None) or (None, why it is not available)."""
    return native.c_loop()


def slide_text(travel: float, max_slip: float, t: float) -> str:
    """The detail of contact "slip"'s fall: the stance foot slid past max_slip."""
    return (
        f"the stance foot slid {travel * 1e3:.2f} mm from where it settled > max_slip = "
        f"{max_slip * 1e3:g} mm at t = {t:.4f} s"
    )


def no_load_text(duration: float, limit: float) -> str:
    """The detail of a fall "normal_force" for a stance foot without load (limit 0: strict)."""
    if limit == 0.0:
        return f"no load on the stance foot for a whole tick ({duration * 1e3:g} ms)"
    return (
        f"no load on the stance foot for {duration * 1e3:g} ms in a row "
        f"(more than {limit * 1e3:g} ms)"
    )


def _config(walker, m, params, friction, contact, max_slip) -> native.Config:
    mujoco = require_mujoco()
    lib = walker.core.lib
    c = native.Config()
    for name in ("control", "touchdown", "get_state"):
        setattr(c, name, ctypes.cast(getattr(lib, f"rabbit_walk_{name}"), ctypes.c_void_p).value)
    c.tibia, c.femur, c.torso = params.tibia.length, params.femur.length, params.torso.length
    c.friction, c.contact, c.max_slip = float(friction), CONTACT_CODES[contact], float(max_slip)
    c.slip_speed, c.strike_window, c.liftoff_grace = SLIP_SPEED, STRIKE_WINDOW, LIFTOFF_GRACE
    c.lift_height, c.cone_tolerance, c.max_unloaded = LIFT_HEIGHT, CONE_TOLERANCE, MAX_UNLOADED
    c.touch[:] = [int(m.sensor(f"foot_{leg}_touch").adr[0]) for leg in "ab"]
    c.geom[:] = [m.geom(f"foot_{leg}").id for leg in "ab"]
    c.floor = m.geom("floor").id
    c.dofs[:] = [int(m.jnt_dofadr[m.actuator_trnid[i, 0]]) for i in range(m.nu)]
    c.gears[:] = [float(g) for g in ACTUATOR_GEARS]
    c.points[:] = [m.body(n).id for n in ("femur_a", "torso", "femur_b")]
    c.bad[:] = [int(getattr(mujoco.mjtWarning, f"mjWARN_{n}")) for n in BAD_WARNINGS]
    return c


def _event_text(e, mujoco, d, friction: float, max_slip: float, fell: bool) -> tuple[str, str]:
    """(kind, detail) of a driver event, as the Python loop writes it."""
    kind, a, b, t = native.EVENT_KINDS[int(e.kind)], e.a, e.b, e.t
    at = f" at t = {t:.4f} s" if fell else ""
    if kind == "slip_speed":
        return "slip", f"stance foot sliding at {a:.4f} m/s > {SLIP_SPEED} m/s{at}"
    if kind == "slip_cone":
        return "slip", f"MuJoCo stance contact |F_t| / F_n = {a:.4f} > mu = {friction}{at}"
    if kind == "slide":
        return "slip", slide_text(a, max_slip, t)
    if kind == "hip_low":
        return "hip_low", f"the hip, a knee or the head touched the floor (z = {a:.4f} m)"
    if kind == "lift":
        return "normal_force", f"the stance foot left the floor: {a * 1e3:.2f} mm above it"
    if kind == "no_load":
        return "normal_force", no_load_text(a, b)
    if kind == "scuff":
        return "scuff", (
            f"the swing foot touched the floor {a:.4f} m behind the stance foot, "
            f"{b:.3f} s into the step"
        )
    if kind == "not_finite":
        return "diverged", "the MuJoCo state is not finite"
    if kind == "diverged":
        return "diverged", diverged(mujoco, d)
    return "diverged", diverged(mujoco, d) or "MuJoCo diverged"


class _Run:
    """One C loop run's buffers and what came back (events, contact statistics, the fall)."""

    def __init__(self, walker, n_steps: int):
        self.w, self.samples, self.steps = walker.external_plant()
        self.state = native.State()
        self.out = Output()
        self.events = (native.Event * EVENTS)()
        self.stats = (native.Stats * (int(n_steps) + 2))()
        self.io = native.Buffers(
            out=ctypes.addressof(self.out),
            events=ctypes.addressof(self.events),
            events_cap=EVENTS,
            stats=ctypes.addressof(self.stats),
            stats_cap=len(self.stats),
        )
        self.event_list: list[dict] = []
        self.stats_list: list[dict] = []

    def call(self, lib, cfg, m, d) -> int:
        out, io = self.out, self.io
        out.samples, out.samples_cap = self.samples.free(4096)
        out.steps, out.steps_cap = self.steps.free(16)
        out.n_samples = out.n_steps = 0
        io.n_events = io.n_stats = 0
        rc = lib.rabbit_mj_run(
            ctypes.addressof(cfg), m._address, d._address, self.w,
            ctypes.addressof(self.state), ctypes.addressof(io),
        )  # fmt: skip
        self.samples.n += out.n_samples
        self.steps.n += out.n_steps
        for k in range(io.n_stats):
            s = self.stats[k]
            self.stats_list.append(_stats_record(s))
        return rc

    def add_events(self, mujoco, d, friction, max_slip, rc) -> Fall | None:
        """The events of the last call as the Python loop's dicts; the fall, if rc is one."""
        n = self.io.n_events
        fall = None
        for k in range(n):
            e = self.events[k]
            last = rc == native.FELL and k == n - 1
            kind, detail = _event_text(e, mujoco, d, friction, max_slip, last)
            self.event_list.append(
                {"time": e.t, "step": int(e.step), "kind": kind, "detail": detail}
            )
            if last:
                fall = Fall(e.t, int(e.step), kind, detail)
        return fall


def _stats_record(s) -> dict:
    return {
        "step": int(s.step),
        "max_stance_speed": s.max_speed,
        "max_stance_travel": s.travel,
        "max_cone_ratio": s.cone,
        "min_stance_force": s.min_force,
        "strike_steps": int(s.strike_steps),
        "slip_ticks": int(s.slip_ticks),
        "unloaded_ticks": int(s.unloaded_ticks),
        "longest_unloaded": s.unloaded_max,
    }


def run(lib, walker, m, d, params, n_steps, *, friction, contact, max_slip, on_step, settings):
    """Walk the C loop to n_steps touchdowns, a fall or Ctrl-C: the MujocoOutput of
    rabbit.mujoco.plant.run_mujoco (m, d: built and started there; settings(dt): the run's
    settings)."""
    mujoco = require_mujoco()
    cfg = _config(walker, m, params, friction, contact, max_slip)
    r = _Run(walker, n_steps)
    t0 = float(walker.state()["t"])
    fall, interrupted = None, False
    wall0 = time.perf_counter()
    mj_warnings = CapturedWarnings(mujoco)
    try:
        while True:
            rc = r.call(lib, cfg, m, d)
            fall = r.add_events(mujoco, d, friction, max_slip, rc)
            if rc == native.FULL:
                continue
            if rc == native.STEP:
                records = walker.external_output().steps
                if on_step is not None:
                    on_step(records)
                if len(records) >= n_steps:
                    break
                continue
            if rc == native.WALKER_FELL:
                fall = _walker_fall(walker, m, d, r, cfg)
            elif rc == native.ERR_TIMESTEP:
                raise InputError(
                    f"the MuJoCo timestep {m.opt.timestep:g} s does not divide the control "
                    f"period {r.state.dt:g} s; give a divisor (e.g. 1e-4 or 2.5e-5)"
                )
            elif rc < 0:
                raise walker.error(rc)
            break
    except KeyboardInterrupt:
        interrupted = True
    finally:
        mj_warnings.restore()
    for text, count in mj_warnings.seen.items():  # into the run's notes (plant_output)
        r.event_list.append(
            {
                "time": r.state.t,
                "step": r.state.step,
                "kind": "mujoco_warning",
                "detail": f"{text} ({count}x)" if count > 1 else text,
            }
        )
    dt = r.state.dt if r.state.sub else None
    wall = time.perf_counter() - wall0
    return finish(
        walker, d, t0, fall, interrupted, r.event_list, r.stats_list, wall,
        int(r.state.mj_steps), settings(dt), "c", None,
    )  # fmt: skip


def _walker_fall(walker, m, d, r: _Run, cfg) -> Fall:
    """The walker's fall, with MuJoCo's stance contact of the last step (plant.controller_fall)."""
    f = walker.fall()
    fn, ft, _ = floor_contact(m, d, cfg.geom[r.state.stance], cfg.floor)
    r.event_list.append(
        {
            "time": f.time,
            "step": r.state.step,
            "kind": f.cause,
            "detail": f"{f.detail} (controller); MuJoCo's stance contact then: F_n = "
            f"{fn:.1f} N, |F_t| = {ft:.1f} N",
        }
    )
    return f
