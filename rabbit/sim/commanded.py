"""One run of the FLBS low level commanded from Python (tests and research; a scenario's run
does not pass here): the C core (`rabbit.walk.Walker`) with an external high level, from a
given state, until n_steps impacts, t_final or a fall.

Impact: the swing foot crosses y = 0 downward with x > 0. Its time t* is located in the
tick by Brent's method on the swing foot's height, to `event_tol` (default 1e-9 s). Then

    (q+, dq+) = R Delta(q-, dq-)   (rabbit_impact_map, legs relabeled)
    u+ = u_io(q+, dq+)  (default: S_L(0+) = 0)   or   u+ = u-  (reinit_u_at_impact=False)

and the rest of the tick is integrated from t*, so samples stay on the grid t0 + k dt.
Re-initializing u is the default: the dynamic controller's u is continuous, but the
constraint needs a jump in torque right after impact; keeping u makes S_L jump (~260-500 on
the paper gait) and leaves a transient that biases the walked speed. On the shipped paper
gait (564 N m right after impact) keeping u even pulls the stance normal force below zero
right after the first impact, which the core reports as a fall.

Falls end the run with a `Fall` (time, step, cause): hip below `hip_min`, dtheta/dt <=
`theta_dot_min` (the robot falls back), stance normal force below `normal_force_min`, no
impact within `max_step_time`, the swing foot more than `scuff_depth` below the ground (it
crossed y = 0 behind the stance foot, which is not an impact), or a non-finite state.
`raise_on_fall=True` raises `FallError` instead.

Friction (`HybridOptions.friction` = mu, None: not checked): at every control-rate sample and
at the states just before and after each impact, a stance reaction with F_y > 0 and
|F_x| / F_y > mu leaves the friction cone; so does an impact impulse with P_y <= 0 or
|P_x| / P_y > mu. With contact = "strict" the first violation ends the run as a Fall with
cause "slip" (steps and samples up to it are kept); with contact = "report" the run goes on
and the step records' slip_ticks / impact_slip count the violations.
"""

from __future__ import annotations

import math

import numpy as np

from .. import walk_config
from .._library import Library
from ..walk import Core, Hook, Walker
from .low_level import or_zeros
from .options import HybridOptions
from .records import FallError, HybridResult, HybridState, Interrupted, result_of


def start_state(
    x0, beta, dbeta=None, *, t0: float = 0.0, starts_at_impact: bool = True
) -> HybridState:
    """The state a run starts from: x0 (14: q, dq, u; `LowLevel.initial_state`), beta
    (4 x (M+1)) and dbeta (default zero) at t0. starts_at_impact: x0 is a post-impact state,
    so the first step is a whole step (record.complete)."""
    beta = np.array(beta, dtype=float)
    beta = beta.reshape(4, beta.size // 4)
    dbeta = or_zeros(dbeta, beta.shape).reshape(beta.shape).copy()
    return HybridState(t0, np.array(x0, dtype=float), beta, dbeta, 0, t0, starts_at_impact)


def run_commanded(
    library: Library,
    options: HybridOptions,
    state: HybridState,
    *,
    n_steps: int | None = None,
    t_final: float | None = None,
    hook: Hook | None = None,
    tau_dist=None,
) -> HybridResult:
    """Walk from `state` (`start_state`, or the `final` state of a previous run) until n_steps
    impacts, t_final, or a fall, in the C core.

    tau_dist (4, [N m]) is a disturbance the hook may change. The hook, if any, is called
    before every tick (the slow path: one return to Python per tick). With n_steps the run
    ends at that impact (the final state is the post-impact state, t = t_impact, off the
    tick grid).
    """
    if n_steps is None and t_final is None:
        raise ValueError("run_commanded() needs n_steps or t_final")
    M = state.beta.shape[1] - 1
    every = 1 if hook is not None else None
    cfg = walk_config.external(Core.of(library), M, options, state.beta, every)
    walker = Walker(library, cfg, x0=state.x)
    walker.set_state(
        state.t,
        state.x,
        state.beta,
        state.dbeta,
        state.step,
        state.t_step_start,
        state.step_complete,
    )
    walker.command(tau=or_zeros(tau_dist, (4,)))
    t_end = math.inf if t_final is None else t_final
    out = walker.run(n_steps, t_end, hook=hook if hook is not None else _no_hook)
    result = result_of(out, walker.state(), options.record_trajectory)
    if out.interrupted:
        raise Interrupted(result)
    if result.fall is not None and options.raise_on_fall:
        raise FallError(result.fall)
    return result


def _no_hook(tick, cmd) -> None:
    """The start of a run without a hook: the command stays as it is."""
