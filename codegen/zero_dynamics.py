"""Hybrid zero dynamics, the speed map F(beta) and the validity margins (SPEC section 5).

On the manifold q = Phi(theta): xi1 = theta, xi2 = 1^T D(q) dq = I(theta) dtheta/dt,
dxi2/dt = kappa2(theta) = -1^T G(Phi(theta)), so with zeta = xi2^2 / 2:

    zeta(theta) = zeta+ + W(theta),   W(theta) = int_{theta+}^{theta} I(s) kappa2(s) ds
    zeta+ = delta^2 zeta-,            delta = 1^T D(q+) dq+ / 1^T D(q-) dq-
    zeta- = W(theta-) / (1 - delta^2)                    (fixed point of the Poincare map)
    T_I = int_{theta+}^{theta-} I(theta) / xi2(theta) dtheta,   F(beta) = step length / T_I

All integrals use the Chebyshev-Lobatto quadrature of codegen.quadrature on sigma, so F,
the margins and their Jacobians are plain CasADi expressions that emit as C.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from . import dynamics, vhc
from .model_calls import model_calls
from .params import ModelParams
from .quadrature import integration_matrix, lobatto_nodes

SPEED_NODES = 32
MARGIN_NODES = 64

MARGIN_NAMES = (
    "delta2",
    "zeta_minus",
    "min_zeta",
    "min_theta_dot",
    "min_clearance",
    "min_clearance_mid",
    "min_normal_force",
    "max_friction_ratio",
    "impulse_friction_ratio",
    "impulse_normal",
    "liftoff_vy",
    "impact_foot_vy",
    "peak_torque",
    "invariance_error",
    "impact_height",
    "step_length",
    "step_time",
)
"""Margins along the orbit (SI units; ratios dimensionless); see MARGIN_DOCS."""

MARGIN_DOCS = {
    "delta2": "delta^2, the Poincare contraction per step; 0 < delta^2 < 1 for stability",
    "zeta_minus": "xi2^2/2 just before impact on the orbit [(kg m^2/s)^2]; > 0",
    "min_zeta": "min over the step of xi2^2/2; > 0 means dtheta/dt never reaches zero",
    "min_theta_dot": "min dtheta/dt over the step [rad/s]",
    "min_clearance": "min swing-foot height on the open step (0, 1) [m]; >= 0",
    "min_clearance_mid": "min swing-foot height for sigma in [0.25, 0.75] [m]",
    "min_normal_force": "min stance normal force over the step [N]",
    "max_friction_ratio": "max |F_x / F_y| on the stance foot over the step",
    "impulse_friction_ratio": "|F_x / F_y| of the impact impulse",
    "impulse_normal": "vertical impact impulse [N s]; > 0",
    "liftoff_vy": "vertical velocity of the old stance foot after impact [m/s]; >= 0",
    "impact_foot_vy": "vertical swing-foot velocity at impact [m/s]; < 0 (transversal)",
    "peak_torque": "max |u_i| over the step on the orbit [N m]",
    "invariance_error": "max violation of y = 0, dy = 0 right after impact",
    "impact_height": "|y| of the swing foot at the pre-impact pose [m]; 0 on the guard",
    "step_length": "x of the swing foot at impact [m]",
    "step_time": "duration of single support [s]",
}

LIMIT_NAMES = ("mu", "min_normal_force", "min_clearance_mid", "torque_limit")
DEFAULT_LIMITS = (0.7, 20.0, 0.01, 150.0)
LIMIT_DOCS = "(mu [-], min normal force [N], min mid-step clearance [m], reference torque [N m])"

REASONS = (
    ("no_fixed_point", "W(theta-) <= 0: the step does not return energy, no periodic orbit"),
    ("delta2_ge_1", "delta^2 >= 1: the impact does not contract, the orbit is unstable"),
    ("theta_dot_zero", "dtheta/dt reaches zero (or theta- <= theta+): the robot falls back"),
    ("foot_scuffs", "the swing foot goes below the ground or too low mid-step"),
    ("normal_force", "the stance normal force (or the impact impulse) is below its limit"),
    ("friction", "a friction ratio (stance or impact) exceeds mu"),
    ("no_liftoff", "the old stance foot does not lift off after impact"),
    (
        "not_transversal",
        "the pre-impact pose is off the ground, behind the stance foot, or the foot moves up",
    ),
    ("not_invariant", "beta is not impact invariant: y, dy jump away from zero at impact"),
    ("torque_above_limit", "peak torque above the reference limit (warning, not a failure)"),
)
"""Bit k of the violation mask means REASONS[k]; the last one is a warning."""

WARNING_BITS = 1 << (len(REASONS) - 1)
INVARIANCE_TOL = 1e-8
GUARD_TOL = 1e-9


@dataclass(frozen=True)
class NodeFunctions:
    """SX functions of one node sigma of a gait beta, mapped over quadrature nodes."""

    zero_dynamics: ca.Function  # (sigma, beta) -> (theta, I, kappa2)
    orbit: ca.Function  # (sigma, beta, zeta) -> (theta_dot, foot_y, F_x, F_y, u[4])
    impact: ca.Function  # beta -> (delta2, step_length, impulse, liftoff, foot_vy, inv_err)


def node_functions(M: int, p: ModelParams) -> NodeFunctions:
    s = ca.SX.sym("sigma")
    beta = ca.SX.sym("beta", 4, M + 1)
    zeta = ca.SX.sym("zeta")
    theta_plus, theta_minus = vhc.phase_limits(beta)
    theta = theta_plus + s * (theta_minus - theta_plus)
    calls = model_calls(p)
    q, dphi, ddphi = vhc.manifold(theta, beta)
    D = calls.mass_matrix(q)
    ones = ca.DM.ones(1, 5)
    inertia = ones @ D @ dphi
    kappa2 = -ones @ calls.gravity(q)
    zd = ca.Function("zd_node", [s, beta], [theta, inertia, kappa2])

    # On the orbit: dtheta = xi2 / I, ddtheta = kappa2 / I - 2 zeta I' / I^3.
    dinertia = ca.jacobian(inertia, s) / vhc.phase_span(theta_plus, theta_minus)
    theta_dot = ca.sqrt(2 * ca.fmax(zeta, 1e-12)) / inertia
    theta_ddot = kappa2 / inertia - 2 * zeta * dinertia / inertia**3
    dq = dphi * theta_dot
    ddq = ddphi * theta_dot**2 + dphi * theta_ddot
    torque = ca.solve(
        ca.DM(dynamics.input_matrix().T @ dynamics.input_matrix()),
        ca.DM(dynamics.input_matrix().T) @ (D @ ddq + calls.bias(q, dq)),
    )
    grf = calls.stance_force(q, dq, ddq)
    foot_y = calls.swing_foot(q, dq)[0][1]
    orbit = ca.Function("orbit_node", [s, beta, zeta], [theta_dot, foot_y, grf[0], grf[1], torque])

    # Impact at the end of the step, per unit dtheta- (delta does not depend on its size).
    q_minus, dphi_minus, _ = vhc.manifold(theta_minus, beta)
    q_plus, dq_plus, impulse, liftoff = calls.impact(q_minus, dphi_minus)
    xi_minus = ones @ calls.mass_matrix(q_minus) @ dphi_minus
    xi_plus = ones @ calls.mass_matrix(q_plus) @ dq_plus
    delta = xi_plus / xi_minus
    foot, foot_v = calls.swing_foot(q_minus, dphi_minus)
    h0, dh0, _ = vhc.desired(theta_plus, beta, clip=False)
    inv_err = ca.mmax(
        ca.vertcat(
            ca.fabs(q_plus[0] - theta_plus),
            ca.fabs(q_plus[1:5] - h0),
            ca.fabs(dq_plus[1:5] - dh0 * dq_plus[0]) / ca.fmax(ca.fabs(dq_plus[0]), 1e-12),
        )
    )
    impact_fn = ca.Function(
        "impact_node",
        [beta],
        [delta**2, foot, impulse, liftoff, foot_v[1], inv_err, xi_minus],
    )
    return NodeFunctions(zd, orbit, impact_fn)


def _map_nodes(fn: ca.Function, N: int, *args):
    sigma = ca.DM(lobatto_nodes(N)).T
    return fn.map(N + 1)(sigma, *args)


def hzd_quantities(beta, nodes: NodeFunctions, N: int = SPEED_NODES) -> dict:
    """Symbolic (MX) fixed point, step time and speed of the HZD orbit of beta."""
    theta_plus, theta_minus = vhc.phase_limits(beta)
    span = vhc.phase_span(theta_plus, theta_minus)
    _, inertia, kappa2 = _map_nodes(nodes.zero_dynamics, N, beta)
    S = ca.DM(integration_matrix(N))
    W = span * (S @ (inertia * kappa2).T)
    delta2, foot, impulse, liftoff, foot_vy, inv_err, xi_minus = nodes.impact(beta)
    step_length = foot[0]
    zeta_minus = W[N] / ca.fmax(1 - delta2, 1e-9)
    zeta = delta2 * zeta_minus + W
    xi2 = ca.sqrt(2 * ca.fmax(zeta, 1e-12))
    step_time = span * (S[N, :] @ (inertia.T / xi2))
    speed = step_length / ca.fmax(step_time, 1e-9)
    return {
        "speed": speed,
        "step_time": step_time,
        "step_length": step_length,
        "delta2": delta2,
        "zeta_minus": zeta_minus,
        "W_minus": W[N],
        "zeta": zeta,
        "min_inertia": ca.mmin(inertia),
        "impulse": impulse,
        "liftoff": liftoff,
        "foot_vy": foot_vy * ca.sqrt(2 * ca.fmax(zeta_minus, 0)) / xi_minus,
        "invariance_error": inv_err,
        "impact_height": ca.fabs(foot[1]),
    }


def orbit_profile(beta, nodes: NodeFunctions, N: int = MARGIN_NODES) -> dict:
    """Per-node arrays along the orbit on N + 1 Chebyshev-Lobatto nodes (MX, row vectors)."""
    hzd = hzd_quantities(beta, nodes, N)
    sigma = ca.DM(lobatto_nodes(N)).T
    theta, _, _ = nodes.zero_dynamics.map(N + 1)(sigma, beta)
    theta_dot, foot_y, fx, fy, torque = nodes.orbit.map(N + 1)(sigma, beta, hzd["zeta"].T)
    return {
        "hzd": hzd,
        "sigma": sigma,
        "theta": theta,
        "theta_dot": theta_dot,
        "foot_y": foot_y,
        "fx": fx,
        "fy": fy,
        "torque": torque,
    }


def margins(beta, nodes: NodeFunctions, limits, N: int = MARGIN_NODES):
    """(margin vector in MARGIN_NAMES order, violation bitmask) for beta (MX)."""
    prof = orbit_profile(beta, nodes, N)
    hzd = prof["hzd"]
    sig = lobatto_nodes(N)
    interior = [j for j in range(N + 1) if 0.0 < sig[j] < 1.0]
    mid = [j for j in range(N + 1) if 0.25 <= sig[j] <= 0.75]
    foot_y = prof["foot_y"]
    fy = prof["fy"]
    ratio = ca.fabs(prof["fx"]) / ca.fmax(fy, 1e-6)
    impulse = hzd["impulse"]
    values = {
        "delta2": hzd["delta2"],
        "zeta_minus": hzd["zeta_minus"],
        "min_zeta": ca.mmin(hzd["zeta"]),
        "min_theta_dot": ca.mmin(prof["theta_dot"]),
        "min_clearance": ca.mmin(foot_y[interior]),
        "min_clearance_mid": ca.mmin(foot_y[mid]),
        "min_normal_force": ca.mmin(fy),
        "max_friction_ratio": ca.mmax(ratio),
        "impulse_friction_ratio": ca.fabs(impulse[0]) / ca.fmax(impulse[1], 1e-9),
        "impulse_normal": impulse[1],
        "liftoff_vy": hzd["liftoff"][1],
        "impact_foot_vy": hzd["foot_vy"],
        "peak_torque": ca.mmax(ca.fabs(prof["torque"])),
        "invariance_error": hzd["invariance_error"],
        "impact_height": hzd["impact_height"],
        "step_length": hzd["step_length"],
        "step_time": hzd["step_time"],
    }
    mu, fn_min, clear_min, torque_limit = (limits[i] for i in range(4))
    theta_plus, theta_minus = vhc.phase_limits(beta)
    conditions = [
        hzd["W_minus"] <= 0,
        hzd["delta2"] >= 1,
        ca.logic_or(
            ca.logic_or(values["min_zeta"] <= 0, hzd["min_inertia"] <= 0), theta_minus <= theta_plus
        ),
        ca.logic_or(values["min_clearance"] < 0, values["min_clearance_mid"] < clear_min),
        ca.logic_or(values["min_normal_force"] < fn_min, values["impulse_normal"] <= 0),
        ca.logic_or(values["max_friction_ratio"] > mu, values["impulse_friction_ratio"] > mu),
        values["liftoff_vy"] < 0,
        ca.logic_or(
            ca.logic_or(values["impact_foot_vy"] >= 0, values["step_length"] <= 0),
            values["impact_height"] > GUARD_TOL,
        ),
        values["invariance_error"] > INVARIANCE_TOL,
        values["peak_torque"] > torque_limit,
    ]
    mask = 0
    for k, c in enumerate(conditions):
        mask = mask + (2**k) * c
    return ca.vertcat(*[values[n] for n in MARGIN_NAMES]), mask, prof


def decode_violations(mask: int) -> tuple[list[str], list[str]]:
    """(failure reasons, warnings) named in a violation bitmask."""
    failures, warnings = [], []
    for k, (name, _) in enumerate(REASONS):
        if int(mask) >> k & 1:
            (warnings if (1 << k) & WARNING_BITS else failures).append(name)
    return failures, warnings


def as_matrix(beta_flat: np.ndarray, M: int) -> np.ndarray:
    """4 x (M+1) from the column-major flat layout of the generated C."""
    return np.asarray(beta_flat, dtype=float).reshape((4, M + 1), order="F")
