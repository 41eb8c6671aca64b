"""Nominal gait optimization (CasADi + IPOPT): free data of an impact-invariant gait.

Decision variables: the pre-impact pose q- (on the guard) and the interior Bezier columns
beta_2..beta_{M-1}; beta_0, beta_1 follow from the invariance map. Minimizes the mean square
torque on the orbit subject to the speed target and contact validity,
with margins on the optimizer's grid; the result is re-checked on the 65-node grid of the
generated margins function before it is accepted. Speed targets far from the start are
reached by continuation in small steps.
"""

from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import casadi as ca
import numpy as np

from codegen import characterization, vhc, zero_dynamics
from codegen.model_calls import model_calls
from codegen.params import ModelParams, load_model
from codegen.quadrature import integration_matrix

ZETA_START = 20.0
HARD_GROUPS = ("guard", "torso", "step")
GROUP_SCALES = {
    "speed": 0.05,
    "delta2": 0.05,
    "W_minus": 10.0,
    "zeta": 10.0,
    "clearance": 0.01,
    "clearance_mid": 0.01,
    "normal_force": 50.0,
    "friction": 50.0,
    "robust_normal_force": 50.0,
    "robust_friction": 50.0,
    "impulse": 1.0,
    "impulse_friction": 1.0,
    "liftoff": 0.05,
    "transversal": 0.05,
    "torque": 50.0,
    "phase_span": 0.1,
    "hip_height": 0.02,
    "knee": 0.05,
    "shape": 0.1,
}
GAITS_DIR = Path(__file__).resolve().parent.parent / "gaits"


@dataclass(frozen=True)
class GaitTarget:
    """What a nominal gait must achieve; None leaves a quantity free."""

    name: str
    M: int = 3
    speed: float = 1.0  # [m/s]
    torso: float | None = 1.65  # torso angle at impact [rad]
    torso_range: tuple[float, float] | None = None  # bounds when torso is None [rad]
    step_length: float | None = 0.7  # [m]
    torque_limit: float = 150.0  # peak |u| [N m]
    mu: float = 0.7
    min_normal_force: float = 20.0  # [N]
    min_clearance_mid: float = 0.01  # [m]
    # margins kept on the optimizer's coarser grid, so the fine-grid check passes
    mu_margin: float = 0.05
    stance_friction_max: float | None = None  # tighter bound on |F_x/F_y| at the nominal
    force_margin: float = 10.0
    clearance_margin: float = 0.01
    delta2_max: float = 0.9
    min_hip_height: float = 0.65  # at impact [m]; rules out deep-crouch optima
    knee_bend_min: float = 0.05  # [rad], on every Bezier coefficient (convex hull)
    leg_deviation: float = 1.0  # max |beta_k - linear interpolation of the end columns| [rad]
    torso_deviation: float = 0.4  # the same for the torso row [rad]
    nodes: int = 24
    continuation_step: float = 0.1  # [m/s]
    start_from: str | None = None  # a committed gait to degree-elevate as the start
    speed_path: tuple[float, ...] = ()  # intermediate speeds of a continuation [m/s]
    proximity: float = 0.0  # weight of |z - z_ref|^2 in the cost (gait families)
    robust_speed: float = 0.0  # contact limits also at (1 +- robust_speed) x the orbit speed
    model: str = "rabbit"


@dataclass
class GaitResult:
    name: str
    M: int
    beta: list
    target: dict
    speed: float
    step_length: float
    step_time: float
    delta2: float
    peak_torque: float
    margins: dict
    valid: bool
    violations: list
    solver: dict = field(default_factory=dict)

    def write(self, path: Path) -> None:
        path.write_text(json.dumps(asdict(self), indent=2) + "\n")


def initial_pose(p: ModelParams, step: float, torso: float, hip_height: float) -> np.ndarray:
    hip = ca.DM([0.5 * step, hip_height])
    q1, q2 = characterization.leg_inverse_kinematics(ca.DM([0, 0]), hip, 1, p)
    q5, q4 = characterization.leg_inverse_kinematics(ca.DM([step, 0]), hip, 1, p)
    return np.array([float(q1), float(q2), torso, float(q4), float(q5)])


def initial_interior(q_minus: np.ndarray, M: int, swing_lift: float = 0.35) -> np.ndarray:
    """Columns between the post- and pre-impact poses, swing knee bent mid-step."""
    beta0 = np.array([q_minus[3], q_minus[2], q_minus[1], q_minus[0]])
    betaM = q_minus[1:5]
    cols = []
    for k in range(2, M):
        s = k / M
        col = (1 - s) * beta0 + s * betaM
        col[3] += swing_lift * 4 * s * (1 - s)
        cols.append(col)
    return np.array(cols).T


