"""The MuJoCo plant's reference loop in Python (`PythonLoop`): the C core's controller at
every control tick, MuJoCo's steps between, the touchdown and the engine's contact checks,
as rabbit.mujoco.plant describes them; rabbit.mujoco.cloop runs the same loop in C."""

from __future__ import annotations

import math
import time
from collections.abc import Callable

import numpy as np

from rabbit_codegen.params import ModelParams

from .._cli import InputError
from ..walk import Fall, Walker
from . import cloop
from .health import BAD_WARNINGS, CapturedWarnings, diverged
from .limits import (
    CONE_TOLERANCE,
    LIFT_HEIGHT,
    LIFTOFF_GRACE,
    MAX_UNLOADED,
    SLIP_SPEED,
    STRIKE_WINDOW,
)
from .mjcf import ACTUATOR_GEARS
from .plant_output import MujocoOutput, StepStats, finish, strike_steps
from .state import ctrl_from_u, floor_contact, rabbit_state, world_feet

OTHER_FOOT = {"a": "b", "b": "a"}


class PythonLoop:
    """One run of the Python loop on a built and started MuJoCo model (m, d)."""

    def __init__(
        self,
        mujoco,
        walker: Walker,
        m,
        d,
        params: ModelParams,
        n_steps: int,
        *,
        friction: float,
        contact: str,
        max_slip: float,
        touchdown_at: str,
        on_step: Callable[[np.ndarray], None] | None,
        settings: Callable[[float | None], dict],
    ):
        self.mujoco, self.walker, self.m, self.d, self.params = mujoco, walker, m, d, params
        self.n_steps, self.on_step, self.settings = n_steps, on_step, settings
        self.friction, self.contact, self.max_slip = friction, contact, max_slip
        self.touchdown_at = touchdown_at
        self.touch = {s: int(m.sensor(f"foot_{s}_touch").adr[0]) for s in ("a", "b")}
        self.geom = {"a": m.geom("foot_a").id, "b": m.geom("foot_b").id}
        self.floor = m.geom("floor").id
        self.gears = np.asarray(ACTUATOR_GEARS, float)
        self.dofs = np.array([m.jnt_dofadr[m.actuator_trnid[i, 0]] for i in range(m.nu)])
        self.points = [m.body(n).id for n in ("femur_a", "torso", "femur_b")]  # knees, hip
        self.h = float(m.opt.timestep)
        self.dt: float | None = None  # the walker's control period, seen at the first tick
        self.sub = 0  # MuJoCo steps per control tick
        st = walker.state()
        self.t0 = self.t = float(st["t"])
        self.t_step_start = float(st["t_step_start"])
        self.step_index = int(st["step"])
        self.stance = "a"
        self.stats = StepStats(self.step_index)
        self.stats_all: list[dict] = []
        self.events: list[dict] = []
        self.fall: Fall | None = None
        self.foot_hold: float | None = None  # stance foot x at the end of the strike window
        self.pending = None  # a touchdown not yet told to the walker: (t_impact, x_pre, new, v)
        self.stance_load = 0.0  # the largest stance-foot force over the last tick
        self.unloaded = 0  # settled ticks in a row without stance load
        self.mj_steps = 0
        self.force = np.zeros(6)
        self.prev_qpos, self.prev_qvel = d.qpos.copy(), d.qvel.copy()

    def run(self, why: str | None) -> MujocoOutput:
        """Walk to n_steps touchdowns, a fall or Ctrl-C; why: why the C loop did not run."""
        interrupted = False
        wall0 = time.perf_counter()
        mj_warnings = CapturedWarnings(self.mujoco)
        self.bad_kinds = [int(getattr(self.mujoco.mjtWarning, f"mjWARN_{n}")) for n in BAD_WARNINGS]
        try:
            while not self._control_tick():
                pass
        except KeyboardInterrupt:
            interrupted = True
        finally:
            mj_warnings.restore()
        for text, count in mj_warnings.seen.items():  # into the run's notes (plant_output)
            self._event("mujoco_warning", f"{text} ({count}x)" if count > 1 else text, self.t)
        note = None if why is None else f"the Python loop ran: the C loop is not available ({why})"
        wall = time.perf_counter() - wall0
        return finish(
            self.walker, self.d, self.t0, self.fall, interrupted, self.events, self.stats_all,
            wall, self.mj_steps, self.settings(self.dt), "python", note,
        )  # fmt: skip

    # ------------------------------------------------------------------ one control tick

    def _control_tick(self) -> bool:
        """A pending touchdown told, the controller and the checks at the tick, then the tick's
        MuJoCo steps; True when the run ends (n_steps touchdowns or a fall)."""
        d = self.d
        if self.pending is not None:  # touchdown_at == "tick": the touchdown of the last tick
            self.fall = self._land()
            if self.fall is not None or self._steps_done():
                return True
        unstable = diverged(self.mujoco, d)
        if unstable is not None:  # before the controller reads a reset or NaN state
            self.fall = self._fallen("diverged", unstable, self.t)
            return True
        q, dq = rabbit_state(d.qpos, d.qvel, self.stance)
        out = self.walker.control(np.concatenate([q, dq]))
        if out is None:
            self.fall = self._controller_fall()
            return True
        if self.dt is None:  # the walker's control period: control advanced its time by it
            self._set_control_period(self.walker.state()["t"] - self.t)
        if self.mj_steps > 0:
            self.fall = self._contact_check(self.t)
            if self.fall is not None:
                return True
        closed = self._mujoco_steps(*out)
        if self.fall is not None:
            return True
        self.t = self.t + self.dt
        return closed and self._steps_done()

    def _set_control_period(self, dt: float) -> None:
        sub = int(round(dt / self.h))
        if sub < 1 or abs(sub * self.h - dt) > 1e-9 * dt:
            raise InputError(
                f"the MuJoCo timestep {self.h:g} s does not divide the control period "
                f"{dt:g} s; give a divisor (e.g. 1e-4 or 2.5e-5)"
            )
        self.dt, self.sub = dt, sub

    def _steps_done(self) -> bool:
        """The step records so far to on_step; True at n_steps."""
        records = self.walker.external_output().steps
        if self.on_step is not None:
            self.on_step(records)
        return len(records) >= self.n_steps

    def _mujoco_steps(self, u0, u1, tau) -> bool:
        """The tick's MuJoCo steps, the motors' u ramped from u0 to u1 (held after a
        touchdown told at the step) plus tau as a joint force; True when a step closed."""
        d, sub = self.d, self.sub
        d.qfrc_applied[self.dofs] = self.gears * ctrl_from_u(tau, self.stance)
        self.stance_load = 0.0
        held = None  # u re-initialized at a touchdown within this tick
        closed = False
        old_stance = self.stance
        for i in range(sub):
            if held is None:
                u = u0 + (u1 - u0) * ((i + 0.5) / sub)
                d.ctrl[:] = ctrl_from_u(u, self.stance)
            touched = self._mujoco_step(self.t + i * self.h)
            if self.fall is not None:
                break
            if not touched:
                continue
            if self.touchdown_at == "tick":
                break  # the tick's last steps run on; the controller hears of it at t + dt
            self.fall = self._land()
            if self.fall is not None:
                break
            held = self.walker.state()["x"][10:14].copy()
            d.ctrl[:] = ctrl_from_u(held, self.stance)
            d.qfrc_applied[self.dofs] = self.gears * ctrl_from_u(tau, self.stance)
            closed = True
        if self.pending is not None and self.fall is None:  # touchdown_at == "tick"
            for j in range(i + 1, sub):
                d.ctrl[:] = ctrl_from_u(u0 + (u1 - u0) * ((j + 0.5) / sub), old_stance)
                self.mujoco.mj_step(self.m, d)
                self.mj_steps += 1
        return closed

    def _mujoco_step(self, tk: float) -> bool:
        """One MuJoCo step from the state at time tk; True at a touchdown (then `pending`),
        a fall in `fall` when MuJoCo diverged or the swing foot scuffed."""
        d = self.d
        self.prev_qpos[:] = d.qpos
        self.prev_qvel[:] = d.qvel
        self.mujoco.mj_step(self.m, d)
        self.mj_steps += 1
        if any(d.warning[k].number for k in self.bad_kinds):  # MuJoCo reset its state
            self.fall = self._fallen("diverged", diverged(self.mujoco, d) or "MuJoCo diverged", tk)
            return False
        swing = OTHER_FOOT[self.stance]
        if d.sensordata[self.touch[self.stance]] > self.stance_load:
            self.stance_load = float(d.sensordata[self.touch[self.stance]])
        if d.sensordata[self.touch[swing]] <= 0.0:
            return False
        ps, vs, pw, vw = world_feet(self.prev_qpos, self.prev_qvel, self.stance, self.params)
        if pw[0] - ps[0] <= 0.0:
            if tk - self.t_step_start > LIFTOFF_GRACE:
                self.fall = self._fallen(
                    "scuff",
                    f"the swing foot touched the floor {ps[0] - pw[0]:.4f} m behind the "
                    f"stance foot, {tk - self.t_step_start:.3f} s into the step",
                    tk,
                )
            return False
        # the touchdown: the swing foot ahead of the stance foot met the floor
        qa, dqa = rabbit_state(self.prev_qpos, self.prev_qvel, self.stance)
        z = float(pw[1])  # the foot point's height above the floor (<= 0 here)
        back = min(max(z / vw[1], 0.0), self.h) if vw[1] < 0 else 0.0
        self.pending = (tk - back, np.concatenate([qa - back * dqa, dqa]), swing, vw)
        return True

    # ------------------------------------------------------------------ touchdown and checks

    def _land(self) -> Fall | None:
        """Tell the walker of the pending touchdown (x_post: the state now); flip the stance."""
        t_imp, x_pre, new, v_strike = self.pending
        self.pending = None
        qn, dqn = rabbit_state(self.d.qpos, self.d.qvel, new)
        self.stats_all.append(self.stats.record())
        if not self.walker.touchdown(t_imp, x_pre, np.concatenate([qn, dqn])):
            return self._controller_fall()
        self.stance = new
        self.step_index += 1
        self.t_step_start = t_imp
        self.stats = StepStats(self.step_index)
        vs = world_feet(self.d.qpos, self.d.qvel, self.stance, self.params)[1]
        self.stats.strike_steps = strike_steps(vs, v_strike)
        self.foot_hold = None
        return None

    def _event(self, kind: str, detail: str, t: float) -> None:
        self.events.append({"time": t, "step": self.step_index, "kind": kind, "detail": detail})

    def _fallen(self, cause: str, detail: str, t: float) -> Fall:
        self._event(cause, detail, t)
        return Fall(t, self.step_index, cause, detail)

    def _stance_contact(self) -> tuple[float, float, float]:
        """MuJoCo's contact force on the stance foot in the last step (state.floor_contact)."""
        return floor_contact(self.m, self.d, self.geom[self.stance], self.floor, self.force)

    def _controller_fall(self) -> Fall:
        """The walker's fall, with MuJoCo's stance contact force of the last step."""
        f = self.walker.fall()
        fn, ft, _ = self._stance_contact()
        self._event(
            f.cause,
            f"{f.detail} (controller); MuJoCo's stance contact then: F_n = "
            f"{fn:.1f} N, |F_t| = {ft:.1f} N",
            f.time,
        )
        return f

    def _contact_check(self, t: float) -> Fall | None:
        """The engine's checks on the state at a control tick."""
        d, stats = self.d, self.stats
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            return self._fallen("diverged", "the MuJoCo state is not finite", t)
        ps, vs, _, _ = world_feet(d.qpos, d.qvel, self.stance, self.params)
        low = min(float(d.xpos[b][2]) for b in self.points)
        hip = d.xpos[self.points[1]]
        q3 = math.pi / 2 + float(np.sum(d.qpos[2:5]))  # torso's absolute angle
        head_z = float(hip[2]) + self.params.torso.length * math.sin(q3)
        if min(low, head_z) <= 0.0:
            return self._fallen(
                "hip_low",
                f"the hip, a knee or the head touched the floor (z = {min(low, head_z):.4f} m)",
                t,
            )
        settled = t - self.t_step_start >= STRIKE_WINDOW
        if ps[1] > LIFT_HEIGHT:
            return self._fallen(
                "normal_force",
                f"the stance foot left the floor: {ps[1] * 1e3:.2f} mm above it",
                t,
            )
        fn_total, _, ratio = self._stance_contact()
        stats.cone = max(stats.cone, ratio)
        if not settled:
            self.unloaded = 0
            return None
        stats.min_force = min(stats.min_force, fn_total)
        fall = self._unloaded_check(t)
        if fall is not None:
            return fall
        speed = abs(float(vs[0]))
        stats.max_speed = max(stats.max_speed, speed)
        if self.foot_hold is None:
            self.foot_hold = float(ps[0])
        stats.travel = max(stats.travel, abs(float(ps[0]) - self.foot_hold))
        return self._slip_check(speed, ratio, t)

    def _unloaded_check(self, t: float) -> Fall | None:
        """A settled tick without stance load: with contact "strict" a fall; else a fall once
        the run of such ticks lasts longer than MAX_UNLOADED (a shorter one is a hop)."""
        if self.stance_load != 0.0:
            self.unloaded = 0
            return None
        self.unloaded += 1
        run = self.unloaded * self.dt
        self.stats.unloaded_ticks += 1
        self.stats.unloaded_max = max(self.stats.unloaded_max, run)
        if self.contact == "strict":
            return self._fallen("normal_force", cloop.no_load_text(self.dt, 0.0), t)
        if run > MAX_UNLOADED * (1.0 + 1e-9):
            return self._fallen("normal_force", cloop.no_load_text(run, MAX_UNLOADED), t)
        return None

    def _slip_check(self, speed: float, ratio: float, t: float) -> Fall | None:
        """A sliding stance foot or a contact force outside the cone: a slip, counted (and a
        fall with contact "strict"); with contact "slip", a slide past max_slip is a fall."""
        slip = None
        if speed > SLIP_SPEED:
            slip = f"stance foot sliding at {speed:.4f} m/s > {SLIP_SPEED} m/s"
        elif ratio > self.friction * (1.0 + CONE_TOLERANCE):
            slip = f"MuJoCo stance contact |F_t| / F_n = {ratio:.4f} > mu = {self.friction}"
        if slip is not None:
            self.stats.slip_ticks += 1
            if self.contact == "strict":
                return self._fallen("slip", slip + f" at t = {t:.4f} s", t)
            self._event("slip", slip, t)
        if self.contact == "slip" and self.stats.travel > self.max_slip:
            return self._fallen("slip", cloop.slide_text(self.stats.travel, self.max_slip, t), t)
        return None
