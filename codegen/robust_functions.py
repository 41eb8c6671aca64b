"""The generated functions of robust walking (issue 19): the stance reaction affine in u
(safety filter), the generalized momentum (disturbance observer) and the sliding stance
foot (stick-slip plant). The expressions are codegen/contact.py's; this module adds them to
rabbit_model.c and, for the plant-side sliding dynamics, to rabbit_plant.c with params.

The module builders (model_functions, plant_functions) call these with their port docs
`docs` = {"q": ..., "dq": ..., "u": ...}, so that every module documents q, dq, u alike.
"""

from __future__ import annotations

import casadi as ca

from . import contact, impact
from .emit import CModule
from .params import ModelParams

TAU_DOC = "joint disturbance torques [N m], order of u"

AFFINE_DOC = (
    "Stuck stance-foot reaction affine in the torque: F = F0 + Fu u equals "
    "rabbit_stance_force(q, dq, rabbit_forward_dynamics(q, dq, u, tau_dist)) for every u "
    "(exact: ddq is affine in u). Axes of rabbit_stance_force: F[0] = F_x tangential "
    "(forward positive), F[1] = F_y normal (> 0 pushes the foot onto the ground). One LDL^T "
    "of D and two solves, Fu = M (D^-1 J_com^T)^T B. For a contact-constrained torque "
    "filter: F_y = F0[1] + Fu[1,:] u >= F_min and |F_x| <= mu_c F_y are linear in u."
)

MOMENTUM_DOC = "Generalized momentum p = D(q) dq of the stuck model; 1^T p is xi2 of rabbit_energy."

RATE_DOC = (
    "Momentum-observer terms (De Luca and Mattone 2003): along the stuck dynamics "
    "dp/dt = B (u + tau_dist) + n with n = dD/dt dq - h = C^T dq - G. The observer "
    "r(t) = K_O (p(t) - p(t0) - int_t0^t (B u + n + r) ds) obeys dr/dt = K_O (B tau_dist - r), "
    "so r -> B tau_dist at rate K_O [1/s] (a generalized force in the coordinates of q; "
    "u = the torque actually applied, after any clipping). A stance foot accelerating "
    "horizontally at ddx_f adds -c ddx_f to r, c = M dx_com/dq (output c). Joint-torque "
    "estimate: 1^T B = 0 and 1^T c = -M y_com != 0, so r = B d + c a has exactly one "
    "solution: a = 1^T r / 1^T c and, with rb = r - a c, d1 = -rb1, d2 = -(rb1 + rb2), "
    "d3 = -(rb4 + rb5), d4 = -rb5 [N m], order of u (without a slide, a = 0 and d = "
    "B^+ r, B^+ = (B^T B)^-1 B^T). Impact: p jumps; restart with p(t0) = p(q+, dq+), "
    "the integral = -r+/K_O to carry r (r+ = R r-, d+ = (d4, d3, d2, d1) for a "
    "disturbance tied to the stance/swing roles of u) or 0 to reset r."
)

SLIDING_DOC = (
    "Stance foot sliding on the ground under Coulomb kinetic friction. Coordinates: q and "
    "the foot position (x_f, 0), every point at (x_f, 0) + (the stance-foot-relative point "
    "of rabbit_kinematics); the foot velocity is dx_f. y_f = 0 is held by the normal force "
    "F_n (its multiplier), F_x = -mu_s F_n with mu_s = mu sign(dx_f). Galilean invariance: "
    "the result does not depend on x_f nor dx_f, only on the sign in mu_s. "
    "Integrator (stick-slip): while stuck, dx_f = 0 and rabbit_forward_dynamics; whenever "
    "dx_f = 0 (stuck, or a zero crossing of dx_f while sliding) take the stuck reaction F "
    "of rabbit_stance_force: stick if F_y > 0 and |F_x| <= mu F_y, else slide with "
    "s = -sign(F_x) (mu_s = -mu sign(F_x): the foot moves against the friction it lacks), "
    "integrating (q, dq, x_f, dx_f) with these accelerations and mu_s held until dx_f "
    "crosses zero. F_y < 0 is lift-off. kn <= 0 (Painleve: on the family orbit for s = -1 "
    "from mu = 0.61 late in the step) means the rigid slide has no unique solution: a judge must "
    "choose (e.g. jam, i.e. keep the foot stuck, and count it). An impact while sliding: "
    "rabbit_sliding_impact_map. At mu_s = -F_x/F_y of the "
    "stuck reaction this is the stuck motion (ddx_f = 0)."
)

