"""Map between MuJoCo's state of the exported model and rabbit's; measure the feet.

rabbit's state is (q, dq): five absolute link angles, stance tibia, stance femur, torso,
swing femur, swing tibia, each the angle of the vector from the link's lower joint to its
upper joint, clockwise from the backward horizontal, with the stance foot at the origin.
The MJCF of `rabbit.mujoco.mjcf` is a chain rooted at foot a: qpos = (x, z, theta_1..theta_5)
for the floating model (x, z: position of foot a) or qpos = theta for the welded one. The
absolute angles of (tibia_a, femur_a, torso, femur_b, tibia_b) are

    a = pi/2 + T theta,   T = lower-triangular matrix of ones,

so q = a when leg a is the stance leg and q = reverse(a) when leg b is; dq maps the same
way through T. Kinetic energy 1/2 dtheta' M dtheta = 1/2 dq' (T^-T M T^-1) dq, so rabbit's
D(q) = T^-T M T^-1 and G(q) = T^-T g_mj, with M from `mj_fullM` and g_mj = qfrc_bias at
zero velocity (welded model). Motor ctrl = rabbit's u with leg a as stance, reversed with
leg b.

The measurements the MuJoCo plant's loop takes every tick (`rabbit_state`, `world_feet`,
`floor_contact`) are written in operations whose result does not depend on the CPU or the
BLAS: T theta as a running sum (`np.cumsum`, left to right), the relabeling as a reversal,
cos and sin from the C library (`math`), |F_t| as sqrt(F_1^2 + F_2^2). The loop's C driver
(rabbit/mujoco/c/rabbit_mj_loop.c) does the same operations in the same order, so both
loops measure the same bits.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from rabbit_codegen.params import ModelParams

from .mjcf import require_mujoco

T_CHAIN = np.tril(np.ones((5, 5)))
"""d a = T_CHAIN d theta: absolute angles of the chain from its hinge angles."""
T_CHAIN_INV = np.linalg.inv(T_CHAIN)
REVERSE = np.eye(5)[::-1].copy()
"""Leg relabeling: (q1..q5) -> (q5..q1); also ctrl <-> u with leg b as stance."""


def _split(qpos, qvel) -> tuple[np.ndarray, np.ndarray]:
    qpos, qvel = np.asarray(qpos, float), np.asarray(qvel, float)
    return qpos[-5:], qvel[-5:]


def rabbit_state(qpos, qvel, stance: str = "a") -> tuple[np.ndarray, np.ndarray]:
    """rabbit's (q, dq) from MuJoCo's qpos, qvel (floating or welded), leg `stance` down."""
    theta, dtheta = _split(qpos, qvel)
    a = math.pi / 2 + np.cumsum(theta)  # T_CHAIN @ theta, summed in order (module doc)
    da = np.cumsum(dtheta)
    if stance == "a":
        return a, da
    if stance == "b":
        return a[::-1].copy(), da[::-1].copy()
    raise ValueError(f"stance must be 'a' or 'b', got {stance!r}")


def _e(a):
    a = float(a)
    return np.array([-math.cos(a), math.sin(a)])


def _de(a, da):
    a = float(a)
    return np.array([math.sin(a), math.cos(a)]) * da


def swing_foot_offset(q, dq, params: ModelParams) -> tuple[np.ndarray, np.ndarray]:
    """Swing foot minus stance foot, position [m] and velocity [m/s], in rabbit's (x, y)."""
    lt, lf = params.tibia.length, params.femur.length
    coeff = (lt, lf, 0.0, -lf, -lt)
    pos = sum(c * _e(q[i]) for i, c in enumerate(coeff))
    vel = sum(c * _de(q[i], dq[i]) for i, c in enumerate(coeff))
    return pos, vel


def mujoco_state(
    q,
    dq,
    params: ModelParams,
    *,
    stance: str = "a",
    foot=(0.0, 0.0),
    foot_velocity=(0.0, 0.0),
    welded: bool = False,
) -> tuple[np.ndarray, np.ndarray]:
    """MuJoCo (qpos, qvel) of rabbit's (q, dq) with the stance foot at `foot` (x, y) [m],
    moving at `foot_velocity` [m/s] (0 for a foot on the ground). welded: the 5-DOF model
    (stance must be 'a' and the foot at the origin)."""
    q, dq = np.asarray(q, float), np.asarray(dq, float)
    foot, foot_velocity = np.asarray(foot, float), np.asarray(foot_velocity, float)
    if stance == "a":
        a, da = q, dq
        base, dbase = foot, foot_velocity
    elif stance == "b":
        a, da = REVERSE @ q, REVERSE @ dq
        off, doff = swing_foot_offset(q, dq, params)
        base, dbase = foot + off, foot_velocity + doff
    else:
        raise ValueError(f"stance must be 'a' or 'b', got {stance!r}")
    theta = T_CHAIN_INV @ (a - math.pi / 2)
    dtheta = T_CHAIN_INV @ da
    if welded:
        if stance != "a" or np.any(foot) or np.any(foot_velocity):
            raise ValueError("the welded model pins foot a at the origin")
        return theta, dtheta
    return np.concatenate([base, theta]), np.concatenate([dbase, dtheta])


def ctrl_from_u(u, stance: str = "a") -> np.ndarray:
    """Motor ctrl (knee_a, hip_a, hip_b, knee_b) from rabbit's u (stance knee, stance hip,
    swing hip, swing knee)."""
    u = np.asarray(u, float)
    return u.copy() if stance == "a" else u[::-1].copy()


def u_from_ctrl(ctrl, stance: str = "a") -> np.ndarray:
    """Inverse of `ctrl_from_u`."""
    return ctrl_from_u(ctrl, stance)


def world_feet(
    qpos, qvel, stance: str, params: ModelParams
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(stance foot pos, vel, swing foot pos, vel) in world (x, z) from the floating model's
    joint state."""
    q_a, dq_a = rabbit_state(qpos, qvel, "a")
    off, doff = swing_foot_offset(q_a, dq_a, params)
    pa, va = np.asarray(qpos[:2], float), np.asarray(qvel[:2], float)
    pb, vb = pa + off, va + doff
    return (pa, va, pb, vb) if stance == "a" else (pb, vb, pa, va)


def floor_contact(m, d, foot: int, floor: int, force: Any = None) -> tuple[float, float, float]:
    """MuJoCo's contact force between geoms `foot` and `floor` in the last step (computed at
    that step's start state): normal [N], tangential [N], largest |F_t| / F_n. force: a
    6-vector to reuse as mj_contactForce's output."""
    mujoco = require_mujoco()
    force = np.zeros(6) if force is None else force
    fn, ft, ratio = 0.0, 0.0, 0.0
    for i in range(d.ncon):
        c = d.contact[i]
        if foot not in (c.geom1, c.geom2) or floor not in (c.geom1, c.geom2):
            continue
        mujoco.mj_contactForce(m, d, i, force)
        if force[0] > 0:
            tangential = math.sqrt(force[1] * force[1] + force[2] * force[2])
            fn += force[0]
            ft += tangential
            ratio = max(ratio, tangential / force[0])
    return fn, ft, ratio
