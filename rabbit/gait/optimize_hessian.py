"""The exact Hessian of the gait NLP's Lagrangian from per-node SX Hessians (GaitProblem).

CasADi's MX Hessian differentiates every mapped node function forward over reverse in the
directions of z (80 ms a call at M = 5 and 24 intervals, most of an IPOPT iteration). Here
the NLP's expressions are built a second time with every node call linearized in the node's
local variables u (the pose q, Phi', Phi'' on the manifold; and zeta on the orbit: 9 and 14
of them), y_j = y0_j + J_j (u_j - u0_j), (y0, J) the node's value and Jacobian at u0 = u(z):
the MX Hessian of that Lagrangian carries everything but the nodes' own curvature, which
comes back as T_j' H_j T_j, H_j the SX Hessian of mu_j' P(u_j), mu_j the node's adjoint and
T_j = du_j/dz: the total chain rule, exact. The impact map, the invariance map and the rows
stay in the MX graph. P is zero_dynamics.node_functions' formulas written in u.
"""

from __future__ import annotations

from collections.abc import Callable
from functools import cache

import casadi as ca

from rabbit_codegen import bezier, dynamics, vhc
from rabbit_codegen.model_calls import model_calls
from rabbit_codegen.params import ModelParams

Build = Callable[[object], tuple]
"""nodes -> (cost, g) of the NLP built on those node functions."""

KINDS = ("zero_dynamics", "orbit")


@cache
def _basis(M: int) -> ca.Function:
    """s -> the Bernstein basis of degree M and its first two derivatives at s."""
    s = ca.SX.sym("s")
    return ca.Function("basis", [s], list(bezier.bezier_with_derivatives(ca.SX.eye(M + 1), s)))


def _state(beta, sigma: ca.DM):
    """u = (q, Phi'[1:], Phi''[1:]) at the nodes sigma (a row) of the gait beta (MX,
    13 x n), as zero_dynamics.node_functions has them: linear maps of beta over the span."""
    B, dB, ddB = _basis(beta.shape[1] - 1).map(sigma.shape[1])(sigma)
    theta_plus, theta_minus = vhc.phase_limits(beta)
    span = vhc.phase_span(theta_plus, theta_minus)
    theta = theta_plus + sigma * (theta_minus - theta_plus)
    return ca.vertcat(theta, beta @ B, (beta @ dB) / span, (beta @ ddB) / span**2)


@cache
def _node_derivatives(p: ModelParams, nz: int) -> dict:
    """Per node kind: the output sizes, the local dimension d, `jac`: u -> (y, dy/du) and
    `curv`: (u, mu, t) -> T' H T, H the Hessian of mu' y in u, T' = reshape(t, nz, d)."""
    u = ca.SX.sym("u", 14)
    q, v, a, zeta = u[:5], ca.vertcat(1, u[5:9]), ca.vertcat(0, u[9:13]), u[13]
    calls = model_calls(p)
    D = calls.mass_matrix(q)
    ones = ca.DM.ones(1, 5)
    inertia = ones @ D @ v
    kappa2 = -ones @ calls.gravity(q)
    dinertia = ca.jtimes(inertia, q, v) + ones @ D @ a  # d/dtheta along the manifold
    theta_dot = ca.sqrt(2 * ca.fmax(zeta, 1e-12)) / inertia
    theta_ddot = kappa2 / inertia - 2 * zeta * dinertia / inertia**3
    dq = v * theta_dot
    ddq = a * theta_dot**2 + v * theta_ddot
    B = dynamics.input_matrix()
    torque = ca.solve(ca.DM(B.T @ B), ca.DM(B.T) @ (D @ ddq + calls.bias(q, dq)))
    grf = calls.stance_force(q, dq, ddq)
    foot_y = calls.swing_foot(q, dq)[0][1]
    kinds = {
        "zero_dynamics": (u[:9], [q[0], inertia, kappa2]),
        "orbit": (u, [theta_dot, foot_y, grf[0], grf[1], torque]),
    }
    out = {}
    for kind, (local, ys) in kinds.items():
        y = ca.vertcat(*ys)
        d = local.shape[0]
        ul, mu, t = ca.SX.sym("u", d), ca.SX.sym("mu", y.shape[0]), ca.SX.sym("t", nz * d)
        y = ca.substitute(y, local, ul)
        T = ca.reshape(t, nz, d).T
        h = ca.hessian(ca.dot(mu, y), ul)[0]
        out[kind] = {
            "sizes": [e.shape[0] for e in ys],
            "d": d,
            "jac": ca.Function(f"{kind}_jac", [ul], [y, ca.jacobian(y, ul)]),
            "curv": ca.Function(f"{kind}_curv", [ul, mu, t], [T.T @ h @ T]),
        }
    return out


@cache
def _expanded(fn: ca.Function) -> ca.Function:
    """fn (an MX Function) as SX: the outer Hessian through it 15 -> 10 ms a call."""
    return fn.expand()


