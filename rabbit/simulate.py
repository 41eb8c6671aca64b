"""python -m rabbit.simulate: a scenario of the paper (or a user file) in closed loop.

    python -m rabbit.simulate --scenario paper-step --out out/step [--steps N] [--gait NAME]

The low level (FLBS, impacts) runs in generated C through rabbit.hybrid; the high level
(adaptive deforming, eq. 28-30) and the critic (eq. 31-32) run in Python every
`high_level.update_period` seconds (default 10 ms) and every tick respectively. Writes
DIR/steps.csv, DIR/trajectory.npz, DIR/summary.json, the figures and an animation.
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .gait import Gait, UnknownGaitError
from .gait.atlas import sweep
from .high_level import AdaptiveDeforming, CriticAgent, knob_domain_valid
from .hybrid import FLBSGains, HybridOptions, HybridSimulator, post_impact_orbit_state
from .results import RunResults, format_summary, summarize, write_all
from .scenario import HighLevel, Scenario, ScenarioError, load_scenario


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


def reachable_range(gait: Gait, knobs: tuple[str, ...], params: HighLevel, n: int = 25) -> dict:
    """Speed range of the valid region (inside the knob domain) around the nominal.

    Torso alone: march from the nominal in 0.01 rad steps to the first invalid gait, then
    bisect the border. Two knobs: the connected valid region of an atlas sweep over the
    knob domain.
    """
    bc = gait.nominal_characterization()

    def ok(torso: float, step: float) -> bool:
        return knob_domain_valid(gait, params, np.array([torso, step]))

    if knobs == ("torso",):
        ends = {}
        for sign, key in ((-1, "low"), (1, "high")):
            good = bc[0]
            while ok(good + sign * 0.01, bc[1]):
                good += sign * 0.01
            bad = good + sign * 0.01
            for _ in range(20):
                mid = 0.5 * (good + bad)
                good, bad = (mid, bad) if ok(mid, bc[1]) else (good, mid)
            ends[key] = float(good)
        speeds = [gait.from_characterization([t, bc[1]]).hzd()["speed"] for t in ends.values()]
        return {
            "knobs": list(knobs),
            "speed_min": min(speeds),
            "speed_max": max(speeds),
            "torso_min": ends["low"],
            "torso_max": ends["high"],
        }
    torso = np.linspace(*params.torso_bounds, 2 * n + 1) if "torso" in knobs else bc[:1]
    steps = np.linspace(*params.step_bounds, 2 * n + 1)
    at = sweep(gait, np.union1d(torso, bc[:1]), np.union1d(steps, bc[1:2]))
    region = at.connected_valid()
    return {
        "knobs": list(knobs),
        "speed_min": float(at.speed[region].min()),
        "speed_max": float(at.speed[region].max()),
        "cells": int(region.sum()),
    }


class _Controller:
    """The hook: critic every tick, high level every update period, disturbance pulses."""

    def __init__(self, sc: Scenario, gait: Gait, dt: float, reachable: dict, log_fn):
        self.sc, self.gait, self.dt = sc, gait, dt
        self.hl = AdaptiveDeforming(gait, sc.knobs, sc.high_level)
        self.critic = CriticAgent(sc.critic, (sc.high_level.alpha1, sc.high_level.alpha2))
        self.every = max(1, round(sc.high_level.update_period / dt))
        self.k = 0
        self.step = 0
        self.log = _Log()
        self.reachable = reachable
        self.say = log_fn
        self.step_saturated = False
        self.step_disturbed = False
        self.t_pred = gait.hzd()["step_time"]
        self.warned_segment = None

    def _phase(self, tick) -> float:
        beta = self.hl.beta
        M = beta.shape[1] - 1
        th_p, th_m = beta[3, M], beta[3, 0]
        s = (tick.x[0] - th_p) / (th_m - th_p)
        return min(max(s, 0.0), 1.0), tick.x[5] / (th_m - th_p)

    def __call__(self, tick, cmd) -> None:
        if tick.step != self.step:
            self._close_step(tick)
        e_psi = math.sqrt(float(tick.y @ tick.y + tick.dy @ tick.dy))
        self.critic.update(e_psi, self.dt)
        sigma, dsigma = self._phase(tick)
        s = tick.step + sigma
        demand = self.sc.demand
        v_des = demand.value(s)
        if self.k % self.every == 0:
            if self.k:
                self.hl.advance()
            beta_now, dbeta = self.hl.update(
                v_des, demand.derivative(s) * dsigma, self.critic.alpha, self.every * self.dt
            )
            cmd.beta[...] = beta_now
            cmd.dbeta[...] = dbeta
            self.step_saturated |= self.hl.state.saturated
            if self.hl.state.saturated:
                self._warn_saturation(tick.step, v_des)
        self.k += 1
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
        lg.beta_c.append(self.hl.state.beta_c.copy())
        lg.psi.append(self.critic.s.psi)
        lg.alpha.append(self.critic.alpha.copy())
        lg.v_des.append(v_des)
        lg.tau.append(cmd.tau_dist.copy())
        lg.y_norm.append(e_psi)

    def _warn_saturation(self, step: int, v_des: float) -> None:
        seg = (self.sc.demand.kind, round(v_des, 3)) if self.sc.demand.kind == "steps" else step
        if self.warned_segment == seg or self.sc.demand.kind != "steps":
            return
        self.warned_segment = seg
        r = self.reachable
        self.say(
            f"\nstep {step}: demand {v_des:.3f} m/s is outside the valid region reachable "
            f"with {'+'.join(self.sc.knobs)} (about {r['speed_min']:.3f}-"
            f"{r['speed_max']:.3f} m/s): holding beta_c at the border, "
            f"F = {self.hl.state.speed:.4f} m/s"
        )

    def _close_step(self, tick) -> None:
        st = self.hl.state
        self.log.per_step.append(
            {
                "v_desired": self.sc.demand.of_step(self.step),
                "v_recommended": st.speed,
                "torso": float(st.beta_c[0]),
                "step_length_c": float(st.beta_c[1]),
                "psi": self.critic.s.psi,
                "alpha1": float(self.critic.alpha[0]),
                "alpha2": float(self.critic.alpha[1]),
                "saturated": int(self.step_saturated),
                "disturbed": int(self.step_disturbed),
            }
        )
        self.step = tick.step
        self.step_saturated = st.saturated
        self.step_disturbed = False
        self.t_pred = Gait(self.hl.beta, library=self.gait.library).hzd()["step_time"]


def _progress(i: int, n: int, v: float, v_des: float, tty: bool, width: int = 30) -> str | None:
    """The progress line after step i (a redrawn bar on a terminal, every 10 steps otherwise)."""
    text = f"step {i:4d}/{n}  v = {v:6.3f} m/s  demand = {v_des:6.3f} m/s"
    if tty:
        done = int(width * i / max(n, 1))
        return f"\r[{'#' * done}{'.' * (width - done)}] {text}"
    return f"rabbit: {text}\n" if i % 10 == 0 or i == n else None


def simulate(
    scenario: str | Path | Scenario = "paper-step",
    *,
    gait: str | None = None,
    steps: int | None = None,
    out: Path | None = None,
    progress: bool = True,
    figures: bool = True,
    animation: bool = True,
    animation_steps: tuple[int, int] | None = None,
) -> dict:
    """Run a scenario; write its files into `out` (if given); return the summary dict."""
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    n_steps = steps if steps is not None else sc.steps
    if n_steps < 1:
        raise ScenarioError(f"--steps must be >= 1, got {n_steps}")
    g = Gait.load(gait or sc.gait)
    say = (lambda m: print(m, file=sys.stderr, flush=True)) if progress else (lambda m: None)
    ll = sc.low_level
    options = HybridOptions(
        dt=ll.dt,
        substeps=ll.substeps,
        eps=ll.eps,
        reinit_u_at_impact=ll.reinit_u_at_impact,
        gains=FLBSGains(ll.k, ll.lambda1, ll.lambda2, ll.lambda3),
        torque_limit=sc.torque_limit,
    )
    sim = HybridSimulator(g.M, options, library=g.library)
    reachable = reachable_range(g, sc.knobs, sc.high_level)
    say(
        f"rabbit: scenario {sc.name} on gait '{g.name}' (M = {g.M}), knobs "
        f"{'+'.join(sc.knobs)}, {n_steps} steps; reachable {reachable['speed_min']:.3f}-"
        f"{reachable['speed_max']:.3f} m/s"
    )
    ctl = _Controller(sc, g, ll.dt, reachable, say)
    q0, dq0 = post_impact_orbit_state(g.library, g.beta)
    x0 = sim.initial_state(q0, dq0, g.beta)
    start = time.perf_counter()
    done = {"n": 0}

    tty = sys.stderr.isatty()
    last = {"t": 0.0, "x": 0.0, "vx": 0.0, "start": 0.0}

    def hook(tick, cmd):
        ctl(tick, cmd)
        if progress and tick.step != done["n"]:
            done["n"] = tick.step
            length = last["x"] + last["vx"] * (tick.t_step_start - last["t"])
            v = length / max(tick.t_step_start - last["start"], 1e-9)
            last["start"] = tick.t_step_start
            line = _progress(tick.step, n_steps, v, ctl.sc.demand.of_step(tick.step), tty)
            if line:
                print(line, end="", file=sys.stderr, flush=True)
        last["t"], last["x"], last["vx"] = tick.t, tick.foot_p[0], tick.foot_v[0]

    result = sim.run(x0, g.beta, n_steps=n_steps, hook=hook)
    wall = time.perf_counter() - start
    if progress and tty:
        print(file=sys.stderr)
    ctl._close_step(type("T", (), {"step": len(result.steps)})())
    res = _collect(sc, g, ctl, result, reachable, wall)
    if result.fall is not None:
        f = result.fall
        print(
            f"rabbit: the robot fell at t = {f.time:.3f} s in step {f.step}: {f.cause} "
            f"({f.detail}); results up to the fall are written",
            file=sys.stderr,
        )
    summary = write_all(res, out) if out is not None else summarize(res)
    if out is not None and figures:
        _figures(out, say, animation, animation_steps)
    return summary


def _collect(
    sc: Scenario, g: Gait, ctl: _Controller, result, reachable: dict, wall: float
) -> RunResults:
    rows = []
    for rec, extra in zip(result.steps, ctl.log.per_step):
        rows.append(
            {
                "step": rec.index,
                "t_start": rec.t_start,
                "t_impact": rec.t_impact,
                "step_length": rec.step_length,
                "v_actual": rec.average_speed,
                **extra,
                "peak_abs_u": rec.peak_abs_u,
                "min_normal_force": rec.min_normal_force,
                "max_friction_ratio": rec.max_friction_ratio,
            }
        )
    tr = result.trajectory
    n = len(tr.t)
    lg = ctl.log

    def pad(values, width=None):
        arr = np.array(values, dtype=float)
        if len(arr) == 0:
            arr = np.zeros((0,) if width is None else (0, width))
        if len(arr) < n:
            last = arr[-1:] if len(arr) else np.zeros((1,) + arr.shape[1:])
            arr = np.concatenate([arr, np.repeat(last, n - len(arr), axis=0)])
        return arr[:n]

    stance_x = np.zeros(n)
    offset, k = 0.0, 0
    impacts = [(r.t_impact, r.step_length) for r in result.steps]
    for i, t in enumerate(tr.t):
        while k < len(impacts) and t >= impacts[k][0] - 1e-12:
            offset += impacts[k][1]
            k += 1
        stance_x[i] = offset
    trajectory = {
        "t": np.asarray(tr.t),
        "q": tr.q,
        "dq": tr.dq,
        "u": tr.u,
        "step": np.asarray(tr.step),
        "beta_c": pad(lg.beta_c, 2),
        "psi": pad(lg.psi),
        "alpha": pad(lg.alpha, 2),
        "v_desired": pad(lg.v_des),
        "tau_dist": pad(lg.tau, 4),
        "y_norm": pad(lg.y_norm),
        "stance_foot_x": stance_x,
    }
    fall = None
    if result.fall is not None:
        f = result.fall
        fall = {"time": f.time, "step": f.step, "cause": f.cause, "detail": f.detail}
    d = sc.disturbance
    return RunResults(
        scenario=sc.name,
        gait=g.name,
        knobs=sc.knobs,
        steps=rows,
        trajectory=trajectory,
        reachable=reachable,
        fall=fall,
        wall_time=wall,
        simulated_time=float(tr.t[-1] - tr.t[0]) if n else 0.0,
        demand_kind=sc.demand.kind,
        demand_changes=[list(c) for c in sc.demand.changes],
        disturbance=None
        if d is None
        else {
            "first_step": d.first_step,
            "n_steps": d.n_steps,
            "share": d.share,
            "amplitude": d.amplitude,
        },
    )


def _figures(out: Path, say, animation: bool, steps: tuple[int, int] | None = None) -> None:
    try:
        from . import plots
    except ImportError as exc:  # pragma: no cover - plots ship with the package
        say(f"rabbit: figures skipped ({exc})")
        return
    paths = plots.plot_all(out)
    if animation:
        from .animation import animate

        paths.append(animate(out, steps=steps))
    say("rabbit: figures: " + ", ".join(str(p) for p in paths))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m rabbit.simulate",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    parser.add_argument("--scenario", default="paper-step", help="built-in name or TOML path")
    parser.add_argument("--out", type=Path, required=True, help="output directory")
    parser.add_argument("--steps", type=int, default=None, help="override the number of steps")
    parser.add_argument("--gait", default=None, help="nominal gait (paper, low-torque, path)")
    parser.add_argument("--no-figures", action="store_true")
    parser.add_argument("--no-animation", action="store_true")
    parser.add_argument(
        "--animate-steps",
        type=int,
        nargs=2,
        metavar=("FIRST", "LAST"),
        default=None,
        help="step range of animation.gif (default: 4 mid steps)",
    )
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    args = parser.parse_args(argv)
    try:
        summary = simulate(
            args.scenario,
            gait=args.gait,
            steps=args.steps,
            out=args.out,
            progress=not args.quiet,
            figures=not args.no_figures,
            animation=not args.no_animation,
            animation_steps=tuple(args.animate_steps) if args.animate_steps else None,
        )
    except (ScenarioError, UnknownGaitError) as exc:
        print(f"error: {exc.args[0] if exc.args else exc}", file=sys.stderr)
        return 2
    print(format_summary(summary))
    print(f"results in {args.out}/ (steps.csv, trajectory.npz, summary.json, figures)")
    return 1 if summary["fell"] else 0


if __name__ == "__main__":
    sys.exit(main())
