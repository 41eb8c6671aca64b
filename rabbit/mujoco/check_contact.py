"""Verify the MuJoCo export's contact against rabbit's rigid model: touchdown and stance.

* `impact_check`: the floating model with contact, started at a gait's pre-impact state
  (swing foot on the floor, moving down), with the orbit's torques or none; MuJoCo resolves
  the touchdown with its soft contact, and the velocities 2 ms later are compared with
  rabbit's rigid impact map, alone and followed by the rigid single support over the same
  window (which removes the smooth motion from the comparison).
* `stance_check`: single support held by contact against the pinned-foot model under the
  same feedforward torque.

tests/toolchain/test_mujoco.py bounds each.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .mjcf import build, require_mujoco
from .state import ctrl_from_u, mujoco_state, rabbit_state, swing_foot_offset, u_from_ctrl


@dataclass
class ImpactReport:
    """Result of `impact_check`; velocities in rabbit's relabeled coordinates (new stance)."""

    dq_mujoco: np.ndarray  # after the MuJoCo touchdown, at t_end
    dq_rigid: np.ndarray  # rabbit's rigid impact map
    dq_rigid_then_flow: np.ndarray  # rigid model, same torques, impact at first contact
    t_end: float  # [s] when the comparison is made
    strike_duration: float  # [s] first contact until the foot's speed < 1 % of its initial
    impulse_mujoco: np.ndarray  # (x, y) [N s] on the new stance foot during the strike
    impulse_rigid: np.ndarray
    liftoff_velocity_y: float  # [m/s] old stance foot, MuJoCo, at t_end
    liftoff_velocity_y_rigid: float
    max_slip: float  # [m] largest x travel of the new stance foot after its first contact step
    max_rise: float  # [m] highest the new stance foot gets after the strike (0: it stays)
    max_contact_gap: float  # [s] longest loss of contact of the new stance foot after touchdown
    settings: dict = field(default_factory=dict)

    def differences(self) -> dict:
        """Per-link |dq_mujoco - reference| / max |dq_rigid| for both references, and the
        max over links."""
        scale = float(np.abs(self.dq_rigid).max())
        raw = np.abs(self.dq_mujoco - self.dq_rigid) / scale
        flow = np.abs(self.dq_mujoco - self.dq_rigid_then_flow) / scale
        return {
            "per_link_vs_rigid": raw,
            "per_link_vs_rigid_then_flow": flow,
            "max_vs_rigid": float(raw.max()),
            "max_vs_rigid_then_flow": float(flow.max()),
            "per_link_relative_to_own": np.abs(self.dq_mujoco - self.dq_rigid_then_flow)
            / np.maximum(np.abs(self.dq_rigid_then_flow), 1e-12),
        }


def pre_impact_state(gait) -> tuple[np.ndarray, np.ndarray]:
    """(q-, dq-) at the end of a step on a gait's periodic orbit.

    q- = (theta-, beta_M) with theta- = beta[3, 0]; dq- = Phi'(theta-) dtheta-, with
    Phi' = (1, M (beta_M - beta_{M-1}) / (theta- - theta+)) and dtheta- the orbit's last
    phase velocity.
    """
    beta, M = gait.beta, gait.M
    th_m, th_p = beta[3, 0], beta[3, M]
    q = np.concatenate([[th_m], beta[:, M]])
    dphi = np.concatenate([[1.0], M * (beta[:, M] - beta[:, M - 1]) / (th_m - th_p)])
    theta_dot = float(gait.orbit()["theta_dot"][-1])
    return q, dphi * theta_dot


def _rk4_flow(rm, q, dq, u, duration: float, h: float = 1e-5):
    """rabbit's single support under constant torque u, RK4, for `duration` [s]."""
    q, dq = np.asarray(q, float).ravel(), np.asarray(dq, float).ravel()
    if duration <= 0:
        return q, dq
    n = max(1, int(math.ceil(duration / h)))
    h = duration / n
    x = np.concatenate([q, dq])

    def f(x):
        return np.concatenate([x[5:], rm.forward_dynamics(x[:5], x[5:], u).ravel()])

    for _ in range(n):
        k1 = f(x)
        k2 = f(x + 0.5 * h * k1)
        k3 = f(x + 0.5 * h * k2)
        k4 = f(x + h * k3)
        x = x + h / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x[:5], x[5:]


