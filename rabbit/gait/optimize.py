"""Nominal gait optimization (CasADi + IPOPT): free data of an impact-invariant gait.

Decision variables: the pre-impact pose q- (on the guard) and the interior Bezier columns
beta_2..beta_{M-1}; beta_0, beta_1 follow from the invariance map. Minimizes the mean square
torque on the orbit subject to the speed target and contact validity,
with margins on the optimizer's grid; the result is re-checked on the 65-node grid of the
generated margins function before it is accepted. Speed targets far from the start are
reached by continuation in small steps.

The target and result are in rabbit.gait.optimize_target, the NLP in optimize_problem (its
rows in optimize_constraints), the starting points in optimize_start; their public names
are re-exported here.
"""

from __future__ import annotations

import json
from dataclasses import asdict
from pathlib import Path

import casadi as ca
import numpy as np

from rabbit_codegen import zero_dynamics
from rabbit_codegen.constants import decode_violations
from rabbit_codegen.params import ModelParams

from . import optimize_robust
from .model_record import model_record
from .optimize_problem import GaitProblem
from .optimize_start import (
    elevate_degree,
    free_data_vector,
    free_start,
    initial_interior,
    initial_pose,
)
from .optimize_target import TARGETS, GaitOptimizationError, GaitResult, GaitTarget

__all__ = [
    "GAITS_DIR",
    "TARGETS",
    "GaitOptimizationError",
    "GaitProblem",
    "GaitResult",
    "GaitTarget",
    "elevate_degree",
    "free_data_vector",
    "free_start",
    "initial_interior",
    "initial_pose",
    "optimize",
    "solve_at",
    "solve_at_with_duals",
    "near_solver",
    "solve_near",
    "verify",
]

GAITS_DIR = Path(__file__).resolve().parent.parent / "gaits"


_MARGINS: dict[tuple[int, ModelParams], ca.Function] = {}
"""The fine-grid margins function per (degree, model), built on first use."""


def _margins_function(M: int, p: ModelParams) -> ca.Function:
    if (M, p) not in _MARGINS:
        nodes = zero_dynamics.node_functions(M, p)
        B = ca.MX.sym("beta", 4, M + 1)
        lim = ca.MX.sym("limits", 4)
        values, mask, _ = zero_dynamics.margins(B, nodes, lim, zero_dynamics.MARGIN_NODES)
        _MARGINS[M, p] = ca.Function("margins", [B, lim], [values, mask])
    return _MARGINS[M, p]


def verify(beta: np.ndarray, target: GaitTarget, p: ModelParams) -> tuple[dict, list, list]:
    """Margins and verdict on the fine grid of the generated margins function."""
    f = _margins_function(beta.shape[1] - 1, p)
    v, m = f(beta, [target.mu, target.min_normal_force, target.min_clearance_mid, 150.0])
    failures, warnings = decode_violations(int(m))
    values = dict(zip(zero_dynamics.MARGIN_NAMES, np.array(v).ravel().tolist()))
    if target.robust_torque > 0:  # the torque box on the same 65 nodes, full mu and F_min
        fn, fr = optimize_robust.check(beta, target, p)
        values |= {"robust_torque_normal_margin": fn, "robust_torque_friction_margin": fr}
        if min(fn, fr) < 0:
            failures = [*failures, "robust_torque"]
    return values, failures, warnings


def solve_at(
    prob: GaitProblem,
    z: np.ndarray,
    speed: float,
    what: str,
    *,
    z_ref: np.ndarray | None = None,
    verbose: bool = False,
) -> np.ndarray:
    """The elastic solve from z (always feasible), then the hard solve from its result; a
    leftover slack or a failed hard solve raises GaitOptimizationError naming `what`."""
    return solve_at_with_duals(prob, z, speed, what, z_ref=z_ref, verbose=verbose)[0]


def solve_at_with_duals(
    prob: GaitProblem,
    z: np.ndarray,
    speed: float,
    what: str,
    *,
    z_ref: np.ndarray | None = None,
    verbose: bool = False,
) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]]:
    """solve_at, also returning the multipliers (lam_g, lam_x) of the solution."""
    z2, slack, est = prob.solve_elastic(z, speed, verbose=verbose, z_ref=z_ref)
    if slack > 1e-5:
        viol = sorted(prob.violations(z2, speed).items(), key=lambda kv: -kv[1])
        binding = ", ".join(f"{k} {v:.3g}" for k, v in viol[:3] if v > 1e-6) or "none"
        raise GaitOptimizationError(
            f"{what}: no feasible gait at {speed} m/s (slack {slack:.3g}; violated: {binding})"
        )
    z3, st = prob.solve(z2, speed, verbose=verbose, z_ref=z_ref, duals=_duals(est))
    if not st["success"]:  # the warm start failed: the cold hard solve decides
        z3, st = prob.solve(z2, speed, verbose=verbose, z_ref=z_ref)
    if not st["success"]:
        raise GaitOptimizationError(f"{what} at {speed} m/s: {st['return_status']}")
    return z3, _duals(st)


