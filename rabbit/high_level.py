"""High-level adaptive deforming law and critic agent (paper eq. 28-32, SPEC section 7).

    e = F(beta(beta_c)) - v_des,   S_H = e + alpha1 int e dt
    dbeta_c/dt = (dF/dbeta_c)^+ (dv_des/dt - alpha1 e - alpha2 S_H)      (eq. 30)

F is the model's prediction ("recommended speed"); the law never measures the walked
speed. Only the active knobs of beta_c move (pseudo-inverse over them). beta_c never leaves
the region where the orbit is valid: a step that would leave it is shortened by bisection
to the border (saturation, with anti-windup: the integral is frozen). With two knobs, a
minimum-norm step that hits the border is replaced by the single-knob step that goes
furthest, so the law slides along a border that only one knob runs into. The
pseudo-inverse is taken in scaled knobs beta_c / knob_scales (default 0.3 rad, 0.05 m):
its minimum-norm choice depends on units, and in SI units it would move almost only the
step length, whose valid range is ten times narrower than the torso angle's.

Critic (eq. 31-32): e_psi = ||(y, dy)||,
    u_psi = 1 if (d e_psi/dt > rate_band and e_psi > error_floor) or e_psi > E_max else 0
    dpsi/dt = -(1/delta_l)(1 - u_psi) psi + delta_m u_psi (1 - psi)
with d e_psi/dt low-pass filtered (time constant filter_time): near convergence the raw
sign of d e_psi/dt is ripple and switches hundreds of times per step (SPEC section 9).
Rules: psi > 0.6: alpha = 0.01; 0.35 < psi < 0.55: hold while dpsi/dt < 0, decrease while
dpsi/dt > 0; psi < 0.2: increase toward (never above) the nominal. Decrease:
d alpha/dt = -decrease * alpha, floored at alpha_min (without a floor the rates decay to
zero and the speed freezes, SPEC section 9); increase: d alpha/dt = +increase.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .knobs import KnobMap
from .scenario import Critic, HighLevel


@dataclass
class CriticState:
    psi: float = 0.0
    e_prev: float | None = None
    rate: float = 0.0  # filtered d e_psi / dt [1/s]
    u_psi: int = 0
    dpsi: float = 0.0


class CriticAgent:
    """Observes the low level's tracking error and schedules alpha1, alpha2."""

    def __init__(self, params: Critic, alpha_nominal: tuple[float, float]):
        self.p = params
        self.alpha_nominal = np.array(alpha_nominal, dtype=float)
        self.alpha = self.alpha_nominal.copy()
        self.s = CriticState()

    def update(self, error_norm: float, dt: float) -> None:
        """Advance psi and the rules by dt given e_psi = ||(y, dy)||."""
        p, s = self.p, self.s
        if s.e_prev is not None:
            raw = (error_norm - s.e_prev) / dt
            a = dt / (p.filter_time + dt)
            s.rate += a * (raw - s.rate)
        s.e_prev = error_norm
        if not p.enabled:
            return
        rising = s.rate > p.rate_band and error_norm > p.error_floor
        s.u_psi = 1 if (rising or error_norm > p.E_max) else 0
        s.dpsi = -(1.0 / p.delta_l) * (1 - s.u_psi) * s.psi + p.delta_m * s.u_psi * (1 - s.psi)
        s.psi = min(max(s.psi + dt * s.dpsi, 0.0), 1.0)
        if s.psi > 0.6:
            self.alpha[:] = 0.01
        elif 0.35 < s.psi < 0.55:
            if s.dpsi > 0:
                self.alpha = np.maximum(self.alpha * (1 - p.decrease * dt), p.alpha_min)
        elif s.psi < 0.2:
            self.alpha = np.minimum(self.alpha + p.increase * dt, self.alpha_nominal)


SATURATION_TOL = 1e-4
"""The border stops a step only when F is further than this (relative) from the reference:
closer, the border and the reference coincide to the bisection's resolution."""


def _critically_damped(v: float, dv: float, target: float, w: float, dt: float):
    """Exact step of v'' = w^2 (target - v) - 2 w v' for a constant target."""
    e0 = v - target
    c2 = dv + w * e0
    decay = math.exp(-w * dt)
    return target + (e0 + c2 * dt) * decay, (c2 - w * (e0 + c2 * dt)) * decay


