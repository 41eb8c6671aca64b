"""Low-level FLBS controller with dynamic extension (docs/control.md) for rabbit_control.c.

Closed-loop state x = (q, dq, u) (14): the torque u is a state of the dynamic controller.
Outputs y = h0(q) - h_d(theta, beta(t)) with a time-varying gait beta(t) = beta + dbeta t
(second derivative of beta assumed zero), so with the controller's model (no disturbance)

    dy   = H dq + dy/dbeta . dbeta,                          H = dy/dq = [-h_d', I_4]
    ddy  = w + H a,           w = d(dy)/d(q, beta) . (dq, dbeta),   a = D^-1 (B u - C dq - G)
         = Lf2y + LgLfy u,    Lf2y = w - H D^-1 (C dq + G),  LgLfy = H D^-1 B
    dddy = dw/d(q, dq, beta) . (dq, a, dbeta) + dH/dt a + H D^-1 (-dD/dt a - dh/dt)  [= r3]
         + LgLfy du/dt         (h = C dq + G, dh/dt = dh/dq dq + dh/ddq a; u held fixed in r3)

r3 = d/dt(Lf2y) + d/dt(LgLfy) u along the closed loop at the current u. With per-channel
gains k, lambda1..3 > 0 (elementwise products):

    z1 = y,  z2 = dy + l1 y,  S_L = l2 z2 + ddy + l1 dy + y,  V_L = (|z1|^2 + |z2|^2 + |S_L|^2)/2
    du/dt = LgLfy^-1 (-z2 - l3 S_L - k sgn(S_L) - l2 (ddy + l1 dy) - l1 ddy - dy - r3)
    => dV_L/dt = -sum(l1 z1^2 + l2 z2^2 + l3 S_L^2 + k S_L sgn(S_L))      (without disturbance)

sgn(s) = tanh(s / eps) for eps > 0 (boundary layer; the runtime's default is eps = 0.1),
sign(s) for eps <= 0. The plant is D ddq + C dq + G = B (u + tau_dist): a joint disturbance
the controller does not know (it enters dx but not du/dt).

h_d is the Bezier polynomial extrapolated beyond sigma in [0, 1] (not clipped), so that y,
its derivatives and the controller stay smooth and consistent when theta overshoots the
guard by a sliver (event location) or the robot falls back.

Generated per Bezier degree M (names rabbit_control_m<M>_*): vector_field, u_io, monitor,
and step (fixed-step RK4, up to N_SUBSTEPS_MAX substeps per call, inside C: a mapaccum of
guarded substep calls, so Python pays one call per control tick).
"""

from __future__ import annotations

import casadi as ca

from . import dynamics, kinematics, vhc
from .constants import N_SUBSTEPS_MAX
from .emit import CModule
from .gait_functions import BETA_LAYOUT_REF, DEGREES, beta_doc
from .model_functions import DQ_DOC, Q_DOC
from .params import ModelParams

N_STATE = 14
N_GAINS = 16
N_OPTS = 2
FOLD_BASE = 4
"""mapaccum nesting base: the C calls the substep 4 times per level (no code copies); a
substep with index >= n is skipped by an if in C (casadi Function.conditional)."""

X_DOC = "closed-loop state x = (q1..q5 [rad], dq1..dq5 [rad/s], u1..u4 [N m])"
GAINS_DOC = (
    "per-channel gains (k[4], lambda1[4], lambda2[4], lambda3[4]) > 0 (docs/control.md), "
    "channel i = output q_(i+2); flat index 4j + i for gain j (S_L mixes rad, rad/s, "
    "rad/s^2 as in the paper, so the gains carry no single unit)"
)
TAU_DOC = "joint disturbance torques [N m], order of u; added to u in the plant, unknown to u"
OPTS_DOC = (
    "opts[0] = eps: boundary layer of tanh(S_L/eps), eps <= 0 selects sign(S_L); "
    "opts[1] = u_max [N m]: actuator saturation of the plant torque, <= 0 for none"
)


def dbeta_doc(M: int) -> str:
    return (
        f"d(beta)/dt of the degree-{M} gait vector [rad/s] ({BETA_LAYOUT_REF}); "
        "beta(t) = beta + dbeta t (second derivative assumed zero)"
    )


