"""Map between MuJoCo's state of the exported model and rabbit's, and verify the export.

rabbit's state is (q, dq): five absolute link angles, stance tibia, stance femur, torso,
swing femur, swing tibia, each the angle of the vector from the link's lower joint to its
upper joint, clockwise from the backward horizontal, with the stance foot at the origin.
The MJCF of `rabbit.mjcf` is a chain rooted at foot a: qpos = (x, z, theta_1..theta_5) for
the floating model (x, z: position of foot a) or qpos = theta for the welded one. The
absolute angles of (tibia_a, femur_a, torso, femur_b, tibia_b) are

    a = pi/2 + T theta,   T = lower-triangular matrix of ones,

so q = a when leg a is the stance leg and q = reverse(a) when leg b is; dq maps the same
way through T. Kinetic energy 1/2 dtheta' M dtheta = 1/2 dq' (T^-T M T^-1) dq, so rabbit's
D(q) = T^-T M T^-1 and G(q) = T^-T g_mj, with M from `mj_fullM` and g_mj = qfrc_bias at
zero velocity (welded model). Motor ctrl = rabbit's u with leg a as stance, reversed with
leg b.

Checks (tests/test_mujoco.py bounds each):

* `dynamics_errors`: D, G and the forward dynamics ddq(q, dq, u) at random states against
  `rabbit.Model`, welded model: equal to rounding (~1e-15 relative).
* `energy_drift`: welded model, zero torque, RK4 with a fine step: total energy drift
  over a free fall of the pinned robot (~1e-11 J of 300 J over 0.5 s at 0.1 ms).
* `impact_check`: the floating model with contact, started at a gait's pre-impact state
  (swing foot on the floor, moving down), with the orbit's torques or none; MuJoCo resolves
  the touchdown with its soft contact, and the velocities 2 ms later are compared with
  rabbit's rigid impact map, alone and followed by the rigid single support over the same
  window (which removes the smooth motion from the comparison).
* `stance_check`: single support held by contact against the pinned-foot model under the
  same feedforward torque.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from codegen.params import ModelParams, load_model

from .mjcf import to_mjcf

T_CHAIN = np.tril(np.ones((5, 5)))
"""d a = T_CHAIN d theta: absolute angles of the chain from its hinge angles."""
T_CHAIN_INV = np.linalg.inv(T_CHAIN)
REVERSE = np.eye(5)[::-1].copy()
"""Leg relabeling: (q1..q5) -> (q5..q1); also ctrl <-> u with leg b as stance."""


def _mujoco():
    import mujoco

    return mujoco


def build(params: ModelParams | str = "rabbit", **mjcf_options):
    """(MjModel, MjData) of the exported model; `params` is a ModelParams or a model name."""
    mujoco = _mujoco()
    if not isinstance(params, ModelParams):
        params = load_model(params)
    model = mujoco.MjModel.from_xml_string(to_mjcf(params, **mjcf_options))
    return model, mujoco.MjData(model)


# ---------------------------------------------------------------- coordinate maps


def _split(qpos, qvel):
    qpos, qvel = np.asarray(qpos, float), np.asarray(qvel, float)
    return qpos[-5:], qvel[-5:]


def rabbit_state(qpos, qvel, stance: str = "a") -> tuple[np.ndarray, np.ndarray]:
    """rabbit's (q, dq) from MuJoCo's qpos, qvel (floating or welded), leg `stance` down."""
    theta, dtheta = _split(qpos, qvel)
    a = math.pi / 2 + T_CHAIN @ theta
    da = T_CHAIN @ dtheta
    if stance == "a":
        return a, da
    if stance == "b":
        return REVERSE @ a, REVERSE @ da
    raise ValueError(f"stance must be 'a' or 'b', got {stance!r}")


def _e(a):
    return np.array([-np.cos(a), np.sin(a)])


def _de(a, da):
    return np.array([np.sin(a), np.cos(a)]) * da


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


def foot_forces(m, d) -> tuple[float, float]:
    """Normal force [N] on foot a and foot b (touch sensors) after mj_step / mj_forward."""
    return (
        float(d.sensordata[m.sensor("foot_a_touch").adr[0]]),
        float(d.sensordata[m.sensor("foot_b_touch").adr[0]]),
    )


def mass_matrix(m, d, q) -> np.ndarray:
    """rabbit's D(q) computed by MuJoCo on the welded model (m, d)."""
    mujoco = _mujoco()
    d.qpos[:] = T_CHAIN_INV @ (np.asarray(q, float) - math.pi / 2)
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    return T_CHAIN_INV.T @ full @ T_CHAIN_INV


def gravity_vector(m, d, q) -> np.ndarray:
    """rabbit's G(q) computed by MuJoCo (qfrc_bias at zero velocity) on the welded model."""
    mujoco = _mujoco()
    d.qpos[:] = T_CHAIN_INV @ (np.asarray(q, float) - math.pi / 2)
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)
    return T_CHAIN_INV.T @ d.qfrc_bias


def forward_dynamics(m, d, q, dq, u) -> np.ndarray:
    """rabbit's ddq under joint torques u computed by MuJoCo on the welded model."""
    mujoco = _mujoco()
    d.qpos[:] = T_CHAIN_INV @ (np.asarray(q, float) - math.pi / 2)
    d.qvel[:] = T_CHAIN_INV @ np.asarray(dq, float)
    d.ctrl[:] = ctrl_from_u(u)
    mujoco.mj_forward(m, d)
    return T_CHAIN @ d.qacc