def impact_check(
    gait=None,
    *,
    model: str = "rabbit",
    friction: float = 0.7,
    settle: float = 2e-3,
    torque: str = "orbit",
    **mjcf_options,
) -> ImpactReport:
    """Drop the floating MuJoCo robot on a gait's pre-impact state and compare the velocities
    after the touchdown with rabbit's rigid impact map.

    gait: a `rabbit.gait.Gait` (default: the family's 1.0 m/s member). torque: "orbit"
    applies the orbit's pre-impact torque u- until the swing foot's first contact, then its
    post-impact torque u+ (on the relabeled legs), as a controller tracking the orbit would;
    "zero" applies none. Both are clipped to the motors' torque limit. (Finite torques do
    not change a rigid impact, but they decide whether the new stance foot stays down
    afterwards.) The comparison is made `settle` [s] after the start (2 ms; the strike is
    over by then) against two references: the rigid map alone, and the rigid model over the
    same window with the same torque history and the impact at the start of the step in
    which MuJoCo first felt the contact.
    mjcf_options go to `rabbit.mujoco.mjcf.to_mjcf`.
    """
    mujoco = require_mujoco()
    from ..gait import load_gait
    from ..model import Model

    rm = Model.load(model)
    if gait is None:
        gait = load_gait("family", model=model).gait([1.0, 0.0, 0.0])
    if torque == "orbit":
        tau = np.asarray(gait.orbit()["torque"], float)
        u_minus, u_plus = tau[:, -1].copy(), tau[:, 0].copy()
    elif torque == "zero":
        u_minus, u_plus = np.zeros(4), np.zeros(4)
    else:
        raise ValueError(f"torque must be 'orbit' or 'zero', got {torque!r}")
    q_m, dq_m = pre_impact_state(gait)
    m, d = build(rm.params, friction=friction, **mjcf_options)
    limit = float(m.actuator_ctrlrange[0, 1])  # MuJoCo clamps ctrl; the rigid model must too
    u_minus, u_plus = np.clip(u_minus, -limit, limit), np.clip(u_plus, -limit, limit)
    d.qpos[:], d.qvel[:] = mujoco_state(q_m, dq_m, rm.params, stance="a")
    d.ctrl[:] = ctrl_from_u(u_minus, "a")
    mujoco.mj_forward(m, d)
    off0, doff0 = swing_foot_offset(q_m, dq_m, rm.params)
    speed0 = float(np.linalg.norm(doff0))
    x_touch = float(off0[0])
    foot_b, floor = m.geom("foot_b").id, m.geom("floor").id
    dt = m.opt.timestep
    n_steps = int(round(settle / dt))
    impulse = np.zeros(2)
    touched_at, strike_end, last_contact = None, None, None
    max_gap, max_slip, max_rise = 0.0, 0.0, 0.0
    force = np.zeros(6)
    for k in range(n_steps):
        mujoco.mj_step(m, d)
        t = (k + 1) * dt
        in_contact = False
        for i in range(d.ncon):
            c = d.contact[i]
            if {c.geom1, c.geom2} != {foot_b, floor}:
                continue
            mujoco.mj_contactForce(m, d, i, force)
            if force[0] <= 0:
                continue
            in_contact = True
            # contact frame rows: normal, tangent 1, tangent 2; the force acts on geom2
            world = c.frame.reshape(3, 3).T @ force[:3]
            if c.geom2 != foot_b:
                world = -world
            if strike_end is None:
                impulse += dt * np.array([world[0], world[2]])
        # foot b from the state just reached: foot a (the base) plus the leg offset
        q_a, dq_a = rabbit_state(d.qpos, d.qvel, stance="a")
        off, doff = swing_foot_offset(q_a, dq_a, rm.params)
        pos_b, vel_b = d.qpos[:2] + off, d.qvel[:2] + doff
        if in_contact:
            if touched_at is None:
                touched_at = t - dt  # the step that began at t - dt felt the contact
                x_touch = float(pos_b[0])
                d.ctrl[:] = ctrl_from_u(u_plus, "b")
            elif last_contact is not None:
                max_gap = max(max_gap, t - last_contact - dt)
            last_contact = t
        if touched_at is not None:
            max_slip = max(max_slip, abs(pos_b[0] - x_touch))
            if strike_end is None and np.linalg.norm(vel_b) < 0.01 * speed0:
                strike_end = t
            if strike_end is not None:
                max_rise = max(max_rise, pos_b[1])
    if touched_at is None:
        raise RuntimeError(f"the swing foot never touched the floor within {settle} s")
    _, dq_p = rabbit_state(d.qpos, d.qvel, stance="b")
    impact = rm.impact_map(q_m, dq_m)
    dq_rigid = np.asarray(impact.dq_plus, float).ravel()
    q1, dq1 = _rk4_flow(rm, q_m, dq_m, u_minus, touched_at)
    after = rm.impact_map(q1, dq1)
    # the step that felt the contact still ran with u- (on the legs as they were): so must
    # the reference, then u+
    q2, dq2 = _rk4_flow(rm, after.q_plus, after.dq_plus, u_from_ctrl(ctrl_from_u(u_minus), "b"), dt)
    _, dq_flow = _rk4_flow(rm, q2, dq2, u_plus, settle - touched_at - dt)
    return ImpactReport(
        dq_mujoco=dq_p,
        dq_rigid=dq_rigid,
        dq_rigid_then_flow=dq_flow,
        t_end=settle,
        strike_duration=float("nan") if strike_end is None else strike_end - touched_at,
        impulse_mujoco=impulse,
        impulse_rigid=np.asarray(impact.impulse, float).ravel(),
        liftoff_velocity_y=float(d.qvel[1]),  # foot a, the old stance foot, is the base
        liftoff_velocity_y_rigid=float(np.asarray(impact.liftoff_velocity).ravel()[1]),
        max_slip=max_slip,
        max_rise=max_rise,
        max_contact_gap=max_gap,
        settings={
            "timestep": dt,
            "solref": m.geom_solref[foot_b].tolist(),
            "solimp": m.geom_solimp[foot_b].tolist(),
            "friction": friction,
            "impratio": float(m.opt.impratio),
            "torque": torque,
            "u_minus": u_minus.tolist(),
            "u_plus": u_plus.tolist(),
            "touched_at": touched_at,
        },
    )


