"""The gait functions for rabbit_gait.c: invariance and characterization maps, HZD, speed map,
margins and orbit profile, for each supported Bezier degree M (names rabbit_gait_m<M>_*)."""

from __future__ import annotations

import casadi as ca

from . import characterization, vhc, zero_dynamics
from .emit import CModule
from .params import ModelParams
from .zero_dynamics import (
    LIMIT_DOCS,
    MARGIN_NAMES,
    MARGIN_NODES,
    SPEED_CORE_OUTPUTS,
    SPEED_GAUSS_NODES,
)

DEGREES = (3, 5)
FAMILY_DEGREES = (5,)
"""Degrees with the gait-family map (rabbit_gait_m<M>_family, _chart): the committed family
is M = 5; each degree adds about 12k operations to rabbit_gait.c."""


BETA_LAYOUT_TITLE = "Gait vector beta"
BETA_LAYOUT_REF = f'layout: rabbit.h, "{BETA_LAYOUT_TITLE}"'
"""Where the per-function docs point for the layout of beta (defined once, in rabbit.h)."""


def beta_doc(M: int) -> str:
    """Doc of a beta port of degree M: the layout itself is in rabbit.h (beta_layout_doc)."""
    return f"the gait vector of degree {M} [rad] ({BETA_LAYOUT_REF})"


def columns_doc(first: int, last: int) -> str:
    """beta_2 or beta_2..beta_4: a range of coefficient columns, never beta_k..beta_k."""
    if first == last:
        return f"column beta_{first}"
    return f"columns beta_{first}..beta_{last}"


def interior_doc(M: int) -> str:
    """The free interior columns beta_2..beta_{M-1} of a degree-M gait."""
    return f"interior {columns_doc(2, M - 1)}"


def _flat_range(first_column: int, last_column: int) -> str:
    return f"beta[{4 * first_column}..{4 * last_column + 3}]"


def beta_layout_doc(degrees) -> list[str]:
    """The block comment of rabbit.h that defines beta, once, for the generated degrees."""
    lines = [
        f"/* {BETA_LAYOUT_TITLE}",
        " *",
        " * Every port named beta, beta_nom or beta_next of rabbit_gait_m<M>_* and",
        " * rabbit_control_m<M>_* (and the beta arrays of rabbit_walk.h) is the gait vector of a",
        " * gait of Bezier degree M: the coefficients of the virtual holonomic constraints",
        " * (docs/gaits.md), a 4 x (M+1) matrix stored column-major in RABBIT_N_BETA(M) =",
        " * 4 (M+1) doubles, nothing before or after them:",
        " *",
        " *   beta[4k + i] = coefficient k (k = 0..M, column beta_k) of output i (i = 0..3) [rad]",
        " *   output i = 0: q2 (stance femur), 1: q3 (torso), 2: q4 (swing femur),",
        " *              3: q5 (swing tibia), absolute link angles as in CONVENTIONS;",
        " *   h_d(theta) = sum_k beta_k C(M, k) sigma^k (1 - sigma)^(M - k), sigma as in",
        " *   CONVENTIONS, and the outputs y = (q2, q3, q4, q5) - h_d(theta).",
        " *",
        " * Impact invariance fixes the end columns from the pre-impact pose q- = (q1-..q5-):",
        " * beta_M = (q2-, q3-, q4-, q5-), beta_0 = (q4-, q3-, q2-, q1-) (the relabeled pose),",
        " * and beta_1 follows from the impact map. So the phase limits are entries of beta:",
        " *   theta+ = beta[4M + 3] (= q5-, output q5 at the end of a step),",
        " *   theta- = beta[3]      (= q1-, output q5 at the start of a step),",
        " * and the free data of a gait are q- and the interior columns beta_2..beta_(M-1)",
        " * (rabbit_gait_m<M>_invariant). dbeta = d(beta)/dt has the same layout, in [rad/s].",
        " *",
        " * For the degrees generated here:",
    ]
    for M in degrees:
        n = 4 * (M + 1)
        lines += [
            f" *   M = {M}: {n} doubles (4x{M + 1}), beta_k = beta[4k..4k+3] for k = 0..{M};",
            f" *          theta+ = beta[{4 * M + 3}], theta- = beta[3];",
            " *          beta_0 = beta[0..3], beta_1 = beta[4..7],",
            f" *          interior {columns_doc(2, M - 1)} = {_flat_range(2, M - 1)},"
            f" beta_{M} = {_flat_range(M, M)}.",
        ]
    lines += [
        " * An array sized for RABBIT_M_MAX (RABBIT_WALK_NB_MAX in rabbit_walk.h) holds a gait",
        " * of lower degree in its first RABBIT_N_BETA(M) entries.",
        " * `python -m rabbit.gait export --gait NAME` prints a committed gait as text: M, then",
        " * the 4 rows of beta (row by row, i.e. output by output, not in memory order).",
        " */",
    ]
    return lines


