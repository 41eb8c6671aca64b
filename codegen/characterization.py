"""Characterization map beta_c = (torso angle, step length) -> impact-invariant beta.

Built around a nominal gait beta_nom (data, an input of the generated functions). Only the
free data are deformed (SPEC section 9), and beta_0, beta_1 are rebuilt by the invariance
map, so every beta it produces is exactly impact invariant:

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


def characterize(beta_c, beta_nom, p: ModelParams):
    """Full beta for beta_c = (torso angle at impact [rad], step length [m])."""
    M = beta_nom.shape[1] - 1
    q_nom, interior_nom = vhc.free_data(beta_nom)
    hip_nom, foot_nom = model_calls(p).joints(q_nom)
    origin = ca.vertcat(0, 0)
    step = beta_c[1]
    share = hip_nom[0] / foot_nom[0]
    hip = ca.vertcat(share * step, hip_nom[1])
    foot = ca.vertcat(step, 0)
    s_st = _knee_sign(origin, q_nom[0], hip_nom)
    s_sw = _knee_sign(foot_nom, q_nom[4], hip_nom)
    q1, q2 = leg_inverse_kinematics(origin, hip, s_st, p)
    q5, q4 = leg_inverse_kinematics(foot, hip, s_sw, p)
    q_minus = ca.vertcat(q1, q2, beta_c[0], q4, q5)
    d_end = q_minus[1:5] - q_nom[1:5]
    d_start = ca.vertcat(q_minus[3], q_minus[2], q_minus[1], q_minus[0]) - ca.vertcat(
        q_nom[3], q_nom[2], q_nom[1], q_nom[0]
    )
    interior = ca.horzcat(
        *[interior_nom[:, k - 2] + (1 - k / M) * d_start + (k / M) * d_end for k in range(2, M)]
    )
    return vhc.invariant_coefficients(q_minus, interior, p)


def nominal_characterization(beta_nom, p: ModelParams):
    """beta_c at which characterize() returns beta_nom: (q3-, step length)."""
    q_nom, _ = vhc.free_data(beta_nom)
    return ca.vertcat(q_nom[2], model_calls(p).joints(q_nom)[1][0])
