"""The naive closed loop a user would write without the generated C: SciPy + CasADi's VM.

solve_ivp (RK45 by default) integrates the FLBS closed loop dx/dt = f(x, beta(t)) with the
vector field evaluated by CasADi's interpreter (codegen's rabbit_control_m3_vector_field),
one call per high-level period (10 ms) with an impact event on the swing-foot height
(CasADi's rabbit_swing_foot). At an impact the CasADi impact map relabels the legs and u is
re-initialized to CasADi's u_io, as the project does by default. The high level and the
critic are the project's own Python (rabbit.simulate's hook, the same code as in the
project's run) at the same rates: the high level every update period, the critic on every
1 ms tick, fed from solve_ivp's samples on the tick grid. No fall monitoring.
"""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np


class SolveIvpBaseline:
    def __init__(self, casadi_functions: dict, scenario="paper-step", method="RK45", **tol):
        from scipy.integrate import solve_ivp

        from rabbit.gait import Gait
        from rabbit.hybrid import FLBSGains, post_impact_orbit_state
        from rabbit.knobs import knob_map
        from rabbit.scenario import Scenario, load_scenario

        try:
            from rabbit.supervisor import Supervisor, reachable_range
        except ImportError as exc:  # the hook is private to rabbit.simulate
            raise RuntimeError(
                f"bench/baseline.py reuses rabbit.supervisor.Supervisor, which moved: {exc}"
            ) from exc
        self._solve_ivp = solve_ivp
        self._Supervisor = Supervisor
        self.sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self.gait = Gait.load(self.sc.gait)
        self.knobs = knob_map(self.gait, self.sc.high_level)
        self.reachable = reachable_range(self.knobs, self.sc.knobs, self.sc.high_level)
        if self.gait.M != 3:
            raise RuntimeError(f"the baseline is written for M = 3, gait has M = {self.gait.M}")
        ll = self.sc.low_level
        self.dt = ll.dt
        self.gains = FLBSGains(ll.k, ll.lambda1, ll.lambda2, ll.lambda3).as_vector()
        limit = self.sc.torque_limit
        self.opts = np.array([ll.eps, 0.0 if limit is None else float(limit)])
        f = casadi_functions
        self.vf = f["rabbit_control_m3_vector_field"]
        self.foot = f["rabbit_swing_foot"]
        self.impact = f["rabbit_impact_map"]
        self.u_io = f["rabbit_control_m3_u_io"]
        self.method = method
        self.tol = {"rtol": 1e-6, "atol": 1e-8, **tol}
        self.q0, self.dq0 = post_impact_orbit_state(self.gait.library, self.gait.beta)
        self.reinit = ll.reinit_u_at_impact

    def run(self, n_steps: int) -> dict:
        """n_steps of the scenario; wall time, simulated time, per-step speeds, evaluations."""
        vf, gains, opts = self.vf, self.gains, self.opts
        counter = {"rhs": 0}
        beta0 = self.gait.beta
        dbeta = np.zeros_like(beta0)
        tau = np.zeros(4)
        seg = {"t0": 0.0, "beta": beta0.copy()}

        def rhs(t, x):
            counter["rhs"] += 1
            beta_t = seg["beta"] + dbeta * (t - seg["t0"])
            return np.asarray(vf(x, beta_t, dbeta, gains, tau, opts)[0]).ravel()

        def foot_height(t, x):
            return float(self.foot(x[0:5], x[5:10])[0][1])

        foot_height.terminal = True
        foot_height.direction = -1

        start = time.perf_counter()
        x0 = np.concatenate(
            [
                self.q0,
                self.dq0,
                np.asarray(self.u_io(self.q0, self.dq0, beta0, dbeta, gains)).ravel(),
            ]
        )
        ctl = self._Supervisor(self.sc, self.knobs, self.dt, self.reachable, lambda msg: None)
        cmd = SimpleNamespace(beta=beta0.copy(), dbeta=dbeta.copy(), tau_dist=tau.copy())
        every = ctl.every
        t, x, step, t_step_start = 0.0, x0, 0, 0.0
        speeds, k = [], 0

        def tick(t_k, x_k, beta_k, step_k, start_k):
            out = vf(x_k, beta_k, dbeta, gains, tau, opts)
            y, dy = np.asarray(out[1]).ravel(), np.asarray(out[2]).ravel()
            foot_p, foot_v = (np.asarray(v).ravel() for v in self.foot(x_k[0:5], x_k[5:10]))
            ctl(
                SimpleNamespace(
                    t=t_k,
                    step=step_k,
                    t_step_start=start_k,
                    x=x_k,
                    y=y,
                    dy=dy,
                    foot_p=foot_p,
                    foot_v=foot_v,
                    impact=False,
                ),
                cmd,
            )

        while step < n_steps:
            # the high level updates cmd.beta and cmd.dbeta at this tick
            tick(t, x, cmd.beta, step, t_step_start)
            seg["t0"], seg["beta"] = t, cmd.beta.copy()
            dbeta[...] = cmd.dbeta
            t_end = (k + every) * self.dt
            grid = [(k + j) * self.dt for j in range(1, every + 1)]
            samples = []  # (t, x, beta, step, step start) on the tick grid
            t_a, x_a = t, x
            while True:
                sol = self._solve_ivp(
                    rhs,
                    (t_a, t_end),
                    x_a,
                    method=self.method,
                    t_eval=[g for g in grid if g > t_a + 1e-12],
                    events=foot_height,
                    **self.tol,
                )
                for j, tj in enumerate(sol.t):
                    beta_j = seg["beta"] + dbeta * (tj - seg["t0"])
                    samples.append((tj, sol.y[:, j], beta_j, step, t_step_start))
                if sol.status != 1 or len(sol.t_events[0]) == 0:
                    break
                t_imp, x_m = float(sol.t_events[0][0]), sol.y_events[0][0]
                foot_x = float(self.foot(x_m[0:5], x_m[5:10])[0][0])
                beta_m = seg["beta"] + dbeta * (t_imp - seg["t0"])
                qp, dqp = (np.asarray(v).ravel() for v in self.impact(x_m[0:5], x_m[5:10])[:2])
                if self.reinit:
                    up = np.asarray(self.u_io(qp, dqp, beta_m, dbeta, gains)).ravel()
                else:
                    up = x_m[10:14]
                speeds.append(foot_x / (t_imp - t_step_start))
                step, t_step_start = step + 1, t_imp
                # continue the period from the impact with beta(t) unchanged
                seg["t0"], seg["beta"] = t_imp, beta_m
                t_a, x_a = t_imp, np.concatenate([qp, dqp, up])
                if step >= n_steps:
                    t, x = t_imp, x_a
                    break
            if step >= n_steps:
                break
            for sample in samples[:-1]:  # ticks inside the period: the critic only
                tick(*sample)
            t, x = samples[-1][0], samples[-1][1]
            cmd.beta = seg["beta"] + dbeta * (t - seg["t0"])
            k += every
        wall = time.perf_counter() - start
        return {
            "wall_time": wall,
            "simulated_time": t,
            "speeds": speeds,
            "rhs_evaluations": counter["rhs"],
        }