def random_states(n: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n random (q, dq, u): angles within 1 rad of vertical, |dq| <= 3 rad/s, |u| <= 100 N m."""
    rng = np.random.default_rng(seed)
    q = math.pi / 2 + rng.uniform(-1.0, 1.0, (n, 5))
    dq = rng.uniform(-3.0, 3.0, (n, 5))
    u = rng.uniform(-100.0, 100.0, (n, 4))
    return q, dq, u


def _rel(a, b) -> float:
    return float(np.abs(np.asarray(a) - np.asarray(b)).max() / max(np.abs(b).max(), 1e-300))


def dynamics_errors(model: str = "rabbit", n: int = 20, seed: int = 0) -> dict:
    """Max relative error (max |difference| / max |rabbit's|) of D, G and ddq at n random
    states, MuJoCo's welded model against `rabbit.Model.load(model)`."""
    from .model import Model

    rm = Model.load(model)
    m, d = build(rm.params, weld_stance=True)
    out = {"mass_matrix": 0.0, "gravity": 0.0, "forward_dynamics": 0.0}
    for q, dq, u in zip(*random_states(n, seed)):
        out["mass_matrix"] = max(out["mass_matrix"], _rel(mass_matrix(m, d, q), rm.mass_matrix(q)))
        out["gravity"] = max(
            out["gravity"], _rel(gravity_vector(m, d, q), rm.gravity_vector(q).ravel())
        )
        out["forward_dynamics"] = max(
            out["forward_dynamics"],
            _rel(forward_dynamics(m, d, q, dq, u), rm.forward_dynamics(q, dq, u).ravel()),
        )
    out["states"] = n
    return out


# ---------------------------------------------------------------- energy


def energy_drift(
    model: str = "rabbit",
    *,
    duration: float = 0.5,
    timestep: float = 1e-4,
    q0=None,
    dq0=None,
) -> dict:
    """Zero-torque motion of the welded robot (stance foot pinned), RK4 at `timestep`.

    Starts at (q0, dq0) (default: a nearly upright pose with 1 rad/s on every link), and
    returns the initial energy E0 [J], its agreement with rabbit's energy, the largest
    |E(t) - E0| [J] and that divided by E_scale = max kinetic energy reached [J].
    """
    mujoco = _mujoco()
    from .model import Model

    rm = Model.load(model)
    m, d = build(rm.params, weld_stance=True, timestep=timestep, integrator="RK4")
    q0 = np.array([1.75, 1.45, 1.6, 1.7, 1.9]) if q0 is None else np.asarray(q0, float)
    dq0 = np.ones(5) if dq0 is None else np.asarray(dq0, float)
    d.qpos[:], d.qvel[:] = mujoco_state(q0, dq0, rm.params, welded=True)
    mujoco.mj_forward(m, d)
    T0, V0 = rm.energy(q0, dq0)
    e0 = float(d.energy.sum())
    drift, kinetic = 0.0, float(d.energy[1])
    for _ in range(int(round(duration / timestep))):
        mujoco.mj_step(m, d)
        mujoco.mj_forward(m, d)  # energy of the new state
        drift = max(drift, abs(float(d.energy.sum()) - e0))
        kinetic = max(kinetic, float(d.energy[1]))
    q, dq = rabbit_state(d.qpos, d.qvel)
    T1, V1 = rm.energy(q, dq)
    return {
        "E0": e0,
        "E0_vs_rabbit": abs(e0 - (T0 + V0)),
        "max_drift": drift,
        "relative_drift": drift / kinetic,
        "E_scale": kinetic,
        "rabbit_energy_end_drift": abs((T1 + V1) - (T0 + V0)),
        "duration": duration,
        "timestep": timestep,
    }


# ---------------------------------------------------------------- impact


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
    mjcf_options go to `rabbit.mjcf.to_mjcf`.
    """
    mujoco = _mujoco()
    from .gait import load_gait
    from .model import Model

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


# ---------------------------------------------------------------- single support on contact


def stance_check(
    gait=None,
    *,
    model: str = "rabbit",
    duration: float = 0.1,
    friction: float = 0.7,
    **mjcf_options,
) -> dict:
    """Single support held by contact against the pinned-foot model, same torques.

    Starts the floating MuJoCo robot at a gait's post-impact orbit state (leg a as stance)
    and applies the orbit's torque as a feedforward schedule in the measured phase theta =
    q1 (linear interpolation of the orbit's nodes), which is no stabilizing controller; the
    rigid reference (rabbit.Model, foot pinned, RK4) gets the same schedule. Returns the
    largest |q_mj - q_rigid| [rad] and |dq_mj - dq_rigid| [rad/s] over `duration` [s], the
    stance foot's largest displacement [m] (the foot sphere rolls by its radius times the
    tibia's rotation, 0.1 mm per rad, and may slip or sink), the least stance normal force
    [N] and the largest swing-foot normal force [N] (a scuff, which the pinned model
    ignores: the swing foot starts on the floor).
    """
    mujoco = _mujoco()
    from .gait import load_gait
    from .hybrid import post_impact_orbit_state
    from .model import Model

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