SLIDING_IMPACT_DOC = (
    "rabbit_impact_map when the old stance foot moves at v_f = (dx_f, dy_f) at the impact "
    "(it slides: (dx_f, 0); it is in the air: rabbit_flight_dynamics): the rigid impact on "
    "the 7-DOF model with dp_sw- = J_sw dq + v_f (every point moves v_f faster); equal to "
    "rabbit_impact_map at v_f = 0. After it the new stance foot is at rest (stuck: apply "
    "the stick rule of rabbit_sliding_dynamics at the post-impact state)."
)


FLIGHT_DOC = (
    "Both feet off the ground (the stance foot lifted: its reaction would pull, F_y < 0). "
    "Coordinates: q and the stance foot's position (x_f, y_f), every point at (x_f, y_f) + "
    "(the stance-foot-relative point of rabbit_kinematics), so the swing foot's height is "
    "y_f + rabbit_swing_foot's. D_f (ddq, dd_f) = (B (u + tau_dist), 0, 0) - h_f, with D_f "
    "the 7x7 mass matrix of the free robot; the result does not depend on the foot's "
    "position nor its velocity (translation invariance). The stance foot lands when y_f "
    "returns to 0: rabbit_foot_inverse_inertia gives the landing impulse."
)

FOOT_INERTIA_DOC = (
    "The stance foot's impulse response on the free robot (coordinates of "
    "rabbit_flight_dynamics): an impulse P = (P_x, P_y) [N s] on the stance foot changes dq "
    "by Y P and the foot's velocity (dx_f, dy_f) by G P, with (Y; G) the last two columns of "
    "D_f^-1; G is the foot's inverse inertia (Delassus matrix), symmetric positive definite. "
    "A rigid landing that stops the foot takes P = -G^-1 v_f-; if |P_x| > mu P_y it slides: "
    "P = P_y (-mu s, 1), s = sign(dx_f), P_y = -dy_f- / (G_yy - mu s G_yx)."
)


def add_model_functions(mod: CModule, p: ModelParams, docs: dict) -> None:
    """The robust-walking functions of rabbit_model.c."""
    q = ca.SX.sym("q", 5)
    dq = ca.SX.sym("dq", 5)
    tau = ca.SX.sym("tau_dist", 4)
    qi, dqi = ("q", q, docs["q"]), ("dq", dq, docs["dq"])
    F0, Fu = contact.stance_reaction_affine(q, dq, tau, p)
    mod.add(
        "rabbit_stance_reaction_affine",
        AFFINE_DOC,
        [qi, dqi, ("tau_dist", tau, TAU_DOC)],
        [
            ("F0", F0, "(F_x, F_y) [N] at u = 0 (tau_dist included)"),
            ("Fu", Fu, "dF/du [N/(N m)], 2x4 column-major: Fu[i + 2j] = dF_i/du_j"),
        ],
    )
    pm = contact.generalized_momentum(q, dq, p)
    mod.add(
        "rabbit_momentum",
        MOMENTUM_DOC,
        [qi, dqi],
        [("p", pm, "generalized momentum D(q) dq [kg m^2/s], order of q")],
    )
    mod.add(
        "rabbit_momentum_rate_free",
        RATE_DOC,
        [qi, dqi],
        [
            ("n", contact.momentum_rate_free(q, dq, p), "dD/dt dq - h(q, dq) [N m], order of q"),
            ("p", pm, "D(q) dq [kg m^2/s] (rabbit_momentum, for a one-call tick)"),
            (
                "c",
                contact.slide_direction(q, p),
                "M dx_com/dq [kg m], order of q: the residual of a stance-foot slide",
            ),
        ],
    )
    _add_sliding(mod, "rabbit_sliding_dynamics", SLIDING_DOC, p, docs, None)
    _add_sliding_impact(mod, "rabbit_sliding_impact_map", SLIDING_IMPACT_DOC, p, None)
    _add_flight(mod, "rabbit_flight_dynamics", "rabbit_foot_inverse_inertia", p, docs, None)


def add_plant_functions(mod: CModule, ps: ModelParams, docs: dict, pi) -> None:
    """The robust-walking functions of rabbit_plant.c: ps has the link fields of the
    params input, pi its (name, symbol, doc) port."""
    doc = "rabbit_sliding_dynamics of the model with link parameters params."
    _add_sliding(mod, "rabbit_plant_sliding_dynamics", doc, ps, docs, pi)
    doc = "rabbit_sliding_impact_map of the model with link parameters params."
    _add_sliding_impact(mod, "rabbit_plant_sliding_impact_map", doc, ps, pi)
    _add_flight(
        mod, "rabbit_plant_flight_dynamics", "rabbit_plant_foot_inverse_inertia", ps, docs, pi
    )


