"""Characterization map beta_c = (torso angle, step length) -> impact-invariant beta.

Built around a nominal gait beta_nom (data, an input of the generated functions). Only the
free data are deformed (docs/gaits.md, "The characterization map"), and beta_0, beta_1
are rebuilt by the invariance map, so every beta it produces is exactly impact invariant:

* pre-impact pose: the hip keeps its nominal height h and its nominal share a/L of the
  step; each leg reaches its foot by two-link inverse kinematics with the nominal knee
  direction; the torso angle at impact is beta_c[0];
* interior columns k = 2..M-1: nominal plus (1 - k/M) dbeta_0 + (k/M) dbeta_M, the changes
  of the end columns, so the torso knob is one offset on every torso coefficient.

At beta_c = (q3- of beta_nom, step length of beta_nom) it returns beta_nom. The map is smooth
while both knees stay bent (hip-foot distance below l_f + l_t); the distance is clipped just
below full extension so that no input gives NaN, and such poses fail the guard check.
"""

from __future__ import annotations

import casadi as ca

from . import kinematics, vhc
from .model_calls import model_calls
from .params import ModelParams

KNEE_EXTENSION_LIMIT = 1.0 - 1e-6


def _angle_of(v):
    """Absolute angle of vector v (clockwise from -x): v = |v| (-cos a, sin a)."""
    return ca.atan2(v[1], -v[0])


def leg_inverse_kinematics(foot, hip, knee_sign, p: ModelParams):
    """(tibia angle, femur angle) placing the foot-to-hip leg, knee on side knee_sign."""
    lt, lf = p.tibia.length, p.femur.length
    v = hip - foot
    d = ca.fmin(ca.norm_2(v), KNEE_EXTENSION_LIMIT * (lt + lf))
    cos_gamma = (lt**2 + d**2 - lf**2) / (2 * lt * d)
    gamma = ca.acos(ca.fmin(ca.fmax(cos_gamma, -1.0), 1.0))
    tibia = _angle_of(v) + knee_sign * gamma
    knee = foot + lt * kinematics.link_direction(tibia)
    femur = _angle_of(hip - knee)
    return tibia, femur


def _knee_sign(foot, tibia_angle, hip):
    return ca.sign(tibia_angle - _angle_of(hip - foot))


def _guard_pose(step, share, hip_height, torso, knee_signs, p: ModelParams):
    """Pre-impact pose on the guard: swing foot at (step, 0), hip at (share step, height)."""
    origin = ca.vertcat(0, 0)
    hip = ca.vertcat(share * step, hip_height)
    q1, q2 = leg_inverse_kinematics(origin, hip, knee_signs[0], p)
    q5, q4 = leg_inverse_kinematics(ca.vertcat(step, 0), hip, knee_signs[1], p)
    return ca.vertcat(q1, q2, torso, q4, q5)


def _pose_parameters(q_minus, p: ModelParams):
    """(step, hip share of the step, hip height, knee signs) of a pose on the guard."""
    hip, foot = model_calls(p).joints(q_minus)
    signs = (_knee_sign(ca.vertcat(0, 0), q_minus[0], hip), _knee_sign(foot, q_minus[4], hip))
    return foot[0], hip[0] / foot[0], hip[1], signs


def _deformed_interior(interior_ref, q_ref, q_new, M: int):
    """Interior columns plus (1 - k/M) dbeta_0 + (k/M) dbeta_M of the end-column changes."""
    d_end = q_new[1:5] - q_ref[1:5]
    d_start = ca.vertcat(q_new[3], q_new[2], q_new[1], q_new[0]) - ca.vertcat(
        q_ref[3], q_ref[2], q_ref[1], q_ref[0]
    )
    return ca.horzcat(
        *[interior_ref[:, k - 2] + (1 - k / M) * d_start + (k / M) * d_end for k in range(2, M)]
    )


def characterize(beta_c, beta_nom, p: ModelParams):
    """Full beta for beta_c = (torso angle at impact [rad], step length [m])."""
    M = beta_nom.shape[1] - 1
    q_nom, interior_nom = vhc.free_data(beta_nom)
    _, share, height, signs = _pose_parameters(q_nom, p)
    q_minus = _guard_pose(beta_c[1], share, height, beta_c[0], signs, p)
    interior = _deformed_interior(interior_nom, q_nom, q_minus, M)
    return vhc.invariant_coefficients(q_minus, interior, p)


def chart_size(M: int) -> int:
    """Family chart: (step, hip share, hip height, torso angle) and the 4 (M - 2) interior."""
    return 4 + 4 * (M - 2)


def chart_of(beta, p: ModelParams):
    """(chart, knee signs) of an invariant beta: the guard pose as (step length, hip share of
    the step, hip height, torso angle at impact), then the interior columns (column-major)."""
    q_minus, interior = vhc.free_data(beta)
    step, share, height, signs = _pose_parameters(q_minus, p)
    chart = ca.vertcat(step, share, height, q_minus[2], ca.vec(interior))
    return chart, ca.vertcat(*signs)


def family_member(chart, offsets, knees, M: int, p: ModelParams):
    """beta at a point of a gait family's chart, deformed by offsets = (torso angle [rad],
    step length [m]) exactly as characterize() deforms a nominal gait.

    The chart keeps the pre-impact pose on the guard for any value (the pose is rebuilt by
    leg inverse kinematics), so an interpolated chart is a valid gait description; beta_0 and
    beta_1 come from the invariance map, so every output is exactly impact invariant.
    """
    step, share, height, torso = chart[0], chart[1], chart[2], chart[3]
    interior = ca.reshape(chart[4:], 4, M - 2)
    signs = (knees[0], knees[1])
    q_ref = _guard_pose(step, share, height, torso, signs, p)
    q_new = _guard_pose(step + offsets[1], share, height, torso + offsets[0], signs, p)
    return vhc.invariant_coefficients(q_new, _deformed_interior(interior, q_ref, q_new, M), p)


def nominal_characterization(beta_nom, p: ModelParams):
    """beta_c at which characterize() returns beta_nom: (q3-, step length)."""
    q_nom, _ = vhc.free_data(beta_nom)
    return ca.vertcat(q_nom[2], model_calls(p).joints(q_nom)[1][0])
