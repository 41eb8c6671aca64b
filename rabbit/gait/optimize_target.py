"""What a nominal gait optimization must achieve (GaitTarget, the committed TARGETS) and
what it returns (GaitResult); rabbit.gait.optimize runs it."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

from .robust_torque import check_option


@dataclass(frozen=True)
class GaitTarget:
    """What a nominal gait must achieve; None leaves a quantity free."""

    name: str
    M: int = 3
    speed: float = 1.0  # [m/s]
    torso: float | None = 1.65  # torso angle at impact [rad]
    torso_range: tuple[float, float] | None = None  # bounds when torso is None [rad]
    step_length: float | None = 0.7  # [m]
    torque_limit: float = 150.0  # peak |u| [N m]
    mu: float = 0.7
    min_normal_force: float = 20.0  # [N]
    min_clearance_mid: float = 0.01  # [m]
    # margins kept on the optimizer's coarser grid, so the fine-grid check passes
    mu_margin: float = 0.05
    stance_friction_max: float | None = None  # tighter bound on |F_x/F_y| at the nominal
    force_margin: float = 10.0
    clearance_margin: float = 0.01
    delta2_max: float = 0.9
    min_hip_height: float = 0.65  # at impact [m]; rules out deep-crouch optima
    knee_bend_min: float = 0.05  # [rad], on every Bezier coefficient (convex hull)
    leg_deviation: float = 1.0  # max |beta_k - linear interpolation of the end columns| [rad]
    torso_deviation: float = 0.4  # the same for the torso row [rad]
    nodes: int = 24
    continuation_step: float = 0.1  # [m/s]
    start_from: str | None = None  # a committed gait to degree-elevate as the start
    speed_path: tuple[float, ...] = ()  # intermediate speeds of a continuation [m/s]
    proximity: float = 0.0  # weight of |z - z_ref|^2 in the cost (gait families)
    robust_speed: float = 0.0  # contact limits also at (1 +- robust_speed) x the orbit speed
    # contact limits for u + d, d in a set of size D = robust_torque [N m] (0 = off):
    # "both" ([-D, D]^4), "positive" ([0, D]^4), "negative", "all-joints" (t D (1, 1, 1, 1),
    # t in [0, 1]) or "all-joints-both" (t in [-1, 1]), at the phases sigma in the window
    # (rabbit.gait.robust_torque.SIGNS)
    robust_torque: float = 0.0
    robust_torque_sign: str = "both"
    robust_torque_window: tuple[float, float] = (0.0, 1.0)
    model: str = "rabbit"

    def __post_init__(self) -> None:
        check_option(self.robust_torque, self.robust_torque_sign, self.robust_torque_window)
        window = tuple(float(w) for w in self.robust_torque_window)
        object.__setattr__(self, "robust_torque_window", window)  # hashable, from JSON too


@dataclass
class GaitResult:
    """An optimized gait: its Bezier coefficients, target, orbit quantities, fine-grid
    margins and verdict, and the solver's report; `write` stores it as JSON."""

    name: str
    M: int
    beta: list
    target: dict
    speed: float
    step_length: float
    step_time: float
    delta2: float
    peak_torque: float
    margins: dict
    valid: bool
    violations: list
    solver: dict = field(default_factory=dict)
    model: dict = field(default_factory=dict)  # rabbit.gait.model_record

    def write(self, path: Path) -> None:
        path.write_text(json.dumps(asdict(self), indent=2) + "\n")


class GaitOptimizationError(RuntimeError):
    """IPOPT did not reach a valid gait; nothing is written."""


TARGETS = {
    # M = 3 cannot hold the paper's start point under 150 N m: the bound is
    # raised and the peak torque is reported as a warning by the margins.
    # Stance friction is held well below mu at the nominal point so the torso knob has room.
    "paper": GaitTarget(
        "paper",
        M=3,
        speed=1.0,
        torso=1.65,
        step_length=0.7,
        torque_limit=1500.0,
        stance_friction_max=0.4,
    ),
    "low-torque": GaitTarget(
        "low-torque",
        M=5,
        speed=1.0,
        torso=1.65,
        step_length=0.7,
        torque_limit=150.0,
        start_from="paper",
        stance_friction_max=0.4,
    ),
    # The far end of the "pace" knob (docs/gaits.md): as fast as the contact limits allow at
    # the same torso angle, step length free, reached by continuation from low-torque.
    "fast": GaitTarget(
        "fast",
        M=5,
        speed=1.7,
        torso=1.65,
        step_length=None,
        torque_limit=150.0,
        start_from="low-torque",
        speed_path=(1.15, 1.3, 1.45, 1.6),
    ),
}
