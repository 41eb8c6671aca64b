"""Constants of the model and of the validity verdict, with no CasADi: the one home of what
both the symbolic layer (codegen) and the runtime (rabbit) need, so that `import rabbit`
does not load CasADi.

Conventions: q are absolute link angles (stance tibia, stance femur, torso, swing femur,
swing tibia); the actuated relative angles are phi = RELATIVE_ANGLES q; B = (dphi/dq)^T.
"""

from __future__ import annotations

import numpy as np

N_DOF = 5
N_ACT = 4

# phi = (q2 - q1, q3 - q2, q3 - q4, q4 - q5): stance knee, stance hip, swing hip, swing knee.
RELATIVE_ANGLES = np.array(
    [
        [-1.0, 1.0, 0.0, 0.0, 0.0],
        [0.0, -1.0, 1.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, -1.0, 0.0],
        [0.0, 0.0, 0.0, 1.0, -1.0],
    ]
)


def input_matrix() -> np.ndarray:
    """B = (d phi / d q)^T (5x4); 1^T B = 0."""
    return RELATIVE_ANGLES.T.copy()


RELABEL = np.eye(N_DOF)[::-1].copy()
"""q+ = R q-: the legs swap roles, q -> (q5, q4, q3, q2, q1), positions and velocities."""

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


def decode_violations(mask: float) -> tuple[list[str], list[str]]:
    """(failure reasons, warnings) named in a violation bitmask: an integer, or the double
    that the generated margins functions return."""
    m = int(round(float(mask)))
    failures, warnings = [], []
    for k, (name, _) in enumerate(REASONS):
        if m >> k & 1:
            (warnings if (1 << k) & WARNING_BITS else failures).append(name)
    return failures, warnings


N_SUBSTEPS_MAX = 16
"""Most RK4 substeps one call of rabbit_control_m<M>_step can take (a runtime input n;
RABBIT_N_SUBSTEPS_MAX of the generated header)."""


PAPER_GAINS = (
    (75.0, 75.0, 75.0, 75.0),
    (90.0, 90.0, 90.0, 150.0),
    (150.0, 150.0, 300.0, 300.0),
    (75.0, 75.0, 75.0, 150.0),
)
"""FLBS gains of the paper's Table 1, rows k, lambda1, lambda2, lambda3, one column per
channel (outputs q2..q5): the defaults of the runtime, the scenarios and RABBIT_PAPER_GAINS."""

DEFAULT_EPS = 0.1
"""Default boundary layer eps of sgn(S_L) = tanh(S_L / eps) (not in the paper, which uses
sign(S_L); sign chatters in fixed-step RK4)."""