def stance_check(
    gait=None,
    *,
    model: str = "rabbit",
    duration: float = 0.1,
    friction: float = 0.7,
    **mjcf_options,
) -> dict:
    """Single support held by contact against the pinned-foot model, same torques.

    Starts the floating MuJoCo robot at a gait's post-impact orbit state (leg a as stance;
    the C core's start, so it needs a C compiler) and applies the orbit's torque as a
    feedforward schedule in the measured phase theta = q1 (linear interpolation of the
    orbit's nodes), which is no stabilizing controller; the rigid reference (rabbit.Model,
    foot pinned, RK4) gets the same schedule. Returns the largest |q_mj - q_rigid| [rad] and
    |dq_mj - dq_rigid| [rad/s] over `duration` [s], the stance foot's largest displacement
    [m] (the foot sphere rolls by its radius times the tibia's rotation, 0.1 mm per rad, and
    may slip or sink), the least stance normal force [N] and the largest swing-foot normal
    force [N] (a scuff, which the pinned model ignores: the swing foot starts on the floor).
    """
    mujoco = require_mujoco()
    from ..gait import load_gait
    from ..model import Model
    from ..sim.orbit_start import post_impact_orbit_state

    rm = Model.load(model)
    if gait is None:
        gait = load_gait("family", model=model).gait([1.0, 0.0, 0.0])
    orbit = gait.orbit()
    theta_nodes, tau_nodes = np.asarray(orbit["theta"]), np.asarray(orbit["torque"])
    m, d = build(rm.params, friction=friction, **mjcf_options)
    limit = float(m.actuator_ctrlrange[0, 1])

    def schedule(q) -> np.ndarray:
        u = np.array([np.interp(q[0], theta_nodes, row) for row in tau_nodes])
        return np.clip(u, -limit, limit)

    q0, dq0 = post_impact_orbit_state(rm.library, gait.beta)
    d.qpos[:], d.qvel[:] = mujoco_state(q0, dq0, rm.params, stance="a")
    mujoco.mj_forward(m, d)
    dt = m.opt.timestep
    touch = m.sensor("foot_a_touch").adr[0]
    touch_swing = m.sensor("foot_b_touch").adr[0]
    x = np.concatenate([q0, dq0])

    def f(x, u):
        return np.concatenate([x[5:], rm.forward_dynamics(x[:5], x[5:], u).ravel()])

    dev_q = dev_dq = foot_dev = swing_force = 0.0
    f_min = math.inf
    for k in range(int(round(duration / dt))):
        q_mj, _ = rabbit_state(d.qpos, d.qvel, stance="a")
        d.ctrl[:] = ctrl_from_u(schedule(q_mj), "a")
        mujoco.mj_step(m, d)
        if k > 0:  # the first step starts the contact from zero force
            f_min = min(f_min, float(d.sensordata[touch]))
        swing_force = max(swing_force, float(d.sensordata[touch_swing]))
        u = schedule(x[:5])
        k1 = f(x, u)
        k2 = f(x + 0.5 * dt * k1, u)
        k3 = f(x + 0.5 * dt * k2, u)
        k4 = f(x + dt * k3, u)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        q_mj, dq_mj = rabbit_state(d.qpos, d.qvel, stance="a")
        dev_q = max(dev_q, float(np.abs(q_mj - x[:5]).max()))
        dev_dq = max(dev_dq, float(np.abs(dq_mj - x[5:]).max()))
        foot_dev = max(foot_dev, float(np.abs(d.qpos[:2]).max()))
    return {
        "max_q_difference": dev_q,
        "max_dq_difference": dev_dq,
        "max_stance_foot_displacement": foot_dev,
        "min_normal_force": f_min,
        "max_swing_foot_force": swing_force,
        "duration": duration,
        "timestep": dt,
    }