def _outputs(q, beta):
    """y = h0(q) - h_d(theta, beta), Bezier extrapolated outside sigma in [0, 1]."""
    return q[1:5] - vhc.desired(q[0], beta, clip=False)[0]


def _jtimes_matrix(expr, arg, direction):
    """d(expr)/dt for a matrix expr along arg' = direction."""
    return ca.reshape(ca.jtimes(ca.vec(expr), arg, direction), expr.shape[0], expr.shape[1])


class FLBS:
    """Symbols and SX expressions of the FLBS closed loop for Bezier degree M."""

    def __init__(self, M: int, p: ModelParams):
        self.M = M
        q = self.q = ca.SX.sym("q", 5)
        dq = self.dq = ca.SX.sym("dq", 5)
        u = self.u = ca.SX.sym("u", 4)
        beta = self.beta = ca.SX.sym("beta", 4, M + 1)
        dbeta = self.dbeta = ca.SX.sym("dbeta", 4, M + 1)
        gains = self.gains = ca.SX.sym("gains", N_GAINS)
        tau = self.tau = ca.SX.sym("tau_dist", 4)
        self.opts = ca.SX.sym("opts", N_OPTS)
        self.x = ca.vertcat(q, dq, u)
        k, l1, l2, l3 = (gains[4 * j : 4 * j + 4] for j in range(4))

        qb, dqb = ca.vertcat(q, ca.vec(beta)), ca.vertcat(dq, ca.vec(dbeta))
        y = _outputs(q, beta)
        H = ca.jacobian(y, q)
        dy = ca.jtimes(y, qb, dqb)
        w = ca.jtimes(dy, qb, dqb)  # d(dy)/dt at ddq = 0

        D = dynamics.mass_matrix(q, p)
        h = dynamics.bias(q, dq, p)
        B = ca.DM(dynamics.input_matrix())
        Dinv_B = ca.solve(D, B)
        Dinv_h = ca.solve(D, h)
        LgLfy = H @ Dinv_B
        Lf2y = w - H @ Dinv_h
        a = Dinv_B @ u - Dinv_h  # the controller's model: no disturbance
        ddy = Lf2y + LgLfy @ u

        # r3 = d/dt(Lf2y) + d/dt(LgLfy) u at fixed u, along (dq, a, dbeta).
        D_dot = _jtimes_matrix(D, q, dq)
        h_dot = ca.jtimes(h, ca.vertcat(q, dq), ca.vertcat(dq, a))
        a_dot = ca.solve(D, -(D_dot @ a) - h_dot)
        H_dot = _jtimes_matrix(H, qb, dqb)
        w_dot = ca.jtimes(w, ca.vertcat(q, dq, ca.vec(beta)), ca.vertcat(dq, a, ca.vec(dbeta)))
        r3 = w_dot + H_dot @ a + H @ a_dot

        z1 = y
        z2 = dy + l1 * y
        S = l2 * z2 + ddy + l1 * dy + y
        eps = self.opts[0]
        sgn = ca.if_else(eps > 0, ca.tanh(S / ca.fmax(eps, 1e-300)), ca.sign(S))
        rhs = -z2 - l3 * S - k * sgn - l2 * (ddy + l1 * dy) - l1 * ddy - dy - r3
        du = ca.solve(LgLfy, rhs)
        u_max = self.opts[1]
        u_plant = ca.if_else(u_max > 0, ca.fmin(ca.fmax(u, -u_max), u_max), u)
        ddq = Dinv_B @ (u_plant + tau) - Dinv_h  # the plant: saturated u + tau_dist
        self.dx = ca.vertcat(dq, ddq, du)
        self.du = du

        V = 0.5 * (ca.sumsqr(z1) + ca.sumsqr(z2) + ca.sumsqr(S))
        self.y, self.dy, self.ddy, self.S, self.V = y, dy, ddy, S, V
        self.dV_closed = -ca.sum1(l1 * z1**2 + l2 * z2**2 + l3 * S**2 + k * S * sgn)
        # Along the actual plant (disturbance included), by AD: an independent check.
        self.dV = ca.jtimes(V, ca.vertcat(self.x, ca.vec(beta)), ca.vertcat(self.dx, ca.vec(dbeta)))
        self.u_io = ca.solve(LgLfy, -Lf2y - l2 * (dy + l1 * y) - l1 * dy - y)
        self.LgLfy = LgLfy

        foot = kinematics.swing_foot(q, p)
        self.foot_p = foot
        self.foot_v = kinematics.point_velocity(foot, q, dq)
        self.grf = dynamics.stance_reaction_force(q, dq, ddq, p)
        self.hip = kinematics.joint_positions(q, p)["hip"]