def _ipopt(verbose: bool, max_iter: int, tol: float) -> dict:
    return {
        "ipopt.print_level": 5 if verbose else 0,
        "print_time": False,
        "ipopt.max_iter": max_iter,
        "ipopt.tol": tol,
    }


class GaitProblem:
    """The NLP for one target, built once; solve() can be called from any start."""

    def __init__(self, target: GaitTarget):
        self.t = target
        self.p = load_model(target.model)
        M = target.M
        self.nodes = zero_dynamics.node_functions(M, self.p)
        z = ca.MX.sym("z", 5 + 4 * (M - 2))
        q_minus = z[:5]
        interior = ca.reshape(z[5:], 4, M - 2)
        qs = ca.SX.sym("q", 5)
        ins = ca.SX.sym("i", 4, M - 2)
        self.invariant = ca.Function(
            "inv", [qs, ins], [vhc.invariant_coefficients(qs, ins, self.p)]
        )
        beta = self.invariant(q_minus, interior)
        hzd = zero_dynamics.hzd_quantities(beta, self.nodes, zero_dynamics.SPEED_NODES)
        prof = zero_dynamics.orbit_profile(beta, self.nodes, target.nodes)
        ph = prof["hzd"]
        g, lbg, ubg = [], [], []

        groups: list[str] = []

        def add(expr, lo, hi, name=""):
            g.append(ca.vec(expr))
            n = g[-1].shape[0]
            lbg.extend([lo] * n)
            ubg.extend([hi] * n)
            groups.extend([name or f"g{len(g)}"] * n)

        hip, foot = model_calls(self.p).joints(q_minus)
        add(foot[1], 0, 0, "guard")
        add(hip[1], target.min_hip_height, math.inf, "hip_height")
        add(hzd["speed"], target.speed, target.speed, "speed")
        self._speed_index = len(lbg) - 1
        if target.torso is not None:
            add(q_minus[2], target.torso, target.torso, "torso")
        elif target.torso_range is not None:
            add(q_minus[2], *target.torso_range, "torso_range")
        if target.step_length is not None:
            add(foot[0], target.step_length, target.step_length, "step")
        else:
            add(foot[0], 0.25, 0.9, "step")
        add(hzd["delta2"], 0.01, target.delta2_max, "delta2")
        add(ph["W_minus"], 1.0, math.inf, "W_minus")
        add(ph["zeta"], 5.0, math.inf, "zeta")
        N = target.nodes
        sig = (
            np.asarray(prof["sigma"]).ravel()
            if not isinstance(prof["sigma"], ca.DM)
            else np.array(prof["sigma"]).ravel()
        )
        interior_idx = [j for j in range(N + 1) if 0 < sig[j] < 1]
        mid_idx = [j for j in range(N + 1) if 0.25 <= sig[j] <= 0.75]
        fy, fx = prof["fy"], prof["fx"]
        add(prof["foot_y"][interior_idx], 0.0, math.inf, "clearance")
        add(
            prof["foot_y"][mid_idx],
            target.min_clearance_mid + target.clearance_margin,
            math.inf,
            "clearance_mid",
        )
        add(fy, target.min_normal_force + target.force_margin, math.inf, "normal_force")
        mu = target.mu - target.mu_margin
        mu_stance = min(mu, target.stance_friction_max or mu)
        add(mu_stance * fy - fx, 0, math.inf, "friction")
        add(mu_stance * fy + fx, 0, math.inf, "friction")
        if target.robust_speed > 0:
            # Off the orbit, on the manifold: a speed (1 + e) times the orbit's is zeta times
            # (1 + e)^2. The reaction is affine in zeta (q'' is), and the cone is linear in
            # the reaction, so holding it at both ends holds it over the whole interval.
            sig_row = ca.DM(sig).T
            for factor in ((1 + target.robust_speed) ** 2, (1 - target.robust_speed) ** 2):
                _, _, rfx, rfy, _ = self.nodes.orbit.map(N + 1)(
                    sig_row, beta, factor * ph["zeta"].T
                )
                add(rfy, target.min_normal_force, math.inf, "robust_normal_force")
                add(mu * rfy - rfx, 0, math.inf, "robust_friction")
                add(mu * rfy + rfx, 0, math.inf, "robust_friction")
        imp = ph["impulse"]
        add(imp[1], 0.0, math.inf, "impulse")
        add(mu * imp[1] - imp[0], 0, math.inf, "impulse_friction")
        add(mu * imp[1] + imp[0], 0, math.inf, "impulse_friction")
        add(ph["liftoff"][1], 0.02, math.inf, "liftoff")
        add(ph["foot_vy"], -math.inf, -0.05, "transversal")
        add(prof["torque"], -target.torque_limit, target.torque_limit, "torque")
        theta_plus, theta_minus = vhc.phase_limits(beta)
        add(theta_minus - theta_plus, 0.1, math.inf, "phase_span")
        for k in range(M + 1):
            theta_k = theta_plus + k / M * (theta_minus - theta_plus)
            add(theta_k - beta[0, k], target.knee_bend_min, math.inf, "knee")
            add(beta[3, k] - beta[2, k], target.knee_bend_min, math.inf, "knee")
        for k in range(1, M):
            deviation = beta[:, k] - ((1 - k / M) * beta[:, 0] + (k / M) * beta[:, M])
            width = ca.DM(
                [
                    target.leg_deviation,
                    target.torso_deviation,
                    target.leg_deviation,
                    target.leg_deviation,
                ]
            )
            add(deviation + width, 0, math.inf, "shape")
            add(width - deviation, 0, math.inf, "shape")
        w = integration_matrix(N)[N, :]
        effort = ca.sum2(ca.DM(w).T * ca.sum1(prof["torque"] ** 2))
        z_ref = ca.MX.sym("z_ref", z.shape[0])
        cost = effort / 100.0 + target.proximity * ca.sumsqr(z - z_ref)
        self.nlp = {"x": z, "p": z_ref, "f": cost, "g": ca.vertcat(*g)}
        self.lbg, self.ubg = lbg, ubg
        self.groups = groups
        self.g_fn = ca.Function("g", [z], [ca.vertcat(*g)])
        # Elastic version: every soft row may be violated at a price (always feasible).
        scale = np.array([GROUP_SCALES.get(name, 0.1) for name in groups])
        soft = np.array([name not in HARD_GROUPS for name in groups])
        n_soft = int(soft.sum())
        slack = ca.MX.sym("s", 2 * n_soft)
        rho = ca.MX.sym("rho")
        spread = np.zeros((len(groups), n_soft))
        spread[np.flatnonzero(soft), np.arange(n_soft)] = scale[soft]
        relaxed = ca.vertcat(*g) + ca.DM(spread) @ (slack[:n_soft] - slack[n_soft:])
        self.elastic = {
            "x": ca.vertcat(z, slack),
            "p": ca.vertcat(rho, z_ref),
            "f": cost + rho * ca.sum1(slack),
            "g": relaxed,
        }
        self.n_slack = 2 * n_soft
        # Phase 1 (no square roots): a shape whose orbit exists, dtheta/dt > 0 throughout.
        g1 = [
            foot[1],
            q_minus[2] - (target.torso if target.torso is not None else q_minus[2]),
            foot[0] - (target.step_length if target.step_length is not None else foot[0]),
            hzd["delta2"],
            hzd["W_minus"],
            hzd["zeta"],
            prof["foot_y"][mid_idx].T,
        ]
        lb1 = (
            [0, 0, 0, 0.01, 1.0]
            + [ZETA_START] * (zero_dynamics.SPEED_NODES + 1)
            + [0.02] * len(mid_idx)
        )
        ub1 = (
            [0, 0, 0, target.delta2_max, math.inf]
            + [math.inf] * (zero_dynamics.SPEED_NODES + 1)
            + [math.inf] * len(mid_idx)
        )
        for k in range(M + 1):
            theta_k = theta_plus + k / M * (theta_minus - theta_plus)
            g1 += [theta_k - beta[0, k], beta[3, k] - beta[2, k]]
            lb1 += [target.knee_bend_min] * 2
            ub1 += [math.inf] * 2
        g1.append(theta_minus - theta_plus)
        lb1.append(0.1)
        ub1.append(math.inf)
        self.z0_param = ca.MX.sym("z0", z.shape[0])
        self.phase1 = {
            "x": z,
            "p": self.z0_param,
            "f": ca.sumsqr(z - self.z0_param),
            "g": ca.vertcat(*g1),
        }
        self.lbg1, self.ubg1 = lb1, ub1
        self.beta_fn = ca.Function("beta", [z], [beta])
        self.speed_fn = ca.Function("speed", [z], [hzd["speed"]])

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
        solver = ca.nlpsol(
            "start",
            "ipopt",
            self.phase1,
            {"ipopt.print_level": 5 if verbose else 0, "print_time": False, "ipopt.max_iter": 500},
        )
        sol = solver(x0=z0, p=z0, lbg=self.lbg1, ubg=self.ubg1)
        return np.array(sol["x"]).ravel(), solver.stats()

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
        z_ref: the reference of the proximity term (default z0)."""
        lbg, ubg = self._bounds(speed)
        solver = ca.nlpsol(
            "gait_elastic", "ipopt", self.elastic, _ipopt(verbose, max_iter, tol=1e-8)
        )
        x0 = np.concatenate([z0, np.zeros(self.n_slack)])
        lbx = np.concatenate([-np.inf * np.ones(len(z0)), np.zeros(self.n_slack)])
        ref = z0 if z_ref is None else z_ref
        sol = solver(x0=x0, p=np.concatenate([[rho], ref]), lbg=lbg, ubg=ubg, lbx=lbx)
        x = np.array(sol["x"]).ravel()
        return x[: len(z0)], float(np.sum(x[len(z0) :])), solver.stats()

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
    ):
        """The hard NLP from z0 (a feasible start, e.g. from solve_elastic); z_ref: the
        reference of the proximity term (default z0)."""
        lbg, ubg = self._bounds(speed)
        solver = ca.nlpsol(
            "gait",
            "ipopt",
            self.nlp,
            {**_ipopt(verbose, max_iter, tol=1e-9), "ipopt.acceptable_tol": 1e-6},
        )
        sol = solver(x0=z0, p=z0 if z_ref is None else z_ref, lbg=lbg, ubg=ubg)
        stats = solver.stats()
        return np.array(sol["x"]).ravel(), stats


def elevate_degree(beta: np.ndarray, M: int) -> np.ndarray:
    """The same Bezier curves written with degree M >= the current one (exact)."""
    beta = np.asarray(beta, dtype=float)
    while beta.shape[1] - 1 < M:
        n = beta.shape[1] - 1
        out = np.empty((beta.shape[0], n + 2))
        out[:, 0], out[:, -1] = beta[:, 0], beta[:, -1]
        for i in range(1, n + 1):
            a = i / (n + 1)
            out[:, i] = a * beta[:, i - 1] + (1 - a) * beta[:, i]
        beta = out
    return beta


def free_data_vector(beta: np.ndarray) -> np.ndarray:
    M = beta.shape[1] - 1
    q_minus = np.concatenate([[beta[3, 0]], beta[:, M]])
    return np.concatenate([q_minus, beta[:, 2:M].ravel(order="F")])


def free_start(target: GaitTarget, p: ModelParams) -> np.ndarray:
    step = target.step_length or 0.5
    torso = target.torso if target.torso is not None else 1.65
    q = initial_pose(p, step, torso, hip_height=0.74 if step <= 0.6 else 0.70)
    return np.concatenate([q, initial_interior(q, target.M).ravel(order="F")])


TARGETS = {
    # M = 3 cannot hold the paper's start point under 150 N m: the bound is
    # raised and the peak torque is reported as a warning by the margins.
    # Stance friction is held well below mu at the nominal point so the torso knob has room.
    "paper": GaitTarget(
        "paper",
        M=3,
        speed=1.0,
        torso=1.65,
        step_length=0.7,
        torque_limit=1500.0,
        stance_friction_max=0.4,
    ),
    "low-torque": GaitTarget(
        "low-torque",
        M=5,
        speed=1.0,
        torso=1.65,
        step_length=0.7,
        torque_limit=150.0,
        start_from="paper",
        stance_friction_max=0.4,
    ),
    # The far end of the "pace" knob (docs/gaits.md): as fast as the contact limits allow at
    # the same torso angle, step length free, reached by continuation from low-torque.
    "fast": GaitTarget(
        "fast",
        M=5,
        speed=1.7,
        torso=1.65,
        step_length=None,
        torque_limit=150.0,
        start_from="low-torque",
        speed_path=(1.15, 1.3, 1.45, 1.6),
    ),
}


class GaitOptimizationError(RuntimeError):
    """IPOPT did not reach a valid gait; nothing is written."""


def verify(beta: np.ndarray, target: GaitTarget, p: ModelParams) -> tuple[dict, list, list]:
    """Margins and verdict on the fine grid of the generated margins function."""
    M = beta.shape[1] - 1
    nodes = zero_dynamics.node_functions(M, p)
    B = ca.MX.sym("beta", 4, M + 1)
    lim = ca.MX.sym("limits", 4)
    values, mask, _ = zero_dynamics.margins(B, nodes, lim, zero_dynamics.MARGIN_NODES)
    f = ca.Function("margins", [B, lim], [values, mask])
    v, m = f(beta, [target.mu, target.min_normal_force, target.min_clearance_mid, 150.0])
    failures, warnings = zero_dynamics.decode_violations(int(m))
    return dict(zip(zero_dynamics.MARGIN_NAMES, np.array(v).ravel().tolist())), failures, warnings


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
    z2, slack, _ = prob.solve_elastic(z, speed, verbose=verbose, z_ref=z_ref)
    if slack > 1e-5:
        raise GaitOptimizationError(f"{what}: no feasible gait at {speed} m/s (slack {slack:.3g})")
    z3, st = prob.solve(z2, speed, verbose=verbose, z_ref=z_ref)
    if not st["success"]:
        raise GaitOptimizationError(f"{what} at {speed} m/s: {st['return_status']}")
    return z3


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
    )
