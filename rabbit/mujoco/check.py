"""Verify the MuJoCo export against rabbit.Model: dynamics of the welded robot and energy.

The welded model (`weld_stance=True`, stance foot a pinned at the origin, no contact) has
rabbit's single-support dynamics after the change of coordinates of rabbit.mujoco.state.
Checks (tests/toolchain/test_mujoco.py bounds each):

* `dynamics_errors`: D, G and the forward dynamics ddq(q, dq, u) at random states against
  `rabbit.Model`, welded model: equal to rounding (~1e-15 relative).
* `energy_drift`: welded model, zero torque, RK4 with a fine step: total energy drift
  over a free fall of the pinned robot (~1e-11 J of 300 J over 0.5 s at 0.1 ms).

The checks of the contact model are in rabbit.mujoco.check_contact.
"""

from __future__ import annotations

import math

import numpy as np

from .mjcf import build, require_mujoco
from .state import T_CHAIN, T_CHAIN_INV, ctrl_from_u, mujoco_state, rabbit_state


def mass_matrix(m, d, q) -> np.ndarray:
    """rabbit's D(q) computed by MuJoCo on the welded model (m, d)."""
    mujoco = require_mujoco()
    d.qpos[:] = T_CHAIN_INV @ (np.asarray(q, float) - math.pi / 2)
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)
    full = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, full)
    return T_CHAIN_INV.T @ full @ T_CHAIN_INV


def gravity_vector(m, d, q) -> np.ndarray:
    """rabbit's G(q) computed by MuJoCo (qfrc_bias at zero velocity) on the welded model."""
    mujoco = require_mujoco()
    d.qpos[:] = T_CHAIN_INV @ (np.asarray(q, float) - math.pi / 2)
    d.qvel[:] = 0.0
    mujoco.mj_forward(m, d)
    return T_CHAIN_INV.T @ d.qfrc_bias


def forward_dynamics(m, d, q, dq, u) -> np.ndarray:
    """rabbit's ddq under joint torques u computed by MuJoCo on the welded model."""
    mujoco = require_mujoco()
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
    from ..model import Model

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
    mujoco = require_mujoco()
    from ..model import Model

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