HOLD_DOC = (
    "u_hold [N m], order of u: a correction held over the call, the plant applies "
    "clip(clip(u) + u_hold) (a torque filter's or disturbance observer's; zeros: none)"
)


def held_disturbance(x, u_hold, opts):
    """tau_hold(x) = clip(clip(u) + u_hold) - clip(u): what a held correction adds to the
    plant's clipped torque (the plant's torque is clip(u) + tau_dist + tau_hold); exactly
    0 for u_hold = 0, so the call is then the call without it."""
    u, u_max = x[10:14], opts[1]
    clip_u = ca.if_else(u_max > 0, ca.fmin(ca.fmax(u, -u_max), u_max), u)
    held = clip_u + u_hold
    applied = ca.if_else(u_max > 0, ca.fmin(ca.fmax(held, -u_max), u_max), held)
    return applied - clip_u


def _rk4(f, x, h, times):
    """One classical RK4 step of dx/dt = f(x, t) over h, f evaluated at the four stage times."""
    k1 = f(x, times[0])
    k2 = f(x + h / 2 * k1, times[1])
    k3 = f(x + h / 2 * k2, times[2])
    k4 = f(x + h * k3, times[3])
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def _rk4_body(vf: ca.Function, M: int) -> ca.Function:
    """One substep of classical RK4 on acc = (x, i) if i < n, else identity; beta moves."""
    acc = ca.MX.sym("acc", N_STATE + 1)
    beta = ca.MX.sym("beta", 4, M + 1)
    dbeta = ca.MX.sym("dbeta", 4, M + 1)
    gains = ca.MX.sym("gains", N_GAINS)
    tau = ca.MX.sym("tau_dist", 4)
    opts = ca.MX.sym("opts", N_OPTS)
    h = ca.MX.sym("h")
    hold = ca.MX.sym("u_hold", 4)
    x, i = acc[:N_STATE], acc[N_STATE]
    t0 = i * h

    def f(xs, t):
        return vf(xs, beta + dbeta * t, dbeta, gains, tau + held_disturbance(xs, hold, opts), opts)

    x_next = _rk4(f, x, h, (t0, t0 + h / 2, t0 + h / 2, t0 + h))
    args = [acc, beta, dbeta, gains, tau, opts, h, hold]
    names = ["acc", "beta", "dbeta", "gains", "tau_dist", "opts", "h", "u_hold"]
    step = ca.Function(f"rk4_m{M}", args, [ca.vertcat(x_next, i + 1)], names, ["acc_next"])
    skip = ca.Function(f"rk4_skip_m{M}", args, [acc], names, ["acc_next"])
    switch = ca.Function.conditional(f"rk4_if_m{M}", [skip], step)
    n = ca.MX.sym("n")
    body = ca.Function(
        f"rk4_sub_m{M}", [*args, n], [switch(i < n, *args)], [*names, "n"], ["acc_next"]
    )
    return body