def _block_diagonal(k: int, d: int, n: int) -> ca.Sparsity:
    """n dense k x d blocks on the diagonal of a (k n) x (d n) matrix."""
    rows = [j * k + r for j in range(n) for _ in range(d) for r in range(k)]
    cols = [j * d + c for j in range(n) for c in range(d) for _ in range(k)]
    return ca.Sparsity.triplet(k * n, d * n, rows, cols)


def _split(stacked, sizes: list[int]) -> list:
    """The rows of `stacked` as the node function's outputs (sizes: rows of each)."""
    out, row = [], 0
    for r in sizes:
        out.append(stacked[row : row + r, :])
        row += r
    return out


class _Mapper:
    """Stands in for a node Function: .map(n)(sigma, beta[, zeta]) hands the call's local
    variables u (d x n, MX) to `evaluate(kind, u)`, which returns the outputs."""

    def __init__(self, kind: str, evaluate):
        self.kind, self._evaluate = kind, evaluate

    def map(self, n: int):
        def call(sigma, beta, *zeta):
            u = _state(beta, ca.DM(sigma))
            u = ca.vertcat(u, *zeta) if zeta else u[:9, :]
            return self._evaluate(self.kind, u)

        return call


class _StandIn:
    """Duck-types zero_dynamics.NodeFunctions: the impact map real, the mapped calls of the
    others handed to `evaluate`."""

    def __init__(self, real, evaluate):
        self.impact = _expanded(real.impact)
        self.zero_dynamics = _Mapper("zero_dynamics", evaluate)
        self.orbit = _Mapper("orbit", evaluate)


def derivatives(real, p: ModelParams, x, par, g, build: Build) -> tuple:
    """(jac_g, hess_lag) of the NLP (x, par, g) for IPOPT: Functions (x, par) -> (g, dg/dx)
    and (x, par, lam_f, lam_g) -> the upper triangle of the Hessian of lam_f f + lam_g' g,
    where build(nodes) = (f, g) builds the NLP's cost and rows at the symbols x, par on
    `nodes` (the real NodeFunctions `real` of model p give the NLP)."""
    nz = x.shape[0]
    fns = _node_derivatives(p, nz)

    values: list[tuple] = []  # pass 1: u, y and dy/du of every call at x

    def evaluate(kind, u):
        y, jac = fns[kind]["jac"].map(u.shape[1])(u)
        values.append((kind, u, y, jac))
        return _split(y, fns[kind]["sizes"])

    build(_StandIn(real, evaluate))

    symbols, linear = [], []  # pass 2: the calls linearized about symbols (u0, y0, J)

    def linearized(kind, u):
        d, n = u.shape
        k = sum(fns[kind]["sizes"])
        u0, y0, jac = ca.MX.sym("u0", d, n), ca.MX.sym("y0", k, n), ca.MX.sym("J", k * d * n)
        # the nodes' Jacobians as one block-diagonal matrix: its nonzeros, column by
        # column, are those of the map's k x (d n) output
        blocks = ca.MX(_block_diagonal(k, d, n), jac)
        y = y0 + ca.reshape(ca.mtimes(blocks, ca.vec(u - u0)), k, n)
        symbols.extend([u0, y0, jac])
        linear.append((u, y0))
        return _split(y, fns[kind]["sizes"])

    f_lin, g_lin = build(_StandIn(real, linearized))
    at_x = [e for _, u, y, jac in values for e in (u, y, ca.vec(jac))]
    outer_jac = ca.Function("gait_jac_outer", [x, par, *symbols], [ca.jacobian(g_lin, x)])
    jac_g = ca.Function("gait_jac", [x, par], [g, outer_jac(x, par, *at_x)])

    lam_f, lam_g = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g_lin.shape[0])
    lag = lam_f * f_lin + ca.dot(lam_g, g_lin)
    adjoints = [ca.reshape(ca.jacobian(lag, ca.vec(y0)), y0.shape) for _, y0 in linear]
    # du_j/dz of node j as vec(T_j'), the nodes side by side (the map's layout)
    tangents = [ca.reshape(ca.jacobian(ca.vec(u), x).T, nz * u.shape[0], -1) for u, _ in linear]
    outer = ca.Function(
        "gait_hess_outer",
        [x, par, lam_f, lam_g, *symbols],
        [ca.hessian(lag, x)[0], *adjoints, *tangents],
    )
    lf, lg = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g_lin.shape[0])
    outs = outer(x, par, lf, lg, *at_x)
    hess = outs[0]
    n_calls = len(values)
    for (kind, u, _, _), mu, t in zip(values, outs[1 : 1 + n_calls], outs[1 + n_calls :]):
        hess = hess + fns[kind]["curv"].map(u.shape[1], [False] * 3, [True])(u, mu, t)
    return jac_g, ca.Function("gait_hess", [x, par, lf, lg], [ca.triu(hess)])