class ShapedDemand:
    """The demand the law sees: clamped to the reachable range, then shaped by two cascaded
    critically damped second-order filters (time constant `tau` [s] each; tau = 0: only
    clamped), so the reference and its first two derivatives are continuous:

        v_1'' = (v_c - v_1) / tau^2 - 2 v_1' / tau,   v_c = clip(v_des, speed_min, speed_max)
        v_r'' = (v_1 - v_r) / tau^2 - 2 v_r' / tau

    eq. 30 gets (v_r, v_r') (or its lead, `led`): with the feedforward term the model speed
    follows v_r with a small error, so a step demand settles without the 13.5 % overshoot of
    the double pole of eq. 30 with alpha1 = alpha2 (SPEC section 9), and beta_c(t) stays C^1.
    """

    def __init__(self, tau: float, v0: float, bounds: tuple[float, float]):
        self.tau = tau
        self.lo, self.hi = bounds
        self.v1 = self.v = float(v0)
        self.dv1 = self.dv = 0.0

    def clamp(self, v_des: float) -> float:
        return min(max(v_des, self.lo), self.hi)

    def update(self, v_des: float, dv_des: float, dt: float) -> tuple[float, float]:
        """Advance by dt toward v_des; returns (v_r, v_r')."""
        v_c = self.clamp(v_des)
        if self.tau <= 0.0:
            inside = self.lo < v_des < self.hi
            self.v, self.dv = v_c, dv_des if inside else 0.0
            return self.v, self.dv
        w = 1.0 / self.tau
        v1_old = self.v1
        self.v1, self.dv1 = _critically_damped(self.v1, self.dv1, v_c, w, dt)
        self.v, self.dv = _critically_damped(self.v, self.dv, 0.5 * (v1_old + self.v1), w, dt)
        return self.v, self.dv

    def led(self, lead: float) -> tuple[float, float]:
        """(v_r + lead v_r', v_r' + lead v_r''), clamped to the range: the reference the model
        speed should follow so that the walked speed, which lags F by the step-to-step
        contraction of the zero dynamics, follows v_r (see HighLevel.lead)."""
        if lead <= 0.0 or self.tau <= 0.0:
            return self.v, self.dv
        ddv = (self.v1 - self.v) / self.tau**2 - 2 * self.dv / self.tau
        v = self.v + lead * self.dv
        if not self.lo <= v <= self.hi:
            return self.clamp(v), 0.0
        return v, self.dv + lead * ddv


class ReferenceLimiter:
    """The reference eq. 30 tracks, held inside the limits the robot can follow:

        v' = clip(v_t' + (v_t - v) / tau, -max_rate, max_rate),   v_t = clip(target, lo, hi)

    with (target, target') the shaped (and led) demand and [lo, hi] the contact tube around
    the walked speed intersected with the reachable range. Limits act on the reference, not
    inside the law: the law's feed-forward and feedback stay consistent and nothing winds up.
    """

    def __init__(self, v0: float, tau: float, max_rate: float):
        self.v = float(v0)
        self.dv = 0.0
        self.tau, self.max_rate = tau, max_rate
        self.limited = False

    def update(self, target: float, dtarget: float, lo: float, hi: float, dt: float):
        v_t = min(max(target, lo), hi)
        dv_t = dtarget if lo < target < hi else 0.0
        dv = dv_t + (v_t - self.v) / max(self.tau, dt)
        self.limited = v_t != target
        if self.max_rate > 0.0 and abs(dv) > self.max_rate:
            dv, self.limited = math.copysign(self.max_rate, dv), True
        self.v += dv * dt
        self.dv = dv
        return self.v, self.dv


class KnobFilter:
    """C^1 knob trajectory between high-level updates: a critically damped second-order
    follower of the commanded knobs (time constant `tau` [s]), advanced exactly per tick.
    The low level gets beta(k_f(t)) and its rate, so dbeta/dt never jumps (SPEC section 12:
    jumps of dbeta/dt at the 10 ms updates put ||(y, dy)|| at 0.5-2)."""

    def __init__(self, tau: float, k0: np.ndarray):
        self.tau = tau
        self.k = np.array(k0, dtype=float)
        self.dk = np.zeros_like(self.k)

    def advance(self, target: np.ndarray, dt: float) -> np.ndarray:
        if self.tau <= 0.0:
            self.dk = (target - self.k) / dt
            self.k = target.copy()
            return self.k
        self.k, self.dk = _critically_damped(self.k, self.dk, target, 1.0 / self.tau, dt)
        return self.k


