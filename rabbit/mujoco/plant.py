"""The MuJoCo plant engine: the C core's controller walking the MuJoCo model of the robot.

`run_mujoco(walker, params, n_steps, friction=..., torque_limit=...)` builds the MJCF of a
model file (rabbit.mujoco.mjcf: floating base rooted at foot a, point feet on a near-rigid contact,
motors clamped at the torque limit), starts it at the walker's start state and walks it:

* **Control.** Every control tick (dt = 1 ms, the walker's) the measured (q, dq) is read off
  MuJoCo's joint state with `rabbit.mujoco.state.rabbit_state` (absolute link angles in the
  current stance leg's coordinates) and handed to `Walker.control`, which runs the fall
  checks on it, the critic and the high level, and returns (u_now, u_next, tau_dist). Over
  the tick's 10 MuJoCo steps (0.1 ms) the motors get u ramped linearly from u_now to
  u_next, each step the value at its midpoint (`ctrl_from_u` relabels the legs; MuJoCo
  clamps ctrl to +-torque_limit), and tau_dist is added as a joint force (qfrc_applied,
  not clamped, as the rigid plant adds it after the saturation). The controller
  integrates its own u (the FLBS is a dynamic controller): u_next comes from the C core's
  model along the closed loop from the measured state, never from MuJoCo.
* **Touchdown.** After each MuJoCo step the swing foot's touch sensor is read. MuJoCo
  computes a step's contact forces and sensors at the state the step starts from, so a
  positive swing-foot force after the step from state x_k means the foot was in contact
  at x_k (its contact margin makes that exactly "the foot point at or below the floor",
  rabbit's y <= 0) and the strike impulse acted during the step. With the swing foot
  ahead of the stance foot this is the touchdown: t_impact is the time the foot point
  crossed the floor (back-extrapolated from x_k with the foot's velocity, at most one step
  back) and x_pre is x_k moved back to t_impact (q - s dq, dq), in the old stance's
  coordinates. The strike is over within that one step (rabbit.mujoco.mjcf's contact,
  tests/toolchain/test_mujoco.py). `touchdown_at="tick"` (the default) tells the walker at the next
  control tick, as a 1 kHz controller on a robot with foot switches would learn of it:
  the tick's remaining MuJoCo steps run on with the motors' commands as they were, then
  `Walker.touchdown(t_impact, x_pre, x_post)` gets x_post = the state measured at the tick
  in the new stance's coordinates (the contact long resolved), the stance label flips,
  and `Walker.control` runs on the same x_post. `touchdown_at="step"` tells it right
  after the strike step (x_post = the state after it) and holds the walker's
  re-initialized u for the rest of the tick; it leaves larger post-impact transients
  (the re-initialized u carries the high-gain correction of the measured velocity error,
  held open loop for up to 1 ms) and walks less far on paper-step. Nothing is reset:
  MuJoCo's state after the touchdown is the one its contact produced.
* **Contact checks** at every control tick, after the controller's own: the stance foot
  must hold (speed <= `SLIP_SPEED` outside the first `STRIKE_WINDOW` of a step, and every
  stance contact force inside the friction cone mu as MuJoCo reports it, mj_contactForce);
  a violation is a slip: with contact = "strict" a fall with cause "slip", with "report"
  it is counted (`contact[i]["slip_ticks"]` and the events list; the walker's own step
  records keep the controller's model-predicted count, and steps.csv takes MuJoCo's:
  min_normal_force and max_friction_ratio of a step are MuJoCo's stance contact after the
  strike window and over the step, slip_ticks its slips). The stance foot must carry
  load: more than `LIFT_HEIGHT` above the floor is a fall "normal_force"; so is no force on
  it during a whole tick outside the strike window with "strict", and during more than
  `MAX_UNLOADED` (10 ms) of ticks in a row with "slip" and "report": a shorter hop lower
  than LIFT_HEIGHT lands again (`contact[i]["unloaded_ticks"]`, `["longest_unloaded"]`
  count such ticks). The swing foot touching the floor
  behind the stance foot (or at it) later than `LIFTOFF_GRACE` after the step start is a
  foot scuff: a fall "scuff" (the rigid engine's scuff is also a fall). The hip, knees or
  head at or below the floor is a fall "hip_low" (the controller's hip_low at 0.45 m comes
  first); a non-finite MuJoCo state, "diverged". The controller checks hip_low,
  theta_dot_reversed, no_impact (no touchdown within 2 s) and its model-predicted normal
  force and friction cone on the measured state. The first cause ends the run, as in the
  rigid engine; the result's `fall` names it.

Accuracy. MuJoCo's implicitfast integrator is first order: in single support the tracking
error ||(y, dy)|| grows to about 0.005 per step at 0.1 ms (0.0001 with RK4, whose soft
strike is unusable), and each impact amplifies what reaches it. paper-step walks its
1.0 m/s steps at 0.1 ms within 0.25 % of the demand; near the top of the reachable range
(1.8 m/s) the post-impact transients drive the controller's predicted stance reaction to
zero within some 10-30 steps (a fall "slip" or "normal_force" at the first tick of a step),
whereas at a 25 us step (`timestep=2.5e-5`, about 1x real time on one core) all 110 steps
walk. The rigid engine's numbers are the reference.

The loop. This module's loop is the reference. With touchdown_at = "tick" the same loop
runs in C (`loop="auto"`, the default: rabbit/mujoco/c/rabbit_mj_loop.c, rabbit.mujoco.cloop,
built against the mujoco wheel's libmujoco once and cached), with the same samples, steps,
contact statistics and events bit for bit and no Python between the controller and
mj_step; where it cannot be built (no compiler, no headers in the wheel) this loop runs and
the run's notes say why. Contact "slip" counts slips as "report" does and ends the run as a
fall "slip" when the stance foot has slid more than `max_slip` (0.02 m) from where it
settled after the strike: MuJoCo's own friction decides how far it slides.

The result (`MujocoOutput`, rabbit.mujoco.plant_output) has what `Walker.run` returns
(samples, steps, fall, interrupted) plus the contact events, per-step contact statistics and
timings.
"""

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
    CONTACT_MODES,
    LIFT_HEIGHT,
    LIFTOFF_GRACE,
    MAX_SLIP,
    MAX_UNLOADED,
    NO_TORQUE_LIMIT,
    SLIP_SPEED,
    STRIKE_WINDOW,
    settings,
)
from .mjcf import ACTUATOR_GEARS, TIMESTEP, build, require_mujoco
from .plant_output import MujocoOutput, StepStats, finish, strike_steps
from .state import ctrl_from_u, floor_contact, mujoco_state, rabbit_state, world_feet


