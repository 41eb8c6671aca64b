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
  `MAX_UNLOADED` (28 ms) of ticks in a row with "slip" and "report": a shorter hop lower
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

The loop. The Python loop (rabbit.mujoco.python_loop) is the reference. With touchdown_at =
"tick" the same loop runs in C (`loop="auto"`, the default: rabbit/mujoco/c/rabbit_mj_loop.c,
rabbit.mujoco.cloop, built against the mujoco wheel's libmujoco once and cached), with the
same samples, steps, contact statistics and events bit for bit and no Python between the
controller and mj_step; where it cannot be built (no compiler, no headers in the wheel) the
Python loop runs and the run's notes say why. Contact "slip" counts slips as "report" does
and ends the run as a fall "slip" when the stance foot has slid more than `max_slip`
(0.02 m) from where it settled after the strike: MuJoCo's own friction decides how far it
slides.

The result (`MujocoOutput`, rabbit.mujoco.plant_output) has what `Walker.run` returns
(samples, steps, fall, interrupted) plus the contact events, per-step contact statistics and
timings.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from rabbit_codegen.params import ModelParams

from ..walk import Walker
from . import cloop
from .limits import CONTACT_MODES, MAX_SLIP, NO_TORQUE_LIMIT, SLIP_SPEED, settings
from .mjcf import TIMESTEP, build, require_mujoco
from .plant_output import MujocoOutput
from .python_loop import PythonLoop
from .state import mujoco_state

__all__ = ["SLIP_SPEED", "run_mujoco"]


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
    else the Python loop with a note), "c" (the C loop or an error) or "python" (that
    loop, the reference). See the module docstring for the measurement, the touchdown and
    the checks.
    """
    mujoco = require_mujoco()
    _check_choices(touchdown_at, contact, loop)
    limit = float(torque_limit) if torque_limit else NO_TORQUE_LIMIT
    m, d = build(
        params, friction=friction, torque_limit=limit, timestep=timestep, **(mjcf_options or {})
    )
    st = walker.state()
    x0 = st["x"]
    d.qpos[:], d.qvel[:] = mujoco_state(x0[:5], x0[5:10], params, stance="a")
    d.time = st["t"]
    mujoco.mj_forward(m, d)
    foot_a, h = m.geom("foot_a").id, float(m.opt.timestep)

    def run_settings(dt: float | None) -> dict:
        return settings(m, foot_a, h, dt, friction, torque_limit, contact, max_slip)

    why = None
    if loop != "python" and touchdown_at == "tick":
        lib, why = cloop.library()
        if lib is not None:
            return cloop.run(
                lib, walker, m, d, params, n_steps, friction=friction, contact=contact,
                max_slip=max_slip, on_step=on_step, settings=run_settings,
            )  # fmt: skip
        if loop == "c":
            raise RuntimeError(f"the MuJoCo plant's C loop is not available: {why}")
    python_loop = PythonLoop(
        mujoco, walker, m, d, params, n_steps, friction=friction, contact=contact,
        max_slip=max_slip, touchdown_at=touchdown_at, on_step=on_step, settings=run_settings,
    )  # fmt: skip
    return python_loop.run(why)


def _check_choices(touchdown_at: str, contact: str, loop: str) -> None:
    """run_mujoco's string options, each one of its choices."""
    if touchdown_at not in ("tick", "step"):
        raise ValueError(f"touchdown_at must be 'tick' or 'step', got {touchdown_at!r}")
    if contact not in CONTACT_MODES:
        raise ValueError(f"contact must be one of {', '.join(CONTACT_MODES)}, got {contact!r}")
    if loop not in ("auto", "c", "python"):
        raise ValueError(f"loop must be 'auto', 'c' or 'python', got {loop!r}")