NEAR_MAX_ITER = 50
"""Iterations a warm-started solve (solve_near) may take before the elastic route decides:
it takes 4-32 where the start is near (RABBIT's and rabbit-uniform's families), but from a
start near another local optimum it can wander for hundreds (600 at 1.55 m/s on
rabbit-uniform: 58 s, where the elastic route takes 6 s)."""


def near_solver(prob: GaitProblem):
    """Build (once) the solver of solve_near: the hard NLP, warm-started."""
    return prob._solver("hard", False, NEAR_MAX_ITER, warm=True)


def solve_near(
    prob: GaitProblem,
    z: np.ndarray,
    duals: tuple[np.ndarray, np.ndarray],
    speed: float,
    *,
    z_ref: np.ndarray,
) -> tuple[np.ndarray, tuple[np.ndarray, np.ndarray]] | None:
    """The hard NLP warm-started at a neighbouring solution's primal-dual point (z, duals):
    5-15 iterations when z solves the same NLP with another
    proximity reference (a smoothing sweep), 6-18 (up to 32) for the next rung of RABBIT's
    ladder, 0.05 or 0.1 m/s away. (z, duals) of the solution, or None where IPOPT does not
    succeed from there within NEAR_MAX_ITER iterations (solve_at's elastic route decides)."""
    near_solver(prob)
    z3, st = prob.solve(z, speed, z_ref=z_ref, duals=duals, max_iter=NEAR_MAX_ITER)
    return (z3, _duals(st)) if st["success"] else None


def _duals(stats: dict) -> tuple[np.ndarray, np.ndarray]:
    return stats["lam_g"], stats["lam_x"]


def _continue_to(prob: GaitProblem, z, speed: float, name: str, verbose: bool, log):
    """One continuation stage: the feasible optimum at an intermediate speed."""
    z3 = solve_at(prob, z, speed, f"{name}: continuation", verbose=verbose)
    log(f"[{name}]   continuation: {speed:.3f} m/s")
    return z3


def optimize(target: GaitTarget, *, verbose: bool = False, log=print) -> GaitResult:
    """Phase 1 (a shape with an orbit), elastic solve (always feasible), hard solve, fine check."""
    prob = GaitProblem(target)
    if target.start_from:
        path = GAITS_DIR / f"{target.start_from}.json"
        start = np.array(json.loads(path.read_text())["beta"])
        log(f"[{target.name}] start: gait '{target.start_from}' raised to degree {target.M}")
        z1 = free_data_vector(elevate_degree(start, target.M))
    else:
        log(f"[{target.name}] phase 1: a shape with a periodic orbit")
        z1, st = prob.find_start(free_start(target, prob.p), verbose=verbose)
        if not st["success"]:
            raise GaitOptimizationError(f"{target.name}: phase 1 failed ({st['return_status']})")
    log(f"[{target.name}]   found one at {float(prob.speed_fn(z1)):.3f} m/s; elastic solve")
    for v in target.speed_path:
        z1 = _continue_to(prob, z1, v, target.name, verbose, log)
    z2, slack, st = prob.solve_elastic(z1, target.speed, verbose=verbose)
    viol = {k: v for k, v in prob.violations(z2, target.speed).items() if v > 1e-6}
    if slack > 1e-5 or viol:
        raise GaitOptimizationError(
            f"{target.name}: no feasible gait found (elastic slack {slack:.3g}); "
            f"remaining violations: {viol}"
        )
    log(f"[{target.name}]   feasible; final solve")
    z3, st = prob.solve(z2, target.speed, verbose=verbose, duals=_duals(st))
    if not st["success"]:  # the warm start failed: the cold hard solve decides
        z3, st = prob.solve(z2, target.speed, verbose=verbose)
    if not st["success"]:
        raise GaitOptimizationError(f"{target.name}: IPOPT {st['return_status']}")
    beta = np.array(prob.beta_fn(z3))
    margins, failures, warnings = verify(beta, target, prob.p)
    if failures:
        raise GaitOptimizationError(
            f"{target.name}: optimum fails the fine-grid check: {failures}; margins {margins}"
        )
    speed = float(prob.speed_fn(z3))
    log(
        f"[{target.name}]   valid: {speed:.6f} m/s, step {margins['step_length']:.3f} m, "
        f"peak torque {margins['peak_torque']:.1f} N m, warnings {warnings or 'none'}"
    )
    return GaitResult(
        name=target.name,
        M=target.M,
        beta=beta.tolist(),
        target=asdict(target),
        speed=speed,
        step_length=margins["step_length"],
        step_time=margins["step_time"],
        delta2=margins["delta2"],
        peak_torque=margins["peak_torque"],
        margins=margins,
        valid=True,
        violations=warnings,
        solver={
            "ipopt_status": st["return_status"],
            "iterations": int(st["iter_count"]),
            "casadi": ca.__version__,
        },
        model=model_record(prob.p) | {"source": str(target.model)},
    )
