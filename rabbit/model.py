"""rabbit.Model: the compiled single-support dynamics, kinematics and impact map of a biped.

    D(q) ddq + C(q, dq) dq + G(q) = B (u + tau_dist)

q are absolute link angles (stance tibia, stance femur, torso, swing femur, swing tibia),
clockwise from the backward horizontal; the stance foot is the origin (SPEC section 3).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from codegen.dynamics import input_matrix
from codegen.impact import RELABEL
from codegen.params import ModelParams

from ._library import Library, load_library

POINT_NAMES = ("knee_st", "hip", "head", "knee_sw", "foot_sw")


@dataclass(frozen=True)
class ImpactResult:
    """Post-impact state (legs relabeled) and what the impact did."""

    q_plus: np.ndarray  # [rad]
    dq_plus: np.ndarray  # [rad/s]
    impulse: np.ndarray  # (x, y) [N s] on the new stance foot
    liftoff_velocity: np.ndarray  # (x, y) [m/s] of the old stance foot; y >= 0 to lift off


class Model:
    """Compiled functions of one model file. Use `Model.load("rabbit")`."""

    def __init__(self, library: Library):
        self._lib = library
        self.params: ModelParams = library.params
        self.input_matrix: np.ndarray = input_matrix()
        self.relabel_matrix: np.ndarray = RELABEL.copy()
        f = library.functions
        self._D = f["rabbit_mass_matrix"]
        self._C = f["rabbit_coriolis_matrix"]
        self._G = f["rabbit_gravity_vector"]
        self._h = f["rabbit_bias"]
        self._fd = f["rabbit_forward_dynamics"]
        self._grf = f["rabbit_stance_force"]
        self._kin = f["rabbit_kinematics"]
        self._foot = f["rabbit_swing_foot"]
        self._energy = f["rabbit_energy"]
        self._impact = f["rabbit_impact_map"]
        self._zero4 = np.zeros(4)

    @classmethod
    def load(cls, model: str | Path = "rabbit", *, backend: str = "auto") -> Model:
        """Load a built-in model by name ("rabbit", "rabbit-uniform") or a TOML file.

        backend: "auto" (compiled C, CasADi if no compiler), "native" or "casadi".
        """
        return cls(load_library(model, backend))

    @property
    def backend(self) -> str:
        return self._lib.backend

    @property
    def library(self) -> Library:
        return self._lib

    def mass_matrix(self, q) -> np.ndarray:
        """D(q) [kg m^2] (5x5)."""
        return self._D(q)[0]

    def coriolis_matrix(self, q, dq) -> np.ndarray:
        """C(q, dq) (5x5), Christoffel form."""
        return self._C(q, dq)[0]

    def gravity_vector(self, q) -> np.ndarray:
        """G(q) = dV/dq [N m]."""
        return self._G(q)[0]

    def bias(self, q, dq) -> np.ndarray:
        """C(q, dq) dq + G(q) [N m]."""
        return self._h(q, dq)[0]

    def forward_dynamics(self, q, dq, u=None, tau_dist=None) -> np.ndarray:
        """ddq [rad/s^2] for joint torques u and joint disturbance torques tau_dist [N m]."""
        u = self._zero4 if u is None else u
        tau_dist = self._zero4 if tau_dist is None else tau_dist
        return self._fd(q, dq, u, tau_dist)[0]

    def stance_force(self, q, dq, ddq) -> np.ndarray:
        """Ground reaction on the stance foot (F_x, F_y) [N]."""
        return self._grf(q, dq, ddq)[0]

    def kinematics(self, q) -> dict[str, np.ndarray]:
        """Joint positions (knee_st, hip, head, knee_sw, foot_sw) and 'com', each (x, y) [m]."""
        points, com = self._kin(q)
        out = {name: points[:, i] for i, name in enumerate(POINT_NAMES)}
        out["com"] = com
        return out

    def swing_foot(self, q, dq) -> tuple[np.ndarray, np.ndarray]:
        """Swing-foot position [m] and velocity [m/s]."""
        return self._foot(q, dq)

    def energy(self, q, dq) -> tuple[float, float]:
        """Kinetic and potential energy [J]."""
        T, V, _ = self._energy(q, dq)
        return float(T[0]), float(V[0])

    def angular_momentum(self, q, dq) -> float:
        """xi2 = 1^T D(q) dq, the angular momentum about the stance foot (clockwise positive)."""
        return float(self._energy(q, dq)[2][0])

    def impact_map(self, q, dq) -> ImpactResult:
        """Rigid impact of the swing foot, then relabeling (7-DOF model)."""
        qp, dqp, impulse, liftoff = self._impact(q, dq)
        return ImpactResult(qp, dqp, impulse, liftoff)

    def relabel(self, x) -> np.ndarray:
        """q -> (q5, q4, q3, q2, q1); its own inverse."""
        return self.relabel_matrix @ np.asarray(x, dtype=float)
