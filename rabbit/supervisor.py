"""The closed loop's supervisor: the hook that runs the high level and the critic over the
hybrid simulator (rabbit.hybrid), and the reachable speed range of a knob map.

Per 1 ms tick: the critic (eq. 31-32), the disturbance pulses, and the knob follower that
hands the low level beta(k_f(t)) and its rate. Per update period (10 ms): the demand is
clamped, shaped, led and held in the contact tube, and eq. 28-30 advance the knobs, in time
scaled by the impact window (docs/control.md, "High level").
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .gait import Gait
from .gait.atlas import sweep
from .high_level import (
    AdaptiveDeforming,
    CriticAgent,
    KnobFilter,
    ReferenceLimiter,
    ShapedDemand,
)
from .knobs import KnobMap
from .results import REACH_TOL
from .scenario import HighLevel, Scenario


@dataclass
class _Log:
    """Per-tick and per-step records kept by the hook."""

    t: list = field(default_factory=list)
    beta_c: list = field(default_factory=list)
    psi: list = field(default_factory=list)
    alpha: list = field(default_factory=list)
    v_des: list = field(default_factory=list)
    tau: list = field(default_factory=list)
    y_norm: list = field(default_factory=list)
    per_step: list = field(default_factory=list)


def _march(ok, start: float, step: float, limit: int = 2000) -> float:
    """The last value from `start` in increments of `step` where ok() holds, then the border
    bisected to 2^-20 of the increment."""
    good = start
    for _ in range(limit):
        if not ok(good + step):
            break
        good += step
    bad = good + step
    for _ in range(20):
        mid = 0.5 * (good + bad)
        good, bad = (mid, bad) if ok(mid) else (good, mid)
    return float(good)


def reachable_range(knobs: KnobMap, active: tuple[str, ...], params: HighLevel, n: int = 25):
    """Speed range of the valid region (inside the knob domain) around the start.

    A family with the pace knob: march along the pace (offsets at their start, zero) from
    the start to the first invalid gait both ways, then bisect the border; other active
    knobs can add a little at the ends (`basis` says so). Torso alone on one gait: the same
    along the torso angle. Two knobs on one gait: the connected valid region of an atlas
    sweep over the knob domain.
    """
    k0 = knobs.start()

    def along(index: int, step: float) -> dict:
        def ok(v: float) -> bool:
            k = k0.copy()
            k[index] = v
            return knobs.valid(k)

        ends = [_march(ok, float(k0[index]), sign * step) for sign in (-1, 1)]
        speeds = []
        for v in ends:
            k = k0.copy()
            k[index] = v
            speeds.append(knobs.evaluate(k).speed)
        name = knobs.names[index]
        return {
            "knobs": list(active),
            "basis": name,
            "speed_min": min(speeds),
            "speed_max": max(speeds),
            f"{name}_min": min(ends),
            f"{name}_max": max(ends),
        }

    if "pace" in active:
        return along(0, 0.01)
    if tuple(active) == ("torso",):
        return along(0, 0.01)
    gait = knobs.gait
    bc = k0
    torso = np.linspace(*params.torso_bounds, 2 * n + 1) if "torso" in active else bc[:1]
    steps = np.linspace(*params.step_bounds, 2 * n + 1)
    at = sweep(gait, np.union1d(torso, bc[:1]), np.union1d(steps, bc[1:2]))
    region = at.connected_valid()
    return {
        "knobs": list(active),
        "basis": "atlas",
        "speed_min": float(at.speed[region].min()),
        "speed_max": float(at.speed[region].max()),
        "cells": int(region.sum()),
    }


SHAPING_DELAY = 4.0
"""Group delay of the demand shaping at low frequency, in units of demand_filter: each of
the two cascaded critically damped stages delays a slow signal by 2 tau. The lead adds it
back, so a smooth demand (a sine) is not delayed by the shaping meant for steps."""

REFERENCE_TAU = 0.1
"""Time constant [s] with which the limited reference returns to the shaped demand."""


class Supervisor:
    """The hook: critic every tick, high level every update period, disturbance pulses.

    Every update period the demand is clamped to the reachable range and shaped
    (ShapedDemand), and eq. 30 gives the knob vector at the end of the period; every tick
    the low level gets beta(k_f) and its rate, k_f following the command C^1 (KnobFilter).
    """

    def __init__(self, sc: Scenario, knobs: KnobMap, dt: float, reachable: dict, log_fn):
        self.sc, self.knobs, self.dt = sc, knobs, dt
        hp = sc.high_level
        self.hl = AdaptiveDeforming(knobs, sc.knobs, hp)
        self.critic = CriticAgent(sc.critic, (hp.alpha1, hp.alpha2))
        self.every = max(1, round(hp.update_period / dt))
        self.period = self.every * dt
        bounds = (reachable["speed_min"], reachable["speed_max"])
        self.shaper = ShapedDemand(hp.demand_filter, self.hl.state.speed, bounds)
        self.follower = KnobFilter(hp.knob_filter, self.hl.state.beta_c)
        self.reference = ReferenceLimiter(self.hl.state.speed, REFERENCE_TAU, hp.max_rate)
        self.k_cmd = self.hl.state.beta_c.copy()
        self.k_from = self.k_cmd.copy()
        self.beta_now = knobs.beta(self.k_cmd)
        self.v_walked: float | None = None
        self._last: tuple | None = None
        self.k = 0
        self.step = 0
        self.log = _Log()
        self.reachable = reachable
        self.say = log_fn
        self.step_saturated = False
        self.step_disturbed = False
        self._set_prediction()
        self.warned_segment = None

    @staticmethod
    def _phase(tick, beta) -> tuple[float, float]:
        M = beta.shape[1] - 1
        th_p, th_m = beta[3, M], beta[3, 0]
        s = (tick.x[0] - th_p) / (th_m - th_p)
        return min(max(s, 0.0), 1.0), tick.x[5] / (th_m - th_p)

    def __call__(self, tick, cmd) -> None:
        if tick.step != self.step:
            self._measure_step(tick)
            self._close_step(tick.step)
        self._last = (tick.t, float(tick.foot_p[0]), float(tick.foot_v[0]), tick.t_step_start)
        e_psi = math.sqrt(float(tick.y @ tick.y + tick.dy @ tick.dy))
        self.critic.update(e_psi, self.dt)
        sigma, dsigma = self._phase(tick, cmd.beta)
        s = tick.step + sigma
        demand = self.sc.demand
        v_des = demand.value(s)
        if self.k % self.every == 0:
            self.shaper.update(v_des, demand.derivative(s) * dsigma, self.period)
            trust = float(self.critic.alpha[0] / self.critic.alpha_nominal[0])
            hp = self.sc.high_level
            lead = (hp.lead * self.lag + SHAPING_DELAY * hp.demand_filter) * trust
            target, dtarget = self.shaper.led(lead)
            lo, hi = self._tube()
            v_r, dv_r = self.reference.update(target, dtarget, lo, hi, self.period)
            self.k_from = self.k_cmd
            window = self._window(sigma)
            if window > 0.0:
                self.k_cmd = self.hl.update(v_r, dv_r, self.critic.alpha, window * self.period)
            out_of_range = not (
                self.shaper.lo * (1 - REACH_TOL) <= v_des <= self.shaper.hi * (1 + REACH_TOL)
            )
            saturated = self.hl.state.saturated or out_of_range
            self.step_saturated |= saturated
            if out_of_range:
                self._warn_saturation(tick.step, v_des)
        self.k += 1
        self._command(cmd)
        d = self.sc.disturbance
        on = (
            d is not None
            and d.active_in(tick.step)
            and (tick.t - tick.t_step_start < d.share * self.t_pred)
        )
        cmd.tau_dist[...] = d.amplitude * np.asarray(d.joints) if on else 0.0
        self.step_disturbed |= on
        lg = self.log
        lg.t.append(tick.t)
        lg.beta_c.append(self.follower.k.copy())
        lg.psi.append(self.critic.s.psi)
        lg.alpha.append(self.critic.alpha.copy())
        lg.v_des.append(v_des)
        lg.tau.append(cmd.tau_dist.copy())
        lg.y_norm.append(e_psi)

    def _measure_step(self, tick) -> None:
        """The walked speed of the step that just ended: the swing foot's x extrapolated from
        the last tick to the impact, over the step's duration (as the progress line)."""
        if self._last is None:
            return
        t, x, vx, t_start = self._last
        duration = tick.t_step_start - t_start
        if duration > 0:
            self.v_walked = (x + vx * (tick.t_step_start - t)) / duration

    def _window(self, sigma: float) -> float:
        """Phase window of the knob rate: (2 / e) sin^2(pi sigma / e) on [0, e], 0 after
        (e = high_level.impact_window; 1: no window); its mean over a step is 1, so the law
        keeps its pace per step.

        The impact map keeps the post-impact state on the constraint manifold of a fixed
        beta only; while beta moves, the post-impact dy carries the dh_d/dbeta dbeta/dt term,
        the re-initialized u corrects it with a torque jump, and at the top of the range
        that jump alone left the stance friction cone (|F_x|/F_y = 0.81 right after the
        impact). So the law advances its knobs in scaled time: the knobs (and, through the
        C^1 follower, beta) come to rest before each impact and start again after it."""
        end = self.sc.high_level.impact_window
        if end >= 1.0:
            return 1.0
        return 2.0 / end * math.sin(math.pi * sigma / end) ** 2 if sigma < end else 0.0

    def _tube(self) -> tuple[float, float]:
        """(F_lo, F_hi): the orbit speeds within speed_tube of the last step's walked speed,
        inside the reachable range.

        The members hold the contact limits for a robot up to 20 % faster or slower than
        their orbit; a gait whose orbit speed F' is far below (above) the walked speed v
        leaves the robot v / F' - 1 off it, so F' is kept in [v / (1 + tube), v / (1 - tube)].
        The bound moves once per step (at each impact), so it does not chatter.
        """
        tube = self.sc.high_level.speed_tube
        lo, hi = self.shaper.lo, self.shaper.hi
        if tube <= 0.0 or self.v_walked is None:
            return lo, hi
        v = self.v_walked
        return min(max(v / (1.0 + tube), lo), hi), max(min(v / max(1.0 - tube, 1e-6), hi), lo)

    def _command(self, cmd) -> None:
        """beta over the next tick: from beta(k_f(t)) to beta(k_f(t + dt))."""
        if self.sc.high_level.knob_filter > 0.0:
            k_next = self.follower.advance(self.k_cmd, self.dt)
        else:
            phase = ((self.k - 1) % self.every + 1) / self.every
            k_next = self.k_from + phase * (self.k_cmd - self.k_from)
            self.follower.k = k_next
        beta_next = self.knobs.beta(k_next)
        cmd.beta[...] = self.beta_now
        cmd.dbeta[...] = (beta_next - self.beta_now) / self.dt
        self.beta_now = beta_next

    def _warn_saturation(self, step: int, v_des: float) -> None:
        seg = (self.sc.demand.kind, round(v_des, 3)) if self.sc.demand.kind == "steps" else None
        if seg is None:
            seg = ("sine", v_des > self.reachable["speed_max"])
            if self.warned_segment == seg:
                return
        if self.warned_segment == seg:
            return
        self.warned_segment = seg
        r = self.reachable
        bound = "top" if v_des > r["speed_max"] else "bottom"
        self.say(
            f"\nstep {step}: demand {v_des:.3f} m/s is outside the valid region reachable "
            f"with {'+'.join(self.sc.knobs)} ({r['speed_min']:.3f}-{r['speed_max']:.3f} m/s): "
            f"saturated at the {bound} border, F = {self.shaper.clamp(v_des):.4f} m/s"
        )

    def _close_step(self, new_step: int) -> None:
        st = self.hl.state
        phys = self.knobs.physical(st.beta_c)
        self.log.per_step.append(
            {
                "v_desired": self.sc.demand.of_step(self.step),
                "v_recommended": st.speed,
                "pace": phys.get("pace", math.nan),
                "torso": phys["torso"],
                "step_length_c": phys["step_length"],
                "psi": self.critic.s.psi,
                "alpha1": float(self.critic.alpha[0]),
                "alpha2": float(self.critic.alpha[1]),
                "saturated": int(self.step_saturated),
                "disturbed": int(self.step_disturbed),
            }
        )
        self.step = new_step
        self.step_saturated = st.saturated
        self.step_disturbed = False
        self._set_prediction()

    def _set_prediction(self) -> None:
        """Step time and lag of the gait the robot is on (its HZD fixed point): the walked
        speed follows F with the contraction delta^2 per step, i.e. a lag of about
        T / (-ln delta^2) seconds."""
        hzd = Gait(self.beta_now, library=self.knobs.library).hzd()
        self.t_pred = hzd["step_time"]
        d2 = min(max(hzd["delta2"], 1e-6), 1.0 - 1e-6)
        self.lag = hzd["step_time"] / -math.log(d2)