def add_control_functions(mod: CModule, M: int, p: ModelParams) -> None:
    pre = f"rabbit_control_m{M}"
    c = FLBS(M, p)
    bdoc, dbdoc = beta_doc(M), dbeta_doc(M)
    xi = ("x", c.x, X_DOC)
    common = [
        ("beta", c.beta, bdoc),
        ("dbeta", c.dbeta, dbdoc),
        ("gains", c.gains, GAINS_DOC),
    ]
    taui = ("tau_dist", c.tau, TAU_DOC)
    optsi = ("opts", c.opts, OPTS_DOC)
    diag = [
        ("y", c.y, "outputs y = h0(q) - h_d [rad]"),
        ("dy", c.dy, "dy/dt [rad/s] (dbeta terms included)"),
    ]
    sliding = [
        ("S_L", c.S, "sliding surface S_L = l2 (dy + l1 y) + ddy + l1 dy + y (model ddy)"),
        ("V_L", c.V, "Lyapunov function V_L = (|z1|^2 + |z2|^2 + |S_L|^2)/2"),
    ]

    vf_lean = ca.Function(
        f"{pre}_dx",
        [c.x, c.beta, c.dbeta, c.gains, c.tau, c.opts],
        [c.dx],
        ["x", "beta", "dbeta", "gains", "tau_dist", "opts"],
        ["dx"],
        {"cse": True},
    )
    mod.add(
        f"{pre}_vector_field",
        "FLBS closed loop dx/dt = (dq, D^-1 (B (u + tau_dist) - C dq - G), du/dt).",
        [xi, *common, taui, optsi],
        [
            ("dx", c.dx, "dx/dt = (dq [rad/s], ddq [rad/s^2], du/dt [N m/s])"),
            *diag,
            ("ddy", c.ddy, "d2y/dt2 of the model at the current u [rad/s^2]"),
            *sliding,
            (
                "dV_closed",
                c.dV_closed,
                "closed form -sum(l1 z1^2 + l2 z2^2 + l3 S_L^2 + k S_L sgn(S_L)) (no disturbance)",
            ),
            ("dV", c.dV, "dV_L/dt along the actual vector field (tau_dist included), by AD"),
        ],
    )
    mod.add(
        f"{pre}_du",
        "The controller alone: du/dt of the dynamic FLBS law at x, computed with this "
        "model's dynamics (for a plant whose dynamics differ: model mismatch).",
        [xi, *common, optsi],
        [("du", c.du, "du/dt [N m/s]")],
    )
    mod.add(
        f"{pre}_u_io",
        "Input-output linearizing u: the torque with S_L = 0 at (q, dq) (initial u, impact), "
        "and the decoupling matrix LgLfy (the torque filter's metric at the torque limit).",
        [("q", c.q, Q_DOC), ("dq", c.dq, DQ_DOC), *common],
        [
            ("u", c.u_io, "u = LgLfy^-1 (-Lf2y - l2 (dy + l1 y) - l1 dy - y) [N m]"),
            ("LgLfy", c.LgLfy, "decoupling matrix d(ddy)/du = H D^-1 B (4 x 4) [1/(kg m^2)]"),
        ],
    )
    monitor_outs = [
        ("foot_p", c.foot_p, "swing-foot position (x, y) [m]; the guard is y = 0"),
        ("foot_v", c.foot_v, "swing-foot velocity (dx, dy) [m/s]"),
        ("grf", c.grf, "stance-foot ground reaction (F_x, F_y) [N] along the closed loop"),
        ("hip", c.hip, "hip position (x, y) [m]"),
        *diag,
        *sliding,
    ]
    monitor = mod.add(
        f"{pre}_monitor",
        "Guard, stance reaction and tracking errors at a closed-loop state (fall detection).",
        [xi, *common, taui, optsi],
        monitor_outs,
    )

    body = _rk4_body(vf_lean, M)
    loop = body.mapaccum(f"{pre}_rk4_loop", N_SUBSTEPS_MAX, 1, {"base": FOLD_BASE})
    x = ca.MX.sym("x", N_STATE)
    beta = ca.MX.sym("beta", 4, M + 1)
    dbeta = ca.MX.sym("dbeta", 4, M + 1)
    gains = ca.MX.sym("gains", N_GAINS)
    tau = ca.MX.sym("tau_dist", 4)
    opts = ca.MX.sym("opts", N_OPTS)
    dt = ca.MX.sym("dt")
    n = ca.MX.sym("n")
    hold = ca.MX.sym("u_hold", 4)
    n_used = ca.fmin(ca.fmax(ca.floor(n + 0.5), 1), N_SUBSTEPS_MAX)
    h = dt / n_used
    acc = loop(ca.vertcat(x, 0), beta, dbeta, gains, tau, opts, h, hold, n_used)
    x_next = acc[:N_STATE, N_SUBSTEPS_MAX - 1]
    beta_next = beta + dbeta * dt
    mon = monitor(x_next, beta_next, dbeta, gains, tau + held_disturbance(x_next, hold, opts), opts)
    f = ca.Function(
        f"{pre}_step",
        [x, beta, dbeta, gains, tau, opts, dt, n, hold],
        [x_next, beta_next, n_used, *mon],
        ["x", "beta", "dbeta", "gains", "tau_dist", "opts", "dt", "n", "u_hold"],
        ["x_next", "beta_next", "n_used", *[name for name, _, _ in monitor_outs]],
    )
    mod.add_function(
        f,
        f"Fixed-step RK4 of the closed loop over dt in n substeps (n <= {N_SUBSTEPS_MAX}; "
        f"mapaccum: {N_SUBSTEPS_MAX} guarded substep calls in C, no unrolled code), beta "
        "moving at dbeta; then the monitor at the end state. Cost per substep: 4 evaluations "
        f"of the closed loop ({int(vf_lean.n_instructions())} instructions each).",
        [
            X_DOC,
            bdoc + " at the start of the call",
            dbdoc,
            GAINS_DOC,
            TAU_DOC,
            OPTS_DOC,
            "duration of the call [s] (any value, e.g. a fraction of a tick to locate an event)",
            f"number of RK4 substeps, rounded and clipped to 1..{N_SUBSTEPS_MAX}; h = dt / n",
            HOLD_DOC,
        ],
        [
            "x at t + dt",
            "beta + dbeta dt",
            "substeps actually used",
            *[doc + " at t + dt" for _, _, doc in monitor_outs],
        ],
    )
    _add_single_step(mod, M, vf_lean, monitor, monitor_outs)


