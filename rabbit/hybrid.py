"""Hybrid integrator of the FLBS closed loop: single support in C, impacts and falls in Python.

Per control tick of length dt (default 1 ms) one call of the generated
`rabbit_control_m<M>_step` integrates x = (q, dq, u) by fixed-step RK4 (`substeps` substeps,
h = dt / substeps) with the gait beta(t) = beta + dbeta (t - t_tick) moving linearly inside
the tick. Between ticks a hook may change beta, dbeta and the disturbance tau_dist.

Impact (SPEC section 3): the swing foot crosses y = 0 downward with x > 0. Its time t* is
located in the tick by Brent's method on g(s) = foot_y(x(t_k + s)), each g a call of the
same C step over s (not over dt), to `event_tol` (default 1e-9 s). Then

    (q+, dq+) = R Delta(q-, dq-)   (rabbit_impact_map, legs relabeled)
    u+ = u_io(q+, dq+)  (default: S_L(0+) = 0)   or   u+ = u-  (reinit_u_at_impact=False)

and the rest of the tick is integrated from t*, so samples stay on the grid t0 + k dt.
Re-initializing u is the default: the dynamic controller's u is continuous, but the
constraint needs a jump in torque right after impact; keeping u makes S_L jump (~260-500 on
the paper gait) and leaves a transient that biases the walked speed (SPEC section 9). On the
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

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from scipy.optimize import brentq

from ._library import Library, load_library

N_SUBSTEPS_MAX = 16
"""Most RK4 substeps per call of the generated step (codegen.controller.N_SUBSTEPS_MAX)."""

CONTACT_MODES = ("strict", "report")
"""HybridOptions.contact: a friction-cone violation ends the run, or is only counted."""


@dataclass(frozen=True)
class FLBSGains:
    """Per-channel FLBS gains (SPEC section 6), channel i = output q_(i+2); all > 0.

    lambda1 in z2 = dy + lambda1 y; lambda2 in S_L = lambda2 z2 + dz2/dt + z1; lambda3 and k
    in dS_L/dt = -z2 - lambda3 S_L - k sgn(S_L), so dV_L/dt = -sum(lambda1 z1^2 +
    lambda2 z2^2 + lambda3 S_L^2 + k S_L sgn(S_L)).
    """

    k: tuple[float, float, float, float] = (75.0, 75.0, 75.0, 75.0)
    lambda1: tuple[float, float, float, float] = (90.0, 90.0, 90.0, 150.0)
    lambda2: tuple[float, float, float, float] = (150.0, 150.0, 300.0, 300.0)
    lambda3: tuple[float, float, float, float] = (75.0, 75.0, 75.0, 150.0)

    def as_vector(self) -> np.ndarray:
        """gains[16] = (k, lambda1, lambda2, lambda3), the layout of the generated C."""
        v = np.concatenate([np.asarray(g, dtype=float) for g in self.as_tuple()])
        if v.shape != (16,):
            raise ValueError(f"FLBS gains need 4 values per gain, got {self}")
        return v

    def as_tuple(self) -> tuple:
        return (self.k, self.lambda1, self.lambda2, self.lambda3)

    def scaled(self, factor: float) -> FLBSGains:
        """All gains times factor (e.g. for robustness studies)."""
        return FLBSGains(*(tuple(factor * v for v in g) for g in self.as_tuple()))


PAPER_GAINS = FLBSGains()
"""Paper Table 1."""


@dataclass(frozen=True)
class HybridOptions:
    """Options of the hybrid integrator (SI units).

    dt: control tick [s]; substeps: RK4 substeps per tick (1..16); eps: boundary layer of
    tanh(S_L / eps) (eps <= 0: sign(S_L); default 0.1: sign() chatters in fixed-step RK4);
    reinit_u_at_impact: u+ = u_io(x+) (default) or keep u; event_tol: impact time [s];
    torque_limit [N m]: plant torques saturate at +-torque_limit (None or <= 0: off, as in
    the paper; the controller does not know it); fall thresholds: hip_min [m],
    theta_dot_min [rad/s], normal_force_min [N],
    max_step_time [s], scuff_depth [m] (swing foot below the ground behind the stance foot;
    1 cm: the paper's +100 N m disturbance pushes the foot that just lifted off 1.6 mm into
    the ground on the paper gait, a scrape rather than a fall; see StepRecord.min_foot_y);
    record_trajectory: keep the samples at the control rate;
    friction: Coulomb coefficient mu of the ground (None: the friction cone is not checked);
    contact: "strict" (a cone violation is a Fall with cause "slip") or "report" (counted in
    StepRecord.slip_ticks and StepRecord.impact_slip, the run goes on).
    """

    dt: float = 1e-3
    substeps: int = 1
    eps: float = 0.1
    gains: FLBSGains = PAPER_GAINS
    reinit_u_at_impact: bool = True
    event_tol: float = 1e-9
    hip_min: float = 0.45
    theta_dot_min: float = 0.0
    normal_force_min: float = 0.0
    max_step_time: float = 2.0
    scuff_depth: float = 0.01
    torque_limit: float | None = None
    record_trajectory: bool = True
    raise_on_fall: bool = False
    friction: float | None = None
    contact: str = "strict"

    def __post_init__(self) -> None:
        if not (self.dt > 0 and math.isfinite(self.dt)):
            raise ValueError(f"HybridOptions.dt must be > 0, got {self.dt}")
        if not (1 <= int(self.substeps) <= N_SUBSTEPS_MAX) or int(self.substeps) != self.substeps:
            raise ValueError(
                f"HybridOptions.substeps must be an integer in 1..{N_SUBSTEPS_MAX}, "
                f"got {self.substeps}"
            )
        if not self.event_tol > 0:
            raise ValueError(f"HybridOptions.event_tol must be > 0, got {self.event_tol}")
        if self.friction is not None and not (self.friction > 0 and math.isfinite(self.friction)):
            raise ValueError(f"HybridOptions.friction must be > 0 or None, got {self.friction}")
        if self.contact not in CONTACT_MODES:
            raise ValueError(
                f"HybridOptions.contact must be one of {', '.join(CONTACT_MODES)}, "
                f"got {self.contact!r}"
            )


@dataclass(frozen=True)
class StepRecord:
    """One single-support phase. step_length = swing-foot x at impact; speed = length / time.

    peak_abs_u [N m] (the controller's u), peak_abs_torque [N m] (the torque the plant
    applied: u clipped to +-torque_limit, = peak_abs_u without a limit), min_normal_force [N],
    max_friction_ratio |F_x / F_y| and min_foot_y (lowest swing-foot height [m]: ~0 from the
    end points, < 0 where the foot went into the ground) are taken over the control-rate
    samples of the step and the states just after and before its impacts.
    complete: the step began at an impact (or at a run start declared as one).
    slip_ticks: samples of the step (the same samples) whose stance reaction left the
    friction cone (HybridOptions.friction; 0 when not checked); impact_slip: the impulse of
    the impact ending the step left the cone (P_y <= 0 or |P_x| / P_y > mu). In contact =
    "strict" mode the first violation ends the run: slip_ticks stays 0, and the step whose
    impact slipped is the last record, with impact_slip True.
    """

    index: int
    t_start: float
    t_impact: float
    step_length: float
    step_time: float
    average_speed: float
    peak_abs_u: float
    min_normal_force: float
    max_friction_ratio: float
    min_foot_y: float
    impulse: np.ndarray  # (x, y) [N s] on the new stance foot
    impulse_friction_ratio: float
    liftoff_vy: float  # old stance foot after impact [m/s]; >= 0 to lift off
    complete: bool
    slip_ticks: int = 0
    impact_slip: bool = False
    peak_abs_torque: float = math.nan


@dataclass(frozen=True)
class Fall:
    """Why and when a run stopped early."""

    time: float
    step: int
    cause: str  # one of FALL_CAUSES
    detail: str

    def __str__(self) -> str:
        return f"fall at t = {self.time:.4f} s in step {self.step}: {self.cause} ({self.detail})"


FALL_CAUSES = (
    "hip_low",
    "theta_dot_reversed",
    "normal_force",
    "no_impact",
    "scuff",
    "diverged",
    "slip",
)


class Interrupted(KeyboardInterrupt):
    """Ctrl-C during HybridSimulator.run: `result` is what was computed up to it."""

    def __init__(self, result: HybridResult):
        super().__init__("interrupted")
        self.result = result


class FallError(RuntimeError):
    """Raised instead of returning when HybridOptions.raise_on_fall is set."""

    def __init__(self, fall: Fall):
        super().__init__(str(fall))
        self.fall = fall


@dataclass
class Trajectory:
    """Samples at the control rate: t [s], x = (q, dq, u) (n x 14), step index, y, dy, S_L, V_L."""

    t: np.ndarray
    x: np.ndarray
    step: np.ndarray
    y: np.ndarray
    dy: np.ndarray
    S_L: np.ndarray
    V_L: np.ndarray

    @property
    def q(self) -> np.ndarray:
        return self.x[:, 0:5]

    @property
    def dq(self) -> np.ndarray:
        return self.x[:, 5:10]

    @property
    def u(self) -> np.ndarray:
        return self.x[:, 10:14]


@dataclass
class HybridState:
    """Where a run is: continue with `HybridSimulator.run(state=...)`."""

    t: float
    x: np.ndarray
    beta: np.ndarray
    dbeta: np.ndarray
    step: int
    t_step_start: float
    step_complete: bool = True


@dataclass
class HybridResult:
    steps: list[StepRecord]
    trajectory: Trajectory | None
    fall: Fall | None
    final: HybridState
    n_ticks: int = 0

    def average_speeds(self) -> np.ndarray:
        return np.array([s.average_speed for s in self.steps])

    def raise_if_fell(self) -> None:
        if self.fall is not None:
            raise FallError(self.fall)


@dataclass(frozen=True)
class Tick:
    """What the hook sees at a control tick (read-only; arrays must not be modified)."""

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
    """What the hook may change before the next tick: beta, dbeta (4 x (M+1)), tau_dist (4)."""

    beta: np.ndarray
    dbeta: np.ndarray
    tau_dist: np.ndarray


Hook = Callable[[Tick, Command], None]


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


@dataclass
class _StepStats:
    peak_abs_u: float = 0.0
    peak_abs_torque: float = 0.0
    min_normal_force: float = math.inf
    max_friction_ratio: float = 0.0
    min_foot_y: float = math.inf
    slip_ticks: int = 0

    def add(self, u: np.ndarray, mon: _Monitor, limit: float | None = None) -> None:
        peak = float(np.max(np.abs(u)))
        self.peak_abs_u = max(self.peak_abs_u, peak)
        self.peak_abs_torque = max(
            self.peak_abs_torque, peak if limit is None else min(peak, limit)
        )
        self.min_foot_y = min(self.min_foot_y, float(mon.foot_p[1]))
        grf = mon.grf
        fx, fy = float(grf[0]), float(grf[1])
        self.min_normal_force = min(self.min_normal_force, fy)
        ratio = abs(fx) / fy if fy > 0 else math.inf
        self.max_friction_ratio = max(self.max_friction_ratio, ratio)


@dataclass
class _Recorder:
    enabled: bool
    t: list = field(default_factory=list)
    x: list = field(default_factory=list)
    step: list = field(default_factory=list)
    y: list = field(default_factory=list)
    dy: list = field(default_factory=list)
    S: list = field(default_factory=list)
    V: list = field(default_factory=list)

    def add(self, t: float, x: np.ndarray, step: int, mon: _Monitor) -> None:
        if self.enabled:
            self.t.append(t)
            self.x.append(x)
            self.step.append(step)
            self.y.append(mon.y)
            self.dy.append(mon.dy)
            self.S.append(mon.S_L)
            self.V.append(mon.V_L)

    def trajectory(self) -> Trajectory | None:
        if not self.enabled:
            return None
        return Trajectory(
            np.array(self.t),
            np.array(self.x).reshape(-1, 14),
            np.array(self.step, dtype=int),
            np.array(self.y).reshape(-1, 4),
            np.array(self.dy).reshape(-1, 4),
            np.array(self.S).reshape(-1, 4),
            np.array(self.V),
        )


class _FastCall:
    """A generated function on the hot path: inputs copied into its preallocated buffers.

    For the native backend this skips the per-call validation of rabbit._binding (shape and
    NaN checks; the integrator checks the state itself) and costs about a third of it;
    other backends are called as they are.
    """

    def __init__(self, fn):
        self.fn = fn
        self._native = all(hasattr(fn, a) for a in ("_in", "_out", "_cfun", "_call_args"))

    def __call__(self, *args) -> tuple[np.ndarray, ...]:
        fn = self.fn
        if not self._native:
            return fn(*args)
        for buf, value in zip(fn._in, args, strict=True):
            buf[...] = value
        if fn._cfun(*fn._call_args) != 0:
            raise RuntimeError(f"{fn.name} returned an error status")
        return tuple(out.copy() for out in fn._out)


@dataclass
class _Walk:
    """Mutable state of one run."""

    t: float
    x: np.ndarray
    mon: _Monitor
    cmd: Command
    step: int
    t_step_start: float
    complete: bool
    stats: _StepStats
    steps: list
    rec: _Recorder
    impacted: bool = False
    fall: Fall | None = None
    n_ticks: int = 0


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
        self._step = _FastCall(self.library[f"{pre}_step"])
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
        return _Monitor(*out[:7], float(out[7][0]))

    def integrate(self, x, beta, dbeta, tau_dist, duration: float, substeps: int | None = None):
        """One C call: (x, beta, monitor) at t + duration, RK4 with h = duration / substeps."""
        n = self.options.substeps if substeps is None else substeps
        out = self._step(x, beta, dbeta, self._gains, tau_dist, self._opts, duration, n)
        return out[0], out[1], _Monitor(*out[3:10], float(out[10][0]))

    def locate_impact(self, x, beta, dbeta, tau_dist, dt: float, g0: float) -> float:
        """s* in (0, dt] with foot_y(x(t + s*)) = 0 (Brent, bracket [0, dt], to event_tol).

        g(s) is the same RK4 map over s (h = s / substeps), a smooth function of s that
        equals the tick at s = dt.
        """

        def height(s: float) -> float:
            if s <= 0.0:
                return g0
            return float(self.integrate(x, beta, dbeta, tau_dist, s)[2].foot_p[1])

        if height(dt) == 0.0:
            return dt
        return brentq(
            height,
            0.0,
            dt,
            xtol=1e-3 * self.options.event_tol,
            rtol=4 * np.finfo(float).eps,
            maxiter=200,
        )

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
        """Simulate until n_steps impacts, t_final, or a fall.

        Give x0 (14: q, dq, u; see initial_state) and beta (4 x (M+1)), or the `final` state
        of a previous run. dbeta defaults to zero; tau_dist (4, [N m]) is a disturbance the
        hook may change. starts_at_impact: x0 is a post-impact state, so the first step is a
        whole step (record.complete). With n_steps the run ends at that impact (the final
        state is the post-impact state, t = t_impact, off the tick grid).
        """
        if n_steps is None and t_final is None:
            raise ValueError("run() needs n_steps or t_final")
        o = self.options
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
        cmd = Command(state.beta.copy(), state.dbeta.copy(), _or_zeros(tau_dist, (4,)).copy())
        x = state.x.copy()
        mon = self.monitor(x, cmd.beta, cmd.dbeta, cmd.tau_dist)
        w = _Walk(
            state.t,
            x,
            mon,
            cmd,
            state.step,
            state.t_step_start,
            state.step_complete,
            _StepStats(),
            [],
            _Recorder(o.record_trajectory),
        )
        w.stats.add(x[10:14], mon, self._limit)
        w.rec.add(w.t, x, w.step, mon)
        w.fall = self._check(w)
        t_end = math.inf if t_final is None else t_final
        try:
            self._loop(w, state, t_end, n_steps, hook)
        except KeyboardInterrupt as exc:
            raise Interrupted(self._result(w, trim=True)) from exc
        if w.fall is not None and o.raise_on_fall:
            raise FallError(w.fall)
        return self._result(w)

    def _result(self, w: _Walk, trim: bool = False) -> HybridResult:
        """The result so far; trim: cut the samples to a length all recorded arrays share
        (an interrupt can land between two appends)."""
        if trim:
            rec = w.rec
            names = ("t", "x", "step", "y", "dy", "S", "V")
            n = min(len(getattr(rec, k)) for k in names)
            for k in names:
                setattr(rec, k, getattr(rec, k)[:n])
        final = HybridState(w.t, w.x, w.cmd.beta, w.cmd.dbeta, w.step, w.t_step_start, w.complete)
        return HybridResult(list(w.steps), w.rec.trajectory(), w.fall, final, w.n_ticks)

    def _loop(self, w: _Walk, state: HybridState, t_end: float, n_steps, hook) -> None:
        o = self.options
        k = 0
        while w.fall is None and w.t < t_end - 1e-12:
            if hook is not None:
                hook(
                    Tick(
                        w.t,
                        w.step,
                        w.t_step_start,
                        w.x,
                        w.mon.y,
                        w.mon.dy,
                        w.mon.S_L,
                        w.mon.V_L,
                        w.mon.foot_p,
                        w.mon.foot_v,
                        w.mon.grf,
                        w.impacted,
                    ),
                    w.cmd,
                )
            k += 1
            t_next = min(state.t + k * o.dt, t_end)
            if self._tick(w, t_next - w.t, n_steps):
                break
            w.t = t_next
            w.stats.add(w.x[10:14], w.mon, self._limit)
            w.rec.add(w.t, w.x, w.step, w.mon)
            w.fall = w.fall or self._check(w)

    def _tick(self, w: _Walk, dt: float, n_steps: int | None) -> bool:
        """Advance w by dt, through an impact if there is one; True when n_steps are done or
        (strict contact) the stance foot slipped at the impact, with w.fall set."""
        w.n_ticks += 1
        w.impacted = False
        beta, dbeta, tau = w.cmd.beta, w.cmd.dbeta, w.cmd.tau_dist
        x1, beta1, mon1 = self.integrate(w.x, beta, dbeta, tau, dt)
        g0, g1 = float(w.mon.foot_p[1]), float(mon1.foot_p[1])
        if g0 > 0.0 and g1 <= 0.0 and np.isfinite(x1).all():
            s = self.locate_impact(w.x, beta, dbeta, tau, dt, g0)
            xm, beta_m, mon_m = self.integrate(w.x, beta, dbeta, tau, s)
            if float(mon_m.foot_p[0]) > 0.0:  # else: behind the stance foot, see _check
                t_imp = w.t + s
                w.stats.add(xm[10:14], mon_m, self._limit)
                slip = self._stance_slip(w, mon_m, t_imp, "just before the impact")
                if slip is not None:  # strict: stop at the pre-impact state, no impact
                    w.t, w.x, w.mon, w.cmd.beta = t_imp, xm, mon_m, beta_m
                    w.rec.add(w.t, w.x, w.step, w.mon)
                    w.fall = slip
                    return True
                x_plus, slip = self._impact_step(w, t_imp, xm, beta_m, float(mon_m.foot_p[0]))
                mon_p = self.monitor(x_plus, beta_m, dbeta, tau)
                w.stats.add(x_plus[10:14], mon_p, self._limit)
                w.impacted = True
                slip = slip or self._stance_slip(w, mon_p, t_imp, "just after the impact")
                if slip is not None or (n_steps is not None and len(w.steps) >= n_steps):
                    w.t, w.x, w.mon, w.cmd.beta = t_imp, x_plus, mon_p, beta_m
                    w.rec.add(w.t, w.x, w.step, w.mon)
                    w.fall = slip
                    return True
                if dt - s > 0.0:
                    x1, beta1, mon1 = self.integrate(x_plus, beta_m, dbeta, tau, dt - s)
                else:
                    x1, beta1, mon1 = x_plus, beta_m, mon_p
        w.x, w.mon, w.cmd.beta = x1, mon1, beta1
        return False

    def _impact_step(self, w: _Walk, t_imp, xm, beta_m, length) -> tuple[np.ndarray, Fall | None]:
        """Apply the impact map at xm, close the step record, start the next.

        Returns x+ and, in strict contact mode, the slip Fall of an impulse outside the
        friction cone (in the new step, at t_imp; the closed step is kept).
        """
        q_plus, dq_plus, impulse, liftoff = self._impact(xm[0:5], xm[5:10])
        if self.options.reinit_u_at_impact:
            u_plus = self._u_io(q_plus, dq_plus, beta_m, w.cmd.dbeta, self._gains)[0]
        else:
            u_plus = xm[10:14].copy()
        duration = t_imp - w.t_step_start
        fn = float(impulse[1])
        impulse_ratio = abs(float(impulse[0])) / fn if fn > 0 else math.inf
        mu = self.options.friction
        impact_slip = mu is not None and not impulse_ratio <= mu
        w.steps.append(
            StepRecord(
                index=w.step,
                t_start=w.t_step_start,
                t_impact=t_imp,
                step_length=length,
                step_time=duration,
                average_speed=length / duration if duration > 0 else math.nan,
                peak_abs_u=w.stats.peak_abs_u,
                min_normal_force=w.stats.min_normal_force,
                max_friction_ratio=w.stats.max_friction_ratio,
                min_foot_y=w.stats.min_foot_y,
                impulse=impulse,
                impulse_friction_ratio=impulse_ratio,
                liftoff_vy=float(liftoff[1]),
                complete=w.complete,
                slip_ticks=w.stats.slip_ticks,
                impact_slip=impact_slip,
                peak_abs_torque=w.stats.peak_abs_torque,
            )
        )
        w.step, w.t_step_start, w.complete, w.stats = w.step + 1, t_imp, True, _StepStats()
        slip = None
        if impact_slip and self.options.contact == "strict":
            what = (
                f"impact impulse |P_x| / P_y = {impulse_ratio:.4f} > mu = {mu:g}"
                if fn > 0
                else f"impact impulse P_y = {fn:.4g} N s <= 0"
            )
            slip = Fall(
                t_imp,
                w.step,
                "slip",
                f"{what} at t = {t_imp:.4f} s (impact; P = ({float(impulse[0]):.3f}, "
                f"{fn:.3f}) N s on the new stance foot)",
            )
        return np.concatenate([q_plus, dq_plus, u_plus]), slip

    def _stance_slip(self, w: _Walk, mon: _Monitor, t: float, where: str) -> Fall | None:
        """The stance friction cone at a sample: a violation (F_y > 0, |F_x| / F_y > mu) is
        counted in the step's slip_ticks; in strict contact mode it is also a slip Fall."""
        mu = self.options.friction
        if mu is None:
            return None
        fx, fy = float(mon.grf[0]), float(mon.grf[1])
        if not (fy > 0.0 and abs(fx) / fy > mu):
            return None
        w.stats.slip_ticks += 1
        if self.options.contact != "strict":
            return None
        return Fall(
            t,
            w.step,
            "slip",
            f"stance friction ratio |F_x| / F_y = {abs(fx) / fy:.4f} > mu = {mu:g} at "
            f"t = {t:.4f} s (stance, {where}; F = ({fx:.1f}, {fy:.1f}) N)",
        )

    def _check(self, w: _Walk) -> Fall | None:
        """The fall criteria at the current sample."""
        o, x, mon = self.options, w.x, w.mon
        fall = None
        if not np.isfinite(x).all():
            fall = ("diverged", "the closed-loop state is not finite")
        elif float(mon.hip[1]) < o.hip_min:
            fall = ("hip_low", f"hip height {float(mon.hip[1]):.4f} m < {o.hip_min} m")
        elif float(x[5]) <= o.theta_dot_min:
            fall = (
                "theta_dot_reversed",
                f"dtheta/dt = {float(x[5]):.4f} rad/s <= {o.theta_dot_min} rad/s",
            )
        elif float(mon.grf[1]) < o.normal_force_min:
            fall = (
                "normal_force",
                f"stance normal force {float(mon.grf[1]):.2f} N < {o.normal_force_min} N",
            )
        elif float(mon.foot_p[1]) < -o.scuff_depth:
            fall = (
                "scuff",
                f"the swing foot is {-float(mon.foot_p[1]):.4f} m below the ground at "
                f"x = {float(mon.foot_p[0]):.4f} m (it reached the ground behind the stance foot)",
            )
        elif w.t - w.t_step_start > o.max_step_time:
            fall = ("no_impact", f"no impact within {o.max_step_time} s of the step start")
        if fall is None:
            return self._stance_slip(w, mon, w.t, "at a control tick")
        return Fall(w.t, w.step, *fall)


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
    delta2, zeta_minus = float(hzd[3][0]), float(hzd[4][0])
    inertia = float(np.ones(5) @ library["rabbit_mass_matrix"](q)[0] @ dphi)
    theta_dot = math.sqrt(2.0 * delta2 * zeta_minus) / inertia
    return q, dphi * theta_dot
