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

from .gait import Gait
from .scenario import KNOBS, Critic, HighLevel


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


def knob_domain_valid(gait: Gait, params: HighLevel, beta_c) -> bool:
    """beta_c within (torso_bounds, step_bounds) and its gait valid."""
    (t_lo, t_hi), (s_lo, s_hi) = params.torso_bounds, params.step_bounds
    if not (t_lo <= beta_c[0] <= t_hi and s_lo <= beta_c[1] <= s_hi):
        return False
    return gait.from_characterization(beta_c).margins().valid


@dataclass
class HighLevelState:
    beta_c: np.ndarray  # (torso angle at impact [rad], step length [m])
    integral: float = 0.0  # int e dt [m]
    speed: float = math.nan  # F(beta(beta_c)) [m/s]
    speed_next: float = math.nan
    saturated: bool = False
    saturation_events: int = 0


class AdaptiveDeforming:
    """eq. 28-30 on the characterization map around a nominal gait, kept in the valid region."""

    def __init__(self, nominal: Gait, knobs: tuple[str, ...], params: HighLevel):
        self.nominal = nominal
        self.p = params
        self.active = np.array([KNOBS.index(k) for k in knobs])
        self.scales = np.asarray(params.knob_scales, dtype=float)
        self._pinned = 0.0  # sign of the demand that last found no valid step
        self.state = HighLevelState(nominal.nominal_characterization().copy())
        self.beta = nominal.characterize(self.state.beta_c)
        self.state.speed, self._jac, _ = nominal.speed_characterization(self.state.beta_c)
        self.state.speed_next = self.state.speed

    def valid(self, beta_c: np.ndarray) -> bool:
        """Inside the knob domain and the orbit is valid (SPEC section 5 margins)."""
        return knob_domain_valid(self.nominal, self.p, beta_c)

    def _directions(self, demand: float) -> list[np.ndarray]:
        """dbeta_c/dt solving J r = demand: minimum norm over all active knobs first, then
        each active knob alone (used when the first one runs into the border)."""
        out = []
        for knobs in [self.active] + ([[k] for k in self.active] if len(self.active) > 1 else []):
            scale = self.scales[knobs]
            J = self._jac[knobs] * scale
            if not np.any(J):
                continue
            r = np.zeros(2)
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

    def update(
        self, v_des: float, dv_des: float, alpha: np.ndarray, dt: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """Advance beta_c over the next dt (eq. 30, explicit Euler).

        Returns (beta now, dbeta/dt): the low level moves beta linearly from beta(beta_c(t))
        to beta(beta_c(t + dt)) over the interval, so each update starts exactly invariant.
        """
        st = self.state
        e = st.speed - v_des
        s_h = e + alpha[0] * st.integral
        demand = dv_des - alpha[0] * e - alpha[1] * s_h
        fraction, step = 0.0, np.zeros(2)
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
        st.saturated = fraction < 1.0
        if st.saturated and not was:
            st.saturation_events += 1
        if not st.saturated:
            st.integral += e * dt
        beta_now = self.beta
        st.speed_next, self._jac, beta_new = self.nominal.speed_characterization(target)
        st.beta_c = target
        self.beta = beta_new
        return beta_now, (beta_new - beta_now) / dt

    def advance(self) -> None:
        """The interval of the last update has elapsed: F now refers to the new beta_c."""
        self.state.speed = self.state.speed_next
