"""The naive closed loop a user would write without the generated C: SciPy + CasADi's VM.

solve_ivp (RK45 by default) integrates the FLBS closed loop dx/dt = f(x, beta(t)) with the
vector field evaluated by CasADi's interpreter (codegen's rabbit_control_m3_vector_field),
one call per high-level period (10 ms) with an impact event on the swing-foot height
(CasADi's rabbit_swing_foot). At an impact the CasADi impact map relabels the legs and u is
re-initialized to CasADi's u_io, as the project does by default. The high level is the
paper's eq. 28-30 as a user would write it in Python: every update period (10 ms) one
explicit Euler step of the torso knob, dk/dt = (dF/dk)^+ (-alpha1 e - alpha2 S_H), with F and
dF/dk from CasADi's speed_char, beta moving linearly over the period. It does less than the
project's high level (no demand shaping, no validity checks, no critic, no knob follower),
so the ratio against the project is conservative. No fall monitoring.
"""

from __future__ import annotations

import time
from types import SimpleNamespace

import numpy as np


class SolveIvpBaseline:
    def __init__(self, casadi_functions: dict, scenario="paper-step", method="RK45", **tol):
        from scipy.integrate import solve_ivp

        from rabbit.gait import Gait
        from rabbit.knobs import knob_map
        from rabbit.scenario import Scenario, load_scenario
        from rabbit.sim.options import FLBSGains
        from rabbit.sim.orbit_start import post_impact_orbit_state

        self._solve_ivp = solve_ivp
        self.sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
        self.gait = Gait.load(self.sc.gait)
        self.knobs = knob_map(self.gait, self.sc.high_level)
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
        self.speed_char = f["rabbit_gait_m3_speed_char"]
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
        hp = self.sc.high_level
        every = max(1, round(hp.update_period / self.dt))
        period = every * self.dt
        k_c = self.knobs.start().copy()
        hl = {"integral": 0.0}
        cmd = SimpleNamespace(beta=beta0.copy(), dbeta=dbeta.copy(), tau_dist=tau.copy())
        t, x, step, t_step_start = 0.0, x0, 0, 0.0
        speeds, k = [], 0

        def high_level(step_k):
            """eq. 28-30 on the torso knob: the knobs and beta at the end of the period."""
            F, jac, _ = (np.asarray(v, dtype=float) for v in self.speed_char(k_c, beta0))
            F, J = float(F.ravel()[0]), jac.ravel()
            e = F - self.sc.demand.of_step(step_k)
            s_h = e + hp.alpha1 * hl["integral"]
            hl["integral"] += e * period
            if J[0] != 0.0:
                k_c[0] += period * (-hp.alpha1 * e - hp.alpha2 * s_h) / J[0]
            beta_next = np.asarray(self.speed_char(k_c, beta0)[2], dtype=float)
            cmd.dbeta = (beta_next.reshape(cmd.beta.shape, order="F") - cmd.beta) / period

        def tick(t_k, x_k, beta_k, step_k, start_k):
            high_level(step_k)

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