def run_mujoco(
    walker: Walker,
    params: ModelParams,
    n_steps: int,
    *,
    friction: float = 0.7,
    torque_limit: float | None = 150.0,
    contact: str = "slip",
    timestep: float = TIMESTEP,
    on_step: Callable[[np.ndarray], None] | None = None,
    mjcf_options: dict | None = None,
    touchdown_at: str = "tick",
    max_slip: float = MAX_SLIP,
    loop: str = "auto",
) -> MujocoOutput:
    """Walk `walker`'s controller on the MuJoCo model of `params` for n_steps touchdowns.

    friction: the feet's mu; torque_limit [N m]: the motors' limit (None or 0: off);
    contact: "strict" (a slip is a fall), "report" (slips are counted) or "slip" (slips are
    counted, a slide of the stance foot past max_slip [m] is a fall); timestep [s]:
    MuJoCo's step (the walker's dt must be a whole number of them); on_step: called with
    the step records closed so far after each touchdown (progress); mjcf_options: more
    keywords for rabbit.mujoco.mjcf.to_mjcf (contact softness). Ctrl-C returns what was walked,
    `interrupted` set. loop: "auto" (the C loop, rabbit.mujoco.cloop, when it can be built,
    else this Python loop with a note), "c" (the C loop or an error) or "python" (this
    loop, the reference). See the module docstring for the measurement, the touchdown and
    the checks.
    """
    mujoco = require_mujoco()
    if touchdown_at not in ("tick", "step"):
        raise ValueError(f"touchdown_at must be 'tick' or 'step', got {touchdown_at!r}")
    if contact not in CONTACT_MODES:
        raise ValueError(f"contact must be one of {', '.join(CONTACT_MODES)}, got {contact!r}")
    if loop not in ("auto", "c", "python"):
        raise ValueError(f"loop must be 'auto', 'c' or 'python', got {loop!r}")
    limit = float(torque_limit) if torque_limit else NO_TORQUE_LIMIT
    m, d = build(
        params, friction=friction, torque_limit=limit, timestep=timestep, **(mjcf_options or {})
    )
    st = walker.state()
    h = float(m.opt.timestep)
    dt, sub = None, 0
    x0 = st["x"]
    stance = "a"
    d.qpos[:], d.qvel[:] = mujoco_state(x0[:5], x0[5:10], params, stance="a")
    d.time = st["t"]
    mujoco.mj_forward(m, d)

    touch = {"a": int(m.sensor("foot_a_touch").adr[0]), "b": int(m.sensor("foot_b_touch").adr[0])}
    geom = {"a": m.geom("foot_a").id, "b": m.geom("foot_b").id}
    floor = m.geom("floor").id
    gears = np.asarray(ACTUATOR_GEARS, float)
    dofs = np.array([m.jnt_dofadr[m.actuator_trnid[i, 0]] for i in range(m.nu)])
    points = [m.body(n).id for n in ("femur_a", "torso", "femur_b")]  # knee a, hip, knee b
    torso_len = params.torso.length
    other = {"a": "b", "b": "a"}
    strict = contact == "strict"
    why = None
    if loop != "python" and touchdown_at == "tick":
        lib, why = cloop.library()
        if lib is not None:
            return cloop.run(
                lib, walker, m, d, params, n_steps, friction=friction, contact=contact,
                max_slip=max_slip, on_step=on_step, settings=lambda dt: settings(
                    m, geom["a"], h, dt, friction, torque_limit, contact, max_slip
                ),
            )  # fmt: skip
        if loop == "c":
            raise RuntimeError(f"the MuJoCo plant's C loop is not available: {why}")

    events: list[dict] = []
    stats_all: list[dict] = []
    fall: Fall | None = None
    interrupted = False
    t_step_start = float(st["t_step_start"])
    step_index = int(st["step"])
    stats = StepStats(step_index)
    foot_hold = None  # stance foot x at the end of the strike window
    mj_steps = 0
    force = np.zeros(6)

    def event(kind: str, detail: str, t: float) -> None:
        events.append({"time": t, "step": step_index, "kind": kind, "detail": detail})

    def fallen(cause: str, detail: str, t: float) -> Fall:
        event(cause, detail, t)
        return Fall(t, step_index, cause, detail)

    def stance_contact() -> tuple[float, float, float]:
        """MuJoCo's contact force on the stance foot in the last step (state.floor_contact)."""
        return floor_contact(m, d, geom[stance], floor, force)

    def controller_fall() -> Fall:
        """The walker's fall, with MuJoCo's stance contact force of the last step."""
        f = walker.fall()
        fn, ft, _ = stance_contact()
        event(
            f.cause,
            f"{f.detail} (controller); MuJoCo's stance contact then: F_n = "
            f"{fn:.1f} N, |F_t| = {ft:.1f} N",
            f.time,
        )
        return f

    def contact_check(t: float) -> Fall | None:
        """The engine's checks on the state at a control tick."""
        nonlocal foot_hold
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            return fallen("diverged", "the MuJoCo state is not finite", t)
        ps, vs, _, _ = world_feet(d.qpos, d.qvel, stance, params)
        low = min(float(d.xpos[b][2]) for b in points)
        hip = d.xpos[points[1]]
        q3 = math.pi / 2 + float(np.sum(d.qpos[2:5]))  # torso's absolute angle
        head_z = float(hip[2]) + torso_len * math.sin(q3)
        if min(low, head_z) <= 0.0:
            return fallen(
                "hip_low",
                f"the hip, a knee or the head touched the floor (z = {min(low, head_z):.4f} m)",
                t,
            )
        settled = t - t_step_start >= STRIKE_WINDOW
        if ps[1] > LIFT_HEIGHT:
            return fallen(
                "normal_force",
                f"the stance foot left the floor: {ps[1] * 1e3:.2f} mm above it",
                t,
            )
        fn_total, _, ratio = stance_contact()
        stats.cone = max(stats.cone, ratio)
        if not settled:
            unloaded[0] = 0
            return None
        stats.min_force = min(stats.min_force, fn_total)
        if stance_load_seen[0] != 0.0:
            unloaded[0] = 0
        else:
            unloaded[0] += 1
            run = unloaded[0] * dt
            stats.unloaded_ticks += 1
            stats.unloaded_max = max(stats.unloaded_max, run)
            if strict:
                return fallen("normal_force", cloop.no_load_text(dt, 0.0), t)
            if run > MAX_UNLOADED * (1.0 + 1e-9):
                return fallen("normal_force", cloop.no_load_text(run, MAX_UNLOADED), t)
        speed = abs(float(vs[0]))
        stats.max_speed = max(stats.max_speed, speed)
        if foot_hold is None:
            foot_hold = float(ps[0])
        stats.travel = max(stats.travel, abs(float(ps[0]) - foot_hold))
        slip = None
        if speed > SLIP_SPEED:
            slip = f"stance foot sliding at {speed:.4f} m/s > {SLIP_SPEED} m/s"
        elif ratio > friction * (1.0 + CONE_TOLERANCE):
            slip = f"MuJoCo stance contact |F_t| / F_n = {ratio:.4f} > mu = {friction}"
        if slip is not None:
            stats.slip_ticks += 1
            if strict:
                return fallen("slip", slip + f" at t = {t:.4f} s", t)
            event("slip", slip, t)
        if contact == "slip" and stats.travel > max_slip:
            return fallen("slip", cloop.slide_text(stats.travel, max_slip, t), t)
        return None

    pending = None  # a touchdown not yet told to the walker: (t_impact, x_pre, new stance, v)

    def land() -> Fall | None:
        """Tell the walker of the pending touchdown (x_post: the state now); flip the stance."""
        nonlocal pending, stance, step_index, t_step_start, stats, foot_hold
        t_imp, x_pre, new, v_strike = pending
        pending = None
        qn, dqn = rabbit_state(d.qpos, d.qvel, new)
        stats_all.append(stats.record())
        if not walker.touchdown(t_imp, x_pre, np.concatenate([qn, dqn])):
            return controller_fall()
        stance = new
        step_index += 1
        t_step_start = t_imp
        stats = StepStats(step_index)
        stats.strike_steps = strike_steps(world_feet(d.qpos, d.qvel, stance, params)[1], v_strike)
        foot_hold = None
        return None

    stance_load_seen = [0.0]  # the largest stance-foot force over the last tick
    unloaded = [0]  # settled ticks in a row without stance load
    prev_qpos, prev_qvel = d.qpos.copy(), d.qvel.copy()
    wall0 = time.perf_counter()
    t = float(st["t"])
    mj_warnings = CapturedWarnings(mujoco)
    bad_kinds = [int(getattr(mujoco.mjtWarning, f"mjWARN_{n}")) for n in BAD_WARNINGS]
    try:
        while True:
            if pending is not None:  # touchdown_at == "tick": the touchdown of the last tick
                fall = land()
                if fall is not None:
                    break
                records = walker.external_output().steps
                if on_step is not None:
                    on_step(records)
                if len(records) >= n_steps:
                    break
            unstable = diverged(mujoco, d)
            if unstable is not None:  # before the controller reads a reset or NaN state
                fall = fallen("diverged", unstable, t)
                break
            q, dq = rabbit_state(d.qpos, d.qvel, stance)
            out = walker.control(np.concatenate([q, dq]))
            if out is None:
                fall = controller_fall()
                break
            if dt is None:  # the walker's control period: control advanced its time by it
                dt = walker.state()["t"] - t
                sub = int(round(dt / h))
                if sub < 1 or abs(sub * h - dt) > 1e-9 * dt:
                    raise InputError(
                        f"the MuJoCo timestep {h:g} s does not divide the control period "
                        f"{dt:g} s; give a divisor (e.g. 1e-4 or 2.5e-5)"
                    )
            if mj_steps > 0:
                fall = contact_check(t)
                if fall is not None:
                    break
            u0, u1, tau = out
            d.qfrc_applied[dofs] = gears * ctrl_from_u(tau, stance)
            stance_load_seen[0] = 0.0
            held = None  # u re-initialized at a touchdown within this tick
            closed = False
            old_stance = stance
            for i in range(sub):
                if held is None:
                    u = u0 + (u1 - u0) * ((i + 0.5) / sub)
                    d.ctrl[:] = ctrl_from_u(u, stance)
                prev_qpos[:] = d.qpos
                prev_qvel[:] = d.qvel
                mujoco.mj_step(m, d)
                mj_steps += 1
                tk = t + i * h  # the time of the state this step started from
                if any(d.warning[k].number for k in bad_kinds):  # MuJoCo reset its state
                    fall = fallen("diverged", diverged(mujoco, d) or "MuJoCo diverged", tk)
                    break
                swing = other[stance]
                if d.sensordata[touch[stance]] > stance_load_seen[0]:
                    stance_load_seen[0] = float(d.sensordata[touch[stance]])
                if d.sensordata[touch[swing]] <= 0.0:
                    continue
                ps, vs, pw, vw = world_feet(prev_qpos, prev_qvel, stance, params)
                if pw[0] - ps[0] <= 0.0:
                    if tk - t_step_start > LIFTOFF_GRACE:
                        fall = fallen(
                            "scuff",
                            f"the swing foot touched the floor {ps[0] - pw[0]:.4f} m behind the "
                            f"stance foot, {tk - t_step_start:.3f} s into the step",
                            tk,
                        )
                        break
                    continue
                # the touchdown: the swing foot ahead of the stance foot met the floor
                qa, dqa = rabbit_state(prev_qpos, prev_qvel, stance)
                z = float(pw[1])  # the foot point's height above the floor (<= 0 here)
                back = min(max(z / vw[1], 0.0), h) if vw[1] < 0 else 0.0
                pending = (tk - back, np.concatenate([qa - back * dqa, dqa]), swing, vw)
                if touchdown_at == "tick":
                    break  # the tick's last steps run on; the controller hears of it at t + dt
                fall = land()
                if fall is not None:
                    break
                held = walker.state()["x"][10:14].copy()
                d.ctrl[:] = ctrl_from_u(held, stance)
                d.qfrc_applied[dofs] = gears * ctrl_from_u(tau, stance)
                closed = True
            if pending is not None and fall is None:  # touchdown_at == "tick"
                for _ in range(i + 1, sub):
                    d.ctrl[:] = ctrl_from_u(u0 + (u1 - u0) * ((_ + 0.5) / sub), old_stance)
                    mujoco.mj_step(m, d)
                    mj_steps += 1
            if fall is not None:
                break
            t = t + dt
            if closed:
                records = walker.external_output().steps
                if on_step is not None:
                    on_step(records)
                if len(records) >= n_steps:
                    break
    except KeyboardInterrupt:
        interrupted = True
    finally:
        mj_warnings.restore()
    for text, count in mj_warnings.seen.items():  # into the run's notes (plant_output)
        event("mujoco_warning", f"{text} ({count}x)" if count > 1 else text, t)
    note = None if why is None else f"the Python loop ran: the C loop is not available ({why})"
    wall = time.perf_counter() - wall0
    return finish(
        walker, d, st["t"], fall, interrupted, events, stats_all, wall, mj_steps,
        settings(m, geom["a"], h, dt, friction, torque_limit, contact, max_slip), "python", note,
    )  # fmt: skip