def _add_sliding(mod: CModule, name: str, doc: str, p: ModelParams, docs: dict, pi) -> None:
    q = ca.SX.sym("q", 5)
    dq = ca.SX.sym("dq", 5)
    u = ca.SX.sym("u", 4)
    tau = ca.SX.sym("tau_dist", 4)
    mu_s = ca.SX.sym("mu_s")
    ddq, ddxf, F, kn = contact.sliding_dynamics(q, dq, u, tau, mu_s, p)
    inputs = [
        ("q", q, docs["q"]),
        ("dq", dq, docs["dq"]),
        ("u", u, docs["u"]),
        ("tau_dist", tau, TAU_DOC),
        ("mu_s", mu_s, "mu sign(dx_f) [-]: kinetic friction coefficient times the slide sign"),
    ]
    mod.add(
        name,
        doc,
        inputs + ([pi] if pi is not None else []),
        [
            ("ddq", ddq, "angular accelerations [rad/s^2]"),
            ("ddx_f", ddxf, "horizontal acceleration of the stance foot [m/s^2]"),
            ("F", F, "(F_x, F_y) = (-mu_s F_n, F_n) [N], F_y > 0 pushes up"),
            (
                "kn",
                kn,
                "G_nn - mu_s G_nt [m/(s^2 N)], G the foot's inverse inertia: > 0 well posed, "
                "<= 0 Painleve (no unique slide; see the function doc)",
            ),
        ],
    )


def _add_sliding_impact(mod: CModule, name: str, doc: str, p: ModelParams, pi) -> None:
    q = ca.SX.sym("q", 5)
    dq = ca.SX.sym("dq", 5)
    v_f = ca.SX.sym("v_f", 2)
    imp = impact.impact_map(q, dq, p, v_f)
    inputs = [
        ("q", q, "pre-impact angles [rad] (swing foot on the ground)"),
        ("dq", dq, "pre-impact velocities [rad/s]"),
        ("v_f", v_f, "velocity (dx_f, dy_f) of the old stance foot before impact [m/s]"),
    ]
    mod.add(
        name,
        doc,
        inputs + ([pi] if pi is not None else []),
        [
            ("q_plus", imp["q_plus"], "post-impact angles, relabeled [rad]"),
            ("dq_plus", imp["dq_plus"], "post-impact velocities, relabeled [rad/s]"),
            ("impulse", imp["impulse"], "ground impulse on the new stance foot (x, y) [N s]"),
            (
                "liftoff",
                imp["liftoff_velocity"],
                "old stance foot world velocity after impact (x, y) [m/s]",
            ),
        ],
    )


def _add_flight(mod: CModule, name: str, inertia_name: str, p: ModelParams, docs: dict, pi):
    q = ca.SX.sym("q", 5)
    dq = ca.SX.sym("dq", 5)
    u = ca.SX.sym("u", 4)
    tau = ca.SX.sym("tau_dist", 4)
    ddq, ddf = contact.flight_dynamics(q, dq, u, tau, p)
    extra = [pi] if pi is not None else []
    mod.add(
        name,
        FLIGHT_DOC
        if pi is None
        else "rabbit_flight_dynamics of the model with link parameters params.",
        [
            ("q", q, docs["q"]),
            ("dq", dq, docs["dq"]),
            ("u", u, docs["u"]),
            ("tau_dist", tau, TAU_DOC),
            *extra,
        ],
        [
            ("ddq", ddq, "angular accelerations [rad/s^2]"),
            ("dd_f", ddf, "acceleration (ddx_f, ddy_f) of the stance foot [m/s^2]"),
        ],
    )
    Y, G = contact.foot_inverse_inertia(q, p)
    mod.add(
        inertia_name,
        FOOT_INERTIA_DOC
        if pi is None
        else "rabbit_foot_inverse_inertia of the model with link parameters params.",
        [("q", q, docs["q"]), *extra],
        [
            ("Y", Y, "d(dq)/dP [rad/(s N s)], 5x2 column-major: Y[i + 5k] = d dq_i / d P_k"),
            ("G", G, "d(v_f)/dP [m/(s N s)], 2x2 column-major"),
        ],
    )
