"""Hybrid zero dynamics, the speed map F(beta) and the validity margins (docs/gaits.md).

On the manifold q = Phi(theta): xi1 = theta, xi2 = 1^T D(q) dq = I(theta) dtheta/dt,
dxi2/dt = kappa2(theta) = -1^T G(Phi(theta)), so with zeta = xi2^2 / 2:

    zeta(theta) = zeta+ + W(theta),   W(theta) = int_{theta+}^{theta} I(s) kappa2(s) ds
    zeta+ = delta^2 zeta-,            delta = 1^T D(q+) dq+ / 1^T D(q-) dq-
    zeta- = W(theta-) / (1 - delta^2)                    (fixed point of the Poincare map)
    T_I = int_{theta+}^{theta-} I(theta) / xi2(theta) dtheta,   F(beta) = step length / T_I

The speed map (speed_core: F, dF/dbeta and the fixed point, behind rabbit_gait_m<M>_speed,
_hzd and _speed_char) uses the sausage-mapped Gauss-Legendre rule of rabbit_codegen.quadrature on
SPEED_GAUSS_NODES nodes (see that module for the accuracy/cost measurements), in a form built
for cost: on the manifold 1^T D(q) v = sum_l v_l (d_l + sum_{k != l} c_kl cos(q_k - q_l)) and
-1^T G(q) = -sum_k g_k cos(q_k) with constants (c, d, g) read off the model (chain_constants,
checked against the model's D and G), and delta from the conservation of the angular
momentum about the impact point (the first five rows of the impact equations, no linear
solve). dF/dbeta is CasADi's reverse-mode AD of that one SX expression.

The margins and the orbit profile (hzd_quantities, orbit_profile, margins) keep the
Chebyshev-Lobatto rule on MARGIN_NODES + 1 nodes, where the checks need a dense grid with
the endpoints; the gait optimizer keeps SPEED_NODES Chebyshev intervals for its collocation.
All of it is plain CasADi expressions that emit as C.
"""

from __future__ import annotations

from dataclasses import dataclass
from fractions import Fraction
from functools import cache
from math import comb

import casadi as ca
import numpy as np

from . import dynamics, impact, kinematics, vhc
from .constants import (  # noqa: F401 (the verdict's names live in constants, re-exported)
    DEFAULT_LIMITS,
    LIMIT_DOCS,
    LIMIT_NAMES,
    MARGIN_DOCS,
    MARGIN_NAMES,
    REASONS,
    WARNING_BITS,
)
from .model_calls import model_calls
from .params import ModelParams
from .quadrature import SAUSAGE_DEGREE, integration_matrix, lobatto_nodes, mapped_gauss

SPEED_NODES = 32
"""Chebyshev intervals of hzd_quantities' default (the gait optimizer's collocation grid)."""
SPEED_GAUSS_NODES = 22
"""Nodes of the sausage-mapped Gauss-Legendre rule of the emitted speed map (speed_core)."""
MARGIN_NODES = 64
SPEED_CORE_OUTPUTS = (
    "speed",
    "jac",
    "step_time",
    "step_length",
    "delta2",
    "zeta_minus",
    "W_minus",
)

INVARIANCE_TOL = 1e-8
GUARD_TOL = 1e-9


@dataclass(frozen=True)
class NodeFunctions:
    """SX functions of one node sigma of a gait beta, mapped over quadrature nodes."""

    zero_dynamics: ca.Function  # (sigma, beta) -> (theta, I, kappa2)
    orbit: ca.Function  # (sigma, beta, zeta) -> (theta_dot, foot_y, F_x, F_y, u[4])
    impact: ca.Function  # beta -> (delta2, step_length, impulse, liftoff, foot_vy, inv_err)


@cache
def node_functions(M: int, p: ModelParams) -> NodeFunctions:
    """The node functions of degree M for model p, built once (0.05-0.08 s)."""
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
    # An MX graph: the model's impact map stays one shared call (one copy in the C).
    beta = ca.MX.sym("beta", 4, M + 1)
    theta_plus, theta_minus = vhc.phase_limits(beta)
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


