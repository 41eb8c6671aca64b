"""The nominal gait NLP (CasADi + IPOPT) for one GaitTarget, built once: the hard problem,
its elastic relaxation and the phase-1 start search, with their solves."""

from __future__ import annotations

import casadi as ca
import numpy as np

from rabbit_codegen import vhc, zero_dynamics
from rabbit_codegen.model_files import load_model_file
from rabbit_codegen.quadrature import integration_matrix

from .optimize_constraints import elastic_nlp, gait_rows, phase1_rows
from .optimize_hessian import derivatives
from .optimize_target import GaitTarget

WARM_START = {
    "ipopt.warm_start_init_point": "yes",
    "ipopt.mu_init": 1e-6,
    "ipopt.warm_start_bound_push": 1e-9,
    "ipopt.warm_start_mult_bound_push": 1e-9,
    "ipopt.warm_start_slack_bound_push": 1e-9,
}
"""IPOPT options of a start at a (nearly) optimal primal-dual point."""


def _ipopt(verbose: bool, max_iter: int, tol: float) -> dict:
    return {
        "ipopt.print_level": 5 if verbose else 0,
        "print_time": False,
        "ipopt.max_iter": max_iter,
        "ipopt.tol": tol,
    }


class GaitProblem:
    """The NLP for one target, built once; solve() can be called from any start.

    Decision variables z: the pre-impact pose q- (on the guard) and the interior Bezier
    columns beta_2..beta_{M-1}; beta_0, beta_1 follow from the invariance map. The cost is
    the mean square torque on the orbit (plus `proximity` times |z - z_ref|^2).
    """

    def __init__(self, target: GaitTarget):
        self.t = target
        self.p = load_model_file(target.model)
        M = target.M
        self.nodes = zero_dynamics.node_functions(M, self.p)
        z = ca.MX.sym("z", 5 + 4 * (M - 2))
        q_minus = z[:5]
        qs = ca.SX.sym("q", 5)
        ins = ca.SX.sym("i", 4, M - 2)
        self.invariant = ca.Function(
            "inv", [qs, ins], [vhc.invariant_coefficients(qs, ins, self.p)]
        )
        z_ref = ca.MX.sym("z_ref", z.shape[0])
        cost, rows, beta, hzd, prof = self._expressions(self.nodes, z, z_ref)
        g = rows.expr()
        self.nlp = {"x": z, "p": z_ref, "f": cost, "g": g}
        self.lbg, self.ubg = rows.lbg, rows.ubg
        self.groups = rows.groups
        self.g_fn = ca.Function("g", [z], [g])
        self.elastic, self.n_slack = elastic_nlp(rows, g, z, z_ref, cost)
        g1, self.lbg1, self.ubg1 = phase1_rows(target, self.p, q_minus, beta, hzd, prof)
        self.z0_param = ca.MX.sym("z0", z.shape[0])
        self.phase1 = {
            "x": z,
            "p": self.z0_param,
            "f": ca.sumsqr(z - self.z0_param),
            "g": ca.vertcat(*g1),
        }
        self.beta_fn = ca.Function("beta", [z], [beta])
        self.speed_fn = ca.Function("speed", [z], [hzd["speed"]])
        self._solvers: dict[tuple, ca.Function] = {}
        self._derivs: dict[str, dict[str, ca.Function]] = {}

    def _expressions(self, nodes, z, z_ref) -> tuple:
        """(cost, rows, beta, hzd, prof) of the NLP at the symbols z, z_ref, its node
        functions `nodes` (the real ones, or optimize_hessian's stand-ins)."""
        target = self.t
        M, N = target.M, target.nodes
        q_minus = z[:5]
        beta = self.invariant(q_minus, ca.reshape(z[5:], 4, M - 2))
        hzd = zero_dynamics.hzd_quantities(beta, nodes, zero_dynamics.SPEED_NODES)
        prof = zero_dynamics.orbit_profile(beta, nodes, N)
        rows, self._speed_index = gait_rows(target, self.p, nodes, q_minus, beta, hzd, prof)
        w = integration_matrix(N)[N, :]
        effort = ca.sum2(ca.DM(w).T * ca.sum1(prof["torque"] ** 2))
        cost = effort / 100.0 + target.proximity * ca.sumsqr(z - z_ref)
        return cost, rows, beta, hzd, prof

    def _derivatives(self, kind: str) -> dict[str, ca.Function]:
        """IPOPT's exact derivatives (`jac_g`, `hess_lag`) of the hard NLP ("hard") or of
        the elastic one ("elastic"), from per-node SX derivatives (optimize_hessian), built
        once for both: the slacks enter the elastic NLP linearly, so its Hessian is the
        hard one's in z, zero elsewhere, and its Jacobian the hard one's beside a constant."""
        if "hard" not in self._derivs:
            x, p = self.nlp["x"], self.nlp["p"]

            def build(nodes):
                cost, rows, *_ = self._expressions(nodes, x, p)
                return cost, rows.expr()

            jac, hess = derivatives(self.nodes, self.p, x, p, self.nlp["g"], build)
            self._derivs["hard"] = {"jac_g": jac, "hess_lag": hess}
        if kind == "elastic" and kind not in self._derivs:
            hard = self._derivs["hard"]
            x, p, g = self.elastic["x"], self.elastic["p"], self.elastic["g"]
            nz = self.nlp["x"].shape[0]
            lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.shape[0])
            h = hard["hess_lag"](x[:nz], p[1:], lam_f, lam_g)
            h = ca.diagcat(h, ca.MX(self.n_slack, self.n_slack))
            _, jz = hard["jac_g"](x[:nz], p[1:])
            slack = x.primitives()[1]
            j = ca.horzcat(jz, ca.jacobian(g, slack))  # the slacks' columns: constant
            self._derivs["elastic"] = {
                "jac_g": ca.Function("gait_jac_e", [x, p], [g, j]),
                "hess_lag": ca.Function("gait_hess_e", [x, p, lam_f, lam_g], [h]),
            }
        return self._derivs[kind]

    def violations(self, z: np.ndarray, speed: float) -> dict[str, float]:
        """Largest violation of each constraint group at z (diagnostics)."""
        gv = np.array(self.g_fn(z)).ravel()
        lb, ub = (np.array(b, dtype=float) for b in self._bounds(speed))
        viol = np.maximum(lb - gv, 0) + np.maximum(gv - ub, 0)
        out: dict[str, float] = {}
        for name, v in zip(self.groups, viol):
            out[name] = max(out.get(name, 0.0), float(v))
        return out

    def find_start(self, z0: np.ndarray, *, verbose: bool = False):
        """Phase 1: nearest shape to z0 with a periodic orbit and zeta >= ZETA_START."""
        x, p = self.phase1["x"], self.phase1["p"]

        def build(nodes):
            _, _, beta, hzd, prof = self._expressions(nodes, x, p)
            g1, _, _ = phase1_rows(self.t, self.p, x[:5], beta, hzd, prof)
            return ca.sumsqr(x - p), ca.vertcat(*g1)

        jac, hess = derivatives(self.nodes, self.p, x, p, self.phase1["g"], build)
        opts = {"ipopt.print_level": 5 if verbose else 0, "print_time": False}
        opts |= {"ipopt.max_iter": 500, "jac_g": jac, "hess_lag": hess}
        solver = ca.nlpsol("start", "ipopt", self.phase1, opts)
        sol = solver(x0=z0, p=z0, lbg=self.lbg1, ubg=self.ubg1)
        return np.array(sol["x"]).ravel(), solver.stats()

    def _solver(self, kind: str, verbose: bool, max_iter: int, warm: bool = False):
        """The IPOPT solver of `kind` ("elastic" or "hard"), built once per option set on
        the exact derivatives of _derivatives (built once for all, about 0.5 s). The
        SX-expanded NLP (CasADi's `expand`) took 9 s to build and had slower iterations."""
        key = (kind, verbose, max_iter, warm)
        if key not in self._solvers:
            if kind == "elastic":
                opts = _ipopt(verbose, max_iter, tol=1e-8)
                nlp = self.elastic
            else:
                opts = {**_ipopt(verbose, max_iter, tol=1e-9), "ipopt.acceptable_tol": 1e-6}
                nlp = self.nlp
            if warm:
                opts.update(WARM_START)
            opts.update(self._derivatives(kind))
            self._solvers[key] = ca.nlpsol(f"gait_{kind}", "ipopt", nlp, opts)
        return self._solvers[key]

    def solve_elastic(
        self,
        z0: np.ndarray,
        speed: float,
        rho: float = 100.0,
        *,
        max_iter: int = 400,
        verbose: bool = False,
        z_ref: np.ndarray | None = None,
    ):
        """Minimize effort + rho * (scaled constraint violation); feasible from any start.
        z_ref: the reference of the proximity term (default z0). The stats carry the
        solution's multipliers (`lam_g`, `lam_x` of z) for a warm-started hard solve."""
        lbg, ubg = self._bounds(speed)
        solver = self._solver("elastic", verbose, max_iter)
        x0 = np.concatenate([z0, np.zeros(self.n_slack)])
        lbx = np.concatenate([-np.inf * np.ones(len(z0)), np.zeros(self.n_slack)])
        ref = z0 if z_ref is None else z_ref
        sol = solver(x0=x0, p=np.concatenate([[rho], ref]), lbg=lbg, ubg=ubg, lbx=lbx)
        x = np.array(sol["x"]).ravel()
        stats = dict(solver.stats())
        stats["lam_g"] = np.array(sol["lam_g"]).ravel()
        stats["lam_x"] = np.array(sol["lam_x"]).ravel()[: len(z0)]
        return x[: len(z0)], float(np.sum(x[len(z0) :])), stats

    def _bounds(self, speed: float) -> tuple[list, list]:
        """The constraint bounds with the speed row set to `speed`."""
        lbg, ubg = list(self.lbg), list(self.ubg)
        lbg[self._speed_index] = ubg[self._speed_index] = speed
        return lbg, ubg

    def solve(
        self,
        z0: np.ndarray,
        speed: float,
        *,
        max_iter: int = 600,
        verbose: bool = False,
        z_ref: np.ndarray | None = None,
        duals: tuple[np.ndarray, np.ndarray] | None = None,
    ):
        """The hard NLP from z0 (a feasible start, e.g. from solve_elastic); z_ref: the
        reference of the proximity term (default z0). duals = (lam_g, lam_x) of the elastic
        solution at z0: a warm start (IPOPT's barrier starts small, at the multipliers),
        which finishes in a few iterations instead of twenty. The stats carry the solution's
        multipliers (`lam_g`, `lam_x`)."""
        lbg, ubg = self._bounds(speed)
        warm = duals is not None
        solver = self._solver("hard", verbose, max_iter, warm)
        kw = {"lam_g0": duals[0], "lam_x0": duals[1]} if warm else {}
        sol = solver(x0=z0, p=z0 if z_ref is None else z_ref, lbg=lbg, ubg=ubg, **kw)
        stats = dict(solver.stats())
        stats["lam_g"] = np.array(sol["lam_g"]).ravel()
        stats["lam_x"] = np.array(sol["lam_x"]).ravel()
        return np.array(sol["x"]).ravel(), stats
