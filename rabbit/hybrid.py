"""The FLBS low level alone, commanded from Python (`HybridSimulator`, for tests and research;
a scenario's run does not pass here): single support, impacts and falls in the C core
(rabbit.walk, an external high level), and the building blocks (u_io, vector field, monitor,
one RK4 span) as single calls of the generated C.

Per control tick of length dt (default 1 ms) one call of the generated
`rabbit_control_m<M>_step` integrates x = (q, dq, u) by fixed-step RK4 (`substeps` substeps,
h = dt / substeps) with the gait beta(t) = beta + dbeta (t - t_tick) moving linearly inside
the tick. Between ticks a hook may change beta, dbeta and the disturbance tau_dist.

Impact: the swing foot crosses y = 0 downward with x > 0. Its time t* is
located in the tick by Brent's method on g(s) = foot_y(x(t_k + s)), each g a call of the
same C step over s (not over dt), to `event_tol` (default 1e-9 s). Then

    (q+, dq+) = R Delta(q-, dq-)   (rabbit_impact_map, legs relabeled)
    u+ = u_io(q+, dq+)  (default: S_L(0+) = 0)   or   u+ = u-  (reinit_u_at_impact=False)

and the rest of the tick is integrated from t*, so samples stay on the grid t0 + k dt.
Re-initializing u is the default: the dynamic controller's u is continuous, but the
constraint needs a jump in torque right after impact; keeping u makes S_L jump (~260-500 on
the paper gait) and leaves a transient that biases the walked speed. On the
shipped paper gait (564 N m right after impact) keeping u even pulls the stance normal force
below zero right after the first impact, which this runtime reports as a fall.

Falls end the run with a `Fall` (time, step, cause): hip below `hip_min`, dtheta/dt <=
`theta_dot_min` (the robot falls back), stance normal force below `normal_force_min`, no
impact within `max_step_time`, the swing foot more than `scuff_depth` below the ground
(it crossed y = 0 behind the stance foot, which is not an impact), or a non-finite state.
`raise_on_fall=True` raises `FallError` instead.

Friction (`HybridOptions.friction` = mu, None: not checked): at every control-rate sample and
at the states just before and after each impact, a stance reaction with F_y > 0 and
|F_x| / F_y > mu leaves the friction cone; so does an impact impulse with P_y <= 0 or
|P_x| / P_y > mu. With contact = "strict" the first violation ends the run as a Fall with
cause "slip" (steps and samples up to it are kept); with contact = "report" the run goes on
and StepRecord.slip_ticks / impact_slip count the violations.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._binding import named
from ._library import Library, load_library
from .sim.options import CONTACT_MODES, N_SUBSTEPS_MAX, PAPER_GAINS, FLBSGains, HybridOptions
from .sim.records import (
    FALL_CAUSES,
    Fall,
    FallError,
    HybridResult,
    HybridState,
    Interrupted,
    StepRecord,
    Trajectory,
    result_of,
)
from .walk import Command, Hook, Tick

__all__ = [
    "CONTACT_MODES",
    "FALL_CAUSES",
    "N_SUBSTEPS_MAX",
    "PAPER_GAINS",
    "Command",
    "FLBSGains",
    "Fall",
    "FallError",
    "Hook",
    "HybridOptions",
    "HybridResult",
    "HybridSimulator",
    "HybridState",
    "Interrupted",
    "StepRecord",
    "Tick",
    "Trajectory",
    "post_impact_orbit_state",
]


@dataclass
class _Monitor:
    foot_p: np.ndarray
    foot_v: np.ndarray
    grf: np.ndarray
    hip: np.ndarray
    y: np.ndarray
    dy: np.ndarray
    S_L: np.ndarray
    V_L: float


def _monitor_of(fn, out: tuple) -> _Monitor:
    """The monitor outputs of a step or monitor call, by port name."""
    names = [f.name for f in dataclasses.fields(_Monitor)]
    values = named(fn, out, *names)
    return _Monitor(*values[:-1], float(values[-1][0]))


class HybridSimulator:
    """The FLBS-controlled hybrid RABBIT for Bezier degree M (generated rabbit_control_m<M>_*)."""

    def __init__(
        self,
        M: int,
        options: HybridOptions | None = None,
        *,
        library: Library | None = None,
        model: str | Path = "rabbit",
        backend: str = "auto",
    ):
        self.M = M
        self.options = options or HybridOptions()
        self.library = library if library is not None else load_library(model, backend)
        pre = f"rabbit_control_m{M}"
        self._step = self.library[f"{pre}_step"]
        self._u_io = self.library[f"{pre}_u_io"]
        self._monitor = self.library[f"{pre}_monitor"]
        self._vf = self.library[f"{pre}_vector_field"]
        self._impact = self.library["rabbit_impact_map"]
        self._gains = self.options.gains.as_vector()
        limit = self.options.torque_limit
        self._limit = None if limit is None or not limit > 0 else float(limit)
        self._opts = np.array([self.options.eps, 0.0 if self._limit is None else self._limit])

    # ------------------------------------------------------------------ building blocks

    def applied_torque(self, u) -> np.ndarray:
        """The joint torque the plant applies for the controller's u: u clipped to
        +-torque_limit (the saturation in the generated vector field), u without a limit."""
        u = np.asarray(u, dtype=float)
        return u.copy() if self._limit is None else np.clip(u, -self._limit, self._limit)

    def u_io(self, q, dq, beta, dbeta=None) -> np.ndarray:
        """Input-output linearizing u (S_L = 0) at (q, dq) [N m]."""
        return self._u_io(q, dq, beta, _or_zeros(dbeta, np.shape(beta)), self._gains)[0]

    def initial_state(self, q, dq, beta, dbeta=None) -> np.ndarray:
        """x0 = (q, dq, u_io(q, dq)): the closed loop starts with S_L = 0."""
        q = np.asarray(q, dtype=float)
        dq = np.asarray(dq, dtype=float)
        return np.concatenate([q, dq, self.u_io(q, dq, beta, dbeta)])

    def vector_field(self, x, beta, dbeta=None, tau_dist=None) -> dict[str, np.ndarray]:
        """dx/dt and diagnostics (y, dy, ddy, S_L, V_L, dV_closed, dV) at x."""
        out = self._vf(
            x,
            beta,
            _or_zeros(dbeta, np.shape(beta)),
            self._gains,
            _or_zeros(tau_dist, (4,)),
            self._opts,
        )
        names = ("dx", "y", "dy", "ddy", "S_L", "V_L", "dV_closed", "dV")
        return dict(zip(names, out, strict=True))

    def monitor(self, x, beta, dbeta=None, tau_dist=None) -> _Monitor:
        """Guard, stance reaction, hip and tracking errors at x."""
        out = self._monitor(
            x,
            beta,
            _or_zeros(dbeta, np.shape(beta)),
            self._gains,
            _or_zeros(tau_dist, (4,)),
            self._opts,
        )
        return _monitor_of(self._monitor, out)

    def integrate(self, x, beta, dbeta, tau_dist, duration: float, substeps: int | None = None):
        """One C call: (x, beta, monitor) at t + duration, RK4 with h = duration / substeps."""
        n = self.options.substeps if substeps is None else substeps
        out = self._step(
            x, beta, dbeta, self._gains, tau_dist, self._opts, duration, n, np.zeros(4)
        )
        x_next, beta_next = named(self._step, out, "x_next", "beta_next")
        return x_next, beta_next, _monitor_of(self._step, out)

    # ------------------------------------------------------------------ the run

    def run(
        self,
        x0=None,
        beta=None,
        dbeta=None,
        *,
        n_steps: int | None = None,
        t_final: float | None = None,
        t0: float = 0.0,
        hook: Hook | None = None,
        tau_dist=None,
        state: HybridState | None = None,
        starts_at_impact: bool = True,
    ) -> HybridResult:
        """Simulate until n_steps impacts, t_final, or a fall (in the C core, rabbit.walk).

        Give x0 (14: q, dq, u; see initial_state) and beta (4 x (M+1)), or the `final` state
        of a previous run. dbeta defaults to zero; tau_dist (4, [N m]) is a disturbance the
        hook may change. The hook, if any, is called before every tick (the slow path: one
        return to Python per tick). starts_at_impact: x0 is a post-impact state, so the
        first step is a whole step (record.complete). With n_steps the run ends at that
        impact (the final state is the post-impact state, t = t_impact, off the tick grid).
        """
        from . import walk_config
        from .walk import Core, Walker

        if n_steps is None and t_final is None:
            raise ValueError("run() needs n_steps or t_final")
        if state is None:
            if x0 is None or beta is None:
                raise ValueError("run() needs x0 and beta, or state")
            beta = np.array(beta, dtype=float).reshape(4, self.M + 1)
            state = HybridState(
                t0,
                np.array(x0, dtype=float),
                beta,
                _or_zeros(dbeta, beta.shape).reshape(beta.shape).copy(),
                0,
                t0,
                starts_at_impact,
            )
        core = Core.of(self.library)
        cfg = walk_config.external(
            core, self.M, self.options, state.beta, 1 if hook is not None else None
        )
        walker = Walker(self.library, cfg, x0=state.x)
        walker.set_state(
            state.t,
            state.x,
            state.beta,
            state.dbeta,
            state.step,
            state.t_step_start,
            state.step_complete,
        )
        walker.command(tau=_or_zeros(tau_dist, (4,)))
        t_end = math.inf if t_final is None else t_final
        out = walker.run(n_steps, t_end, hook=hook if hook is not None else _no_hook)
        result = result_of(out, walker.state(), self.options.record_trajectory)
        if out.interrupted:
            raise Interrupted(result)
        if result.fall is not None and self.options.raise_on_fall:
            raise FallError(result.fall)
        return result


def _no_hook(tick, cmd) -> None:
    """The start of a run without a hook: the command stays as it is."""


def _or_zeros(value, shape) -> np.ndarray:
    return np.zeros(shape) if value is None else np.asarray(value, dtype=float)


# ---------------------------------------------------------------------- gait helpers


def post_impact_orbit_state(library: Library, beta) -> tuple[np.ndarray, np.ndarray]:
    """(q+, dq+) at the start of a step on the periodic HZD orbit of an invariant beta.

    q+ = Phi(theta+) = (theta+, beta_0), dq+ = Phi'(theta+) dtheta+, Phi' = (1, M (beta_1 -
    beta_0) / (theta- - theta+)); zeta+ = delta^2 zeta- (rabbit_gait_m<M>_hzd) and
    dtheta+ = sqrt(2 zeta+) / I(theta+), I = 1^T D(q+) Phi'.
    """
    beta = np.asarray(beta, dtype=float)
    M = beta.shape[1] - 1
    theta_plus, theta_minus = beta[3, M], beta[3, 0]
    q = np.concatenate([[theta_plus], beta[:, 0]])
    dphi = np.concatenate([[1.0], M * (beta[:, 1] - beta[:, 0]) / (theta_minus - theta_plus)])
    hzd = library[f"rabbit_gait_m{M}_hzd"](beta)
    fn = library[f"rabbit_gait_m{M}_hzd"]
    delta2, zeta_minus = (float(v[0]) for v in named(fn, hzd, "delta2", "zeta_minus"))
    D = np.asarray(library["rabbit_mass_matrix"](q)[0], dtype=float)
    inertia = math.fsum((D * dphi[None, :]).ravel())  # exactly rounded: no BLAS kernel
    theta_dot = math.sqrt(2.0 * delta2 * zeta_minus) / inertia
    return q, dphi * theta_dot