def _add_single_step(mod: CModule, M: int, vf: ca.Function, monitor, monitor_outs) -> None:
    """rabbit_control_m<M>_step1: one RK4 step over dt (the closed loop's tick), the same
    outputs as _step with n = 1, without the guarded substep loop (whose copies of the
    accumulator cost about a fifth of a tick)."""
    pre = f"rabbit_control_m{M}"
    x = ca.MX.sym("x", N_STATE)
    beta = ca.MX.sym("beta", 4, M + 1)
    dbeta = ca.MX.sym("dbeta", 4, M + 1)
    gains = ca.MX.sym("gains", N_GAINS)
    tau = ca.MX.sym("tau_dist", 4)
    opts = ca.MX.sym("opts", N_OPTS)
    h = ca.MX.sym("dt")
    hold = ca.MX.sym("u_hold", 4)

    def f(xs, t):
        return vf(xs, beta + dbeta * t, dbeta, gains, tau + held_disturbance(xs, hold, opts), opts)

    x_next = _rk4(f, x, h, (0, h / 2, h / 2, h))
    beta_next = beta + dbeta * h
    mon = monitor(x_next, beta_next, dbeta, gains, tau + held_disturbance(x_next, hold, opts), opts)
    fn = ca.Function(
        f"{pre}_step1",
        [x, beta, dbeta, gains, tau, opts, h, hold],
        [x_next, beta_next, *mon],
        ["x", "beta", "dbeta", "gains", "tau_dist", "opts", "dt", "u_hold"],
        ["x_next", "beta_next", *[name for name, _, _ in monitor_outs]],
    )
    mod.add_function(
        fn,
        "One classical RK4 step of the closed loop over dt (4 evaluations), beta moving at "
        "dbeta; then the monitor at the end state. Equal to _step with n = 1.",
        [
            X_DOC,
            beta_doc(M) + " at the start of the call",
            dbeta_doc(M),
            GAINS_DOC,
            TAU_DOC,
            OPTS_DOC,
            "duration of the step [s]",
            HOLD_DOC,
        ],
        ["x at t + dt", "beta + dbeta dt", *[doc + " at t + dt" for _, _, doc in monitor_outs]],
    )


def build_control_module(p: ModelParams) -> CModule:
    mod = CModule(
        "rabbit_control",
        f"Model '{p.name}': FLBS low-level controller, closed-loop vector field and RK4 step.",
        __name__,
    )
    for M in DEGREES:
        add_control_functions(mod, M, p)
    return mod