def add_gait_functions(mod: CModule, M: int, p: ModelParams) -> None:
    """One degree's functions. Code that several of them need is one CasADi Function called
    from the others' (MX) expression graphs, so it appears once in rabbit_gait.c:

    * the model's impact map (rabbit_codegen.model_calls, shared by both degrees): invariance map,
      characterization map and the impact margins call it; dbeta/dbeta_c of speed_char is
      the forward derivative of the same call (one copy for both degrees);
    * the speed map (rabbit_codegen.zero_dynamics.speed_core: F, dF/dbeta by reverse-mode AD and the
      fixed point): rabbit_gait_m<M>_speed and _hzd return its outputs, and _speed_char calls
      it at beta(beta_c) and applies the chain rule dF/dbeta_c = dF/dbeta . dbeta/dbeta_c
      (no second derivative of the HZD).
    """
    pre = f"rabbit_gait_m{M}"
    bdoc = beta_doc(M)
    nodes = zero_dynamics.node_functions(M, p)

    q_minus = ca.MX.sym("q_minus", 5)
    interior = ca.MX.sym("interior", 4, M - 2)
    f = ca.Function(
        f"{pre}_invariant",
        [q_minus, interior],
        [vhc.invariant_coefficients(q_minus, interior, p)],
        ["q_minus", "interior"],
        ["beta"],
    )
    mod.add_function(
        f,
        "Impact-invariance map (corrected eq. 18-19): free data -> beta.",
        [
            "pre-impact pose on the guard [rad]",
            f"{interior_doc(M)} (4x{M - 2}) [rad]",
        ],
        [bdoc],
    )

    bc = ca.MX.sym("beta_c", 2)
    bnom = ca.MX.sym("beta_nom", 4, M + 1)
    beta_of_c = characterization.characterize(bc, bnom, p)
    f = ca.Function(
        f"{pre}_characterize",
        [bc, bnom],
        [beta_of_c, characterization.nominal_characterization(bnom, p)],
        ["beta_c", "beta_nom"],
        ["beta", "beta_c_nom"],
    )
    mod.add_function(
        f,
        "Characterization map (torso angle at impact, step length) -> beta around beta_nom.",
        ["(torso angle at impact [rad], step length [m])", "nominal gait, " + bdoc],
        [bdoc, "beta_c of the nominal gait itself"],
    )

    if M in FAMILY_DEGREES:
        add_family_functions(mod, M, p)

    core = zero_dynamics.speed_core(M, p, SPEED_GAUSS_NODES)
    beta = ca.MX.sym("beta", 4, M + 1)
    out = dict(zip(SPEED_CORE_OUTPUTS, core(beta)))
    outs = ["speed", "step_time", "step_length", "delta2", "zeta_minus", "W_minus"]
    f = ca.Function(f"{pre}_hzd", [beta], [out[k] for k in outs], ["beta"], outs)
    mod.add_function(
        f,
        f"Fixed point of the HZD ({SPEED_GAUSS_NODES}-node mapped Gauss-Legendre quadrature).",
        [bdoc],
        [
            "average speed F(beta) [m/s]",
            "step time T_I [s]",
            "step length [m]",
            "delta^2 [-]",
            "xi2^2/2 before impact [(kg m^2/s)^2]",
            "W(theta-) [(kg m^2/s)^2]",
        ],
    )
    f = ca.Function(f"{pre}_speed", [beta], [out["speed"], out["jac"]], ["beta"], ["speed", "jac"])
    mod.add_function(
        f,
        f"Speed map F(beta) and its Jacobian by reverse-mode AD ({SPEED_GAUSS_NODES}-node "
        "mapped Gauss-Legendre quadrature).",
        [bdoc],
        ["F(beta) [m/s]", f"dF/dbeta (1x{4 * (M + 1)}, entries in the order of beta) [m/s/rad]"],
    )

    # dbeta/dbeta_c (4(M+1) x 2), one forward direction at a time: both directions (and both
    # degrees) then call the same first-order forward derivative of the impact map.
    dbeta_dc = ca.horzcat(
        *[
            ca.jtimes(ca.vec(beta_of_c), bc, ca.DM([1.0 * (i == k) for i in range(2)]))
            for k in range(2)
        ]
    )
    speed_c = dict(zip(SPEED_CORE_OUTPUTS, core(beta_of_c)))
    f = ca.Function(
        f"{pre}_speed_char",
        [bc, bnom],
        [speed_c["speed"], speed_c["jac"] @ dbeta_dc, beta_of_c],
        ["beta_c", "beta_nom"],
        ["speed", "jac", "beta"],
    )
    mod.add_function(
        f,
        "F(beta(beta_c)) and dF/dbeta_c = dF/dbeta . dbeta/dbeta_c through the "
        "characterization map (eq. 30).",
        ["(torso angle at impact [rad], step length [m])", "nominal gait, " + bdoc],
        ["F [m/s]", "dF/dbeta_c (1x2) [m/s/rad, 1/s]", bdoc],
    )

    limits = ca.MX.sym("limits", 4)
    values, mask, prof = zero_dynamics.margins(beta, nodes, limits, MARGIN_NODES)
    f = ca.Function(
        f"{pre}_margins",
        [beta, limits],
        [values, mask],
        ["beta", "limits"],
        ["margins", "violations"],
    )
    mod.add_function(
        f,
        f"Validity margins on {MARGIN_NODES + 1} Chebyshev-Lobatto nodes and the verdict.",
        [bdoc, LIMIT_DOCS],
        [
            f"{len(MARGIN_NAMES)} margins: " + ", ".join(MARGIN_NAMES),
            "violation bitmask (bit k = reason k of rabbit_codegen.zero_dynamics.REASONS; "
            "bit 9 torque is a warning); valid iff (violations & 511) == 0",
        ],
    )
    names = ["sigma", "theta", "theta_dot", "foot_y", "fx", "fy", "torque"]
    f = ca.Function(f"{pre}_orbit", [beta], [prof[k] for k in names], ["beta"], names)
    n = MARGIN_NODES + 1
    mod.add_function(
        f,
        f"The periodic orbit on {n} Chebyshev-Lobatto nodes of sigma.",
        [bdoc],
        [
            f"sigma (1x{n})",
            "theta = q1 [rad]",
            "dtheta/dt [rad/s]",
            "swing-foot height [m]",
            "stance F_x [N]",
            "stance F_y [N]",
            f"torques u1..u4 on the orbit (4x{n}) [N m]",
        ],
    )