# ---------------------------------------------------------------- the speed map (emitted)


@cache
def chain_constants(p: ModelParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(c (5x5), d (5), g (5)) with, for any q and v,

        1^T D(q) v = sum_l v_l (d_l + sum_{k != l} c_kl cos(q_k - q_l)),
        -1^T G(q) = -sum_k g_k cos(q_k).

    Every link COM is r_i = sum_k a_ik e(q_k), e(a) = (-cos a, sin a)
    (rabbit_codegen.kinematics), so
    D_kl = c_kl cos(q_k - q_l) (+ I_k on the diagonal, + the reflected rotor inertia, whose
    columns sum to zero) with c = A^T diag(m) A, and G_k = g_0 (m^T A)_k cos(q_k). A is read
    off the kinematics (d r_i,y / d q_k at q = 0); the identities are checked against the
    model's D and G at random poses, so a model they do not hold for fails at generation.
    """
    q = ca.SX.sym("q", 5)
    com_y = ca.vertcat(*[com[1] for com in kinematics.link_coms(q, p)])
    A = np.array(ca.Function("a", [q], [ca.jacobian(com_y, q)])(np.zeros(5)))
    c, d, g = _exact_chain_sums(
        A, kinematics.link_masses(p), kinematics.link_inertias(p), p.gravity
    )
    calls = model_calls(p)
    rng = np.random.default_rng(0)
    for _ in range(8):
        qq, v = rng.uniform(-np.pi, np.pi, 5), rng.uniform(-2.0, 2.0, 5)
        cosd = np.cos(qq[:, None] - qq[None, :])
        fast = v @ (d + (c * cosd).sum(axis=0) - np.diag(c))
        ref = float(np.ones(5) @ np.array(calls.mass_matrix(qq)) @ v)
        g_ref = -float(np.sum(np.array(calls.gravity(qq))))
        g_fast = -float(g @ np.cos(qq))
        if abs(fast - ref) > 1e-12 * max(1.0, abs(ref)) or abs(g_fast - g_ref) > 1e-12 * max(
            1.0, abs(g_ref)
        ):
            raise AssertionError("chain_constants do not reproduce 1^T D v and 1^T G")
    return c, d, g


def _exact_chain_sums(A: np.ndarray, masses, inertias, gravity: float):
    """c = A^T diag(m) A, d = diag(c) + I, g = g_0 m^T A, each entry summed exactly (rationals)
    and rounded once, so the emitted constants do not depend on the BLAS kernel."""
    F = [[Fraction(float(v)) for v in row] for row in A]
    m = [Fraction(float(v)) for v in masses]
    n_links, n = len(F), len(F[0])
    c_exact = [
        [sum(F[i][k] * m[i] * F[i][l] for i in range(n_links)) for l in range(n)] for k in range(n)
    ]
    c = np.array([[float(v) for v in row] for row in c_exact])
    d = np.array([float(c_exact[k][k] + Fraction(float(inertias[k]))) for k in range(n)])
    g0 = Fraction(float(gravity))
    g = np.array([float(g0 * sum(m[i] * F[i][k] for i in range(n_links))) for k in range(n)])
    return c, d, g


def _momentum_and_gravity(q: list, v: list, p: ModelParams, rate=1):
    """(I = 1^T D(q) (1, rate v_2..5), kappa2 = -1^T G(q)) by chain_constants (q, v: lists of
    5 SX, v[0] = 1 is not used; rate multiplies the sum once instead of each v_l)."""
    c, d, g = chain_constants(p)
    cs = [ca.cos(x) for x in q]
    sn = [ca.sin(x) for x in q]
    col = [float(d[l]) for l in range(5)]
    for k in range(5):
        for l in range(k + 1, 5):
            if c[k, l] != 0.0:
                term = float(c[k, l]) * (cs[k] * cs[l] + sn[k] * sn[l])
                col[k] = col[k] + term
                col[l] = col[l] + term
    moving = 0
    for l in range(1, 5):
        moving = moving + v[l] * col[l]
    inertia = col[0] + rate * moving
    kappa2 = 0
    for k in range(5):
        kappa2 = kappa2 - float(g[k]) * cs[k]
    return inertia, kappa2


@cache
def _xi_plus_function(p: ModelParams) -> ca.Function:
    """(q-, dq-) -> 1^T D(q+) dq+: the angular momentum about the new stance foot after impact.

    The impulse acts on the swing foot only, so the first five rows of the impact equations
    (rabbit_codegen.impact: D_e dq_e+ - E^T F = D_e dq_e-, E = [0 I_2]) conserve the momenta of the
    five angles about the swing foot: 1^T D(q+) dq+ = 1^T D_e[:5, :] (dq-, J_sw dq-) (the
    relabeling maps the robot pinned at the swing foot onto the model, and 1^T R = 1^T).
    """
    q = ca.SX.sym("q", 5)
    dq = ca.SX.sym("dq", 5)
    De = impact.extended_mass_matrix(q, p)
    J = ca.jacobian(kinematics.swing_foot(q, p), q)
    xi = ca.DM.ones(1, 5) @ De[:5, :] @ ca.vertcat(dq, J @ dq)
    return ca.Function("xi_plus", [q, dq], [xi])


def bernstein_matrices(M: int, sigma: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """((M+1) x n, (M+1) x n): Bernstein basis b_k = C(M, k) s^k (1 - s)^(M-k) of degree M and
    its d/ds = M (b^{M-1}_{k-1} - b^{M-1}_k) at the nodes sigma, each entry exact in rationals
    and rounded once (numpy's vectorized power is not the same in the last bit on every CPU)."""
    s = [Fraction(float(v)) for v in np.asarray(sigma, dtype=float)]

    def basis(n: int, k: int, x: Fraction) -> Fraction:
        return comb(n, k) * x**k * (1 - x) ** (n - k) if 0 <= k <= n else Fraction(0)

    B = np.array([[float(basis(M, k, x)) for x in s] for k in range(M + 1)])
    dB = np.array(
        [
            [float(M * (basis(M - 1, k - 1, x) - basis(M - 1, k, x))) for x in s]
            for k in range(M + 1)
        ]
    )
    return B, dB


def _dot(constants, terms):
    out = 0
    for c, t in zip(constants, terms, strict=True):
        out = out + float(c) * t
    return out


def _bezier_on_symmetric_nodes(beta, sigma: np.ndarray) -> tuple[list, list]:
    """(h(sigma_j), dh/ds(sigma_j)) for nodes with sigma_{n-1-j} = 1 - sigma_j, as lists of
    4x1 SX: b_k(1 - s) = b_{M-k}(s) and b_k'(1 - s) = -b_{M-k}'(s), so with
    u_k = beta_k + beta_{M-k}, w_k = beta_k - beta_{M-k} each pair of nodes shares its products:
    h(s), h(1 - s) = (E +- O)/2, E = sum u_k (b_k + b_{M-k}), O = sum w_k (b_k - b_{M-k})."""
    M = beta.shape[1] - 1
    n = sigma.size
    B, dB = bernstein_matrices(M, sigma)
    pairs = [k for k in range(M + 1) if k < M - k]
    middle = M // 2 if M % 2 == 0 else None
    u = {k: beta[:, k] + beta[:, M - k] for k in pairs}
    w = {k: beta[:, k] - beta[:, M - k] for k in pairs}
    H, dH = [None] * n, [None] * n
    for j in range(n // 2):
        even = _dot([(B[k, j] + B[M - k, j]) / 2 for k in pairs], [u[k] for k in pairs])
        odd = _dot([(B[k, j] - B[M - k, j]) / 2 for k in pairs], [w[k] for k in pairs])
        d_even = _dot([(dB[k, j] - dB[M - k, j]) / 2 for k in pairs], [w[k] for k in pairs])
        d_odd = _dot([(dB[k, j] + dB[M - k, j]) / 2 for k in pairs], [u[k] for k in pairs])
        if middle is not None:
            even = even + float(B[middle, j]) * beta[:, middle]
            d_odd = d_odd + float(dB[middle, j]) * beta[:, middle]
        H[j], H[n - 1 - j] = even + odd, even - odd
        dH[j], dH[n - 1 - j] = d_even + d_odd, d_even - d_odd
    return H, dH


@cache
def speed_core(
    M: int, p: ModelParams, n: int = SPEED_GAUSS_NODES, degree: int = SAUSAGE_DEGREE
) -> ca.Function:
    """SX Function beta -> SPEED_CORE_OUTPUTS: F, dF/dbeta (1 x 4(M+1), flat column-major beta,
    reverse-mode AD), T_I, step length, delta^2, zeta-, W(theta-), on the n-node
    sausage-mapped Gauss-Legendre rule (degree 1: plain Gauss-Legendre)."""
    if n % 2:
        raise ValueError(f"speed_core pairs the symmetric nodes: n must be even, got {n}")
    sigma, weights, S = mapped_gauss(n, degree)
    beta = ca.SX.sym("beta", 4, M + 1)
    theta_plus, theta_minus = vhc.phase_limits(beta)
    span = vhc.phase_span(theta_plus, theta_minus)
    H, dH = _bezier_on_symmetric_nodes(beta, sigma)
    rate = 1 / span  # dsigma/dtheta
    inertia, work = [], []
    for j in range(n):
        theta = theta_plus + float(sigma[j]) * (theta_minus - theta_plus)
        q = [theta] + [H[j][i] for i in range(4)]
        v = [1] + [dH[j][i] for i in range(4)]
        I_j, kappa2_j = _momentum_and_gravity(q, v, p, rate)
        inertia.append(I_j)
        work.append(I_j * kappa2_j)
    half = n // 2
    # W at the nodes with the symmetric cumulative matrix: for sigma_j' = 1 - sigma_j,
    # W(sigma_j') = W(1) - (reflected integral), so each pair costs n, not 2n, products.
    plus = [work[i] + work[n - 1 - i] for i in range(half)]
    minus = [work[i] - work[n - 1 - i] for i in range(half)]
    W_minus = span * _dot(weights[:half], plus)
    W = [None] * n
    for j in range(half):
        a = _dot((S[j, :half] + S[j, ::-1][:half]) / 2, plus)
        b = _dot((S[j, :half] - S[j, ::-1][:half]) / 2, minus)
        W[j] = span * (a + b)
        W[n - 1 - j] = W_minus - span * (a - b)

    # pre-impact state per unit dtheta: sigma = 1, q- = (theta-, beta_M),
    # dh/ds = M (beta_M - beta_M-1)
    q_minus = ca.vertcat(theta_minus, beta[:, M])
    dh_minus = M * (beta[:, M] - beta[:, M - 1])
    dphi_minus = ca.vertcat(1, dh_minus * rate)
    xi_minus, _ = _momentum_and_gravity(
        [q_minus[i] for i in range(5)], [1] + [dh_minus[i] for i in range(4)], p, rate
    )
    delta2 = (_xi_plus_function(p)(q_minus, dphi_minus) / xi_minus) ** 2
    step_length = kinematics.swing_foot(q_minus, p)[0]
    zeta_minus = W_minus / ca.fmax(1 - delta2, 1e-9)
    dt = [inertia[j] / ca.sqrt(2 * ca.fmax(delta2 * zeta_minus + W[j], 1e-12)) for j in range(n)]
    step_time = span * _dot(weights[:half], [dt[j] + dt[n - 1 - j] for j in range(half)])
    speed = step_length / ca.fmax(step_time, 1e-9)
    return ca.Function(
        f"rabbit_speed_core_m{M}",
        [beta],
        [speed, ca.jacobian(speed, beta), step_time, step_length, delta2, zeta_minus, W_minus],
        ["beta"],
        list(SPEED_CORE_OUTPUTS),
        {"cse": True},
    )


# ---------------------------------------------------------------- margins and orbit profile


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