@dataclass
class HighLevelState:
    beta_c: np.ndarray  # the knob vector k (see rabbit.knobs)
    integral: float = 0.0  # int e dt [m]
    speed: float = math.nan  # F(beta(k)) [m/s]
    saturated: bool = False
    saturation_events: int = 0


class AdaptiveDeforming:
    """eq. 28-30 on a knob map (rabbit.knobs), kept in its valid region."""

    def __init__(self, knobs: KnobMap, active: tuple[str, ...], params: HighLevel):
        unknown = [k for k in active if k not in knobs.names]
        if unknown:
            raise ValueError(f"knobs {unknown} not available; this gait has {knobs.names}")
        self.knobs = knobs
        self.p = params
        self.active = np.array([knobs.names.index(k) for k in active])
        self.scales = knobs.scales
        self._pinned = 0.0  # sign of the demand that last found no valid step
        self.state = HighLevelState(knobs.start())
        pt = knobs.evaluate(self.state.beta_c)
        self.state.speed, self._jac, self.beta = pt.speed, pt.jac, pt.beta

    def valid(self, beta_c: np.ndarray) -> bool:
        """Inside the knob domain and the orbit is valid (SPEC section 5 margins)."""
        return self.knobs.valid(beta_c)

    def _directions(self, demand: float) -> list[np.ndarray]:
        """dk/dt solving J r = demand: minimum norm over all active knobs first (in scaled
        knobs), then each active knob alone (used when the first one runs into the border)."""
        out = []
        n = len(self.state.beta_c)
        for knobs in [self.active] + ([[k] for k in self.active] if len(self.active) > 1 else []):
            scale = self.scales[knobs]
            J = self._jac[knobs] * scale
            if not np.any(J):
                continue
            r = np.zeros(n)
            r[knobs] = scale * np.linalg.pinv(J[None, :]).ravel() * demand
            out.append(r)
        return out

    def _valid_fraction(self, beta_c: np.ndarray, step: np.ndarray, quick: bool = False) -> float:
        """Largest s in [0, 1] (bisection) with beta_c + s step valid. quick: only 1 or 0 (used
        while beta_c is pinned at the border and the demand still pushes the same way)."""
        if self.valid(beta_c + step):
            return 1.0
        if quick:
            return 0.0
        lo, hi = 0.0, 1.0
        for _ in range(self.p.saturation_bisections):
            mid = 0.5 * (lo + hi)
            if self.valid(beta_c + mid * step):
                lo = mid
            else:
                hi = mid
        return lo

    def update(self, v_des: float, dv_des: float, alpha: np.ndarray, dt: float) -> np.ndarray:
        """Advance k over the next dt (eq. 30, explicit Euler); returns the new k.

        A step that would leave the valid region is shortened to the border (saturation,
        anti-windup: the integral is frozen). The integral also integrates only while |e| is
        below high_level.integral_band: in a transient the error is the reference's, not a
        bias, and integrating it would wind the law up.
        """
        st = self.state
        e = st.speed - v_des
        s_h = e + alpha[0] * st.integral
        demand = dv_des - alpha[0] * e - alpha[1] * s_h
        fraction, step = 0.0, np.zeros_like(st.beta_c)
        pinned = self._pinned == np.sign(demand) != 0
        for direction in self._directions(demand):
            f = self._valid_fraction(st.beta_c, dt * direction, quick=pinned)
            if f > fraction:
                fraction, step = f, dt * direction
            if f == 1.0:
                break
        target = st.beta_c + fraction * step
        self._pinned = np.sign(demand) if fraction == 0.0 else 0.0
        was = st.saturated
        st.saturated = fraction < 1.0 and abs(e) > SATURATION_TOL * abs(v_des)
        if st.saturated and not was:
            st.saturation_events += 1
        if not st.saturated and abs(e) < self.p.integral_band:
            st.integral += e * dt
        pt = self.knobs.evaluate(target)
        st.beta_c = target
        st.speed, self._jac, self.beta = pt.speed, pt.jac, pt.beta
        return target