def add_family_functions(mod: CModule, M: int, p: ModelParams) -> None:
    """The gait-family map (chart, its rate along the pace knob, offsets) -> beta, dbeta/dknobs,
    and the chart of a gait (for building families)."""
    pre = f"rabbit_gait_m{M}"
    bdoc = beta_doc(M)
    n = characterization.chart_size(M)
    chart_doc = (
        f"family chart ({n}): step length [m], hip share of the step [-], hip height [m], "
        f"torso angle at impact [rad], {interior_doc(M)} in the order of beta [rad]"
    )
    chart = ca.SX.sym("chart", n)
    rate = ca.SX.sym("chart_rate", n)
    offsets = ca.SX.sym("offsets", 2)
    knees = ca.SX.sym("knees", 2)
    beta = characterization.family_member(chart, offsets, knees, M, p)
    flat = ca.vec(beta)
    args = ca.vertcat(chart, offsets)
    seeds = ca.horzcat(ca.vertcat(rate, 0, 0), ca.DM([0] * n + [1, 0]), ca.DM([0] * n + [0, 1]))
    jac = ca.jtimes(flat, args, seeds)  # three forward-mode directions
    mod.add(
        f"{pre}_family",
        "Gait-family map: a point of the interpolated chart, deformed by (torso, step) offsets "
        "-> impact-invariant beta and dbeta/d(pace, torso offset, step offset).",
        [
            ("chart", chart, chart_doc),
            ("chart_rate", rate, "d chart / d pace at that point (the interpolant's slope)"),
            ("offsets", offsets, "(torso angle offset [rad], step length offset [m])"),
            ("knees", knees, "knee bend signs (stance, swing) of the family, +-1"),
        ],
        [
            ("beta", beta, bdoc),
            (
                "jac",
                jac,
                f"dbeta/d(pace, torso offset, step offset) ({4 * (M + 1)}x3, rows in the "
                "order of beta)",
            ),
        ],
    )
    mod.add(
        f"{pre}_family_beta",
        "Gait-family map without its Jacobian (the per-tick call of the closed loop): a point "
        "of the interpolated chart, deformed by (torso, step) offsets -> impact-invariant beta.",
        [
            ("chart", chart, chart_doc),
            ("offsets", offsets, "(torso angle offset [rad], step length offset [m])"),
            ("knees", knees, "knee bend signs (stance, swing) of the family, +-1"),
        ],
        [("beta", beta, bdoc)],
    )
    b = ca.SX.sym("beta", 4, M + 1)
    c, k = characterization.chart_of(b, p)
    mod.add(
        f"{pre}_chart",
        "Chart of an impact-invariant gait (the inverse of the family map at zero offsets).",
        [("beta", b, bdoc)],
        [("chart", c, chart_doc), ("knees", k, "knee bend signs (stance, swing), +-1")],
    )


def build_gait_module(p: ModelParams) -> CModule:
    mod = CModule(
        "rabbit_gait", f"Model '{p.name}': VHC gaits, hybrid zero dynamics, speed map.", __name__
    )
    for M in DEGREES:
        add_gait_functions(mod, M, p)
    return mod
