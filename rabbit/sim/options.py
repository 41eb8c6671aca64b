"""Options of the hybrid integrator: the FLBS gains (paper Table 1) and `HybridOptions`
(tick, RK4 substeps, boundary layer, fall thresholds, torque limit, friction and contact)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rabbit_codegen.constants import N_SUBSTEPS_MAX
from rabbit_codegen.constants import PAPER_GAINS as PAPER_GAINS_TABLE

from ..scenario.tables import LowLevel, Plant

CONTACT_MODES = ("slip", "strict", "report")
"""HybridOptions.contact: a friction-cone violation ends the run, or is only counted."""


@dataclass(frozen=True)
class FLBSGains:
    """Per-channel FLBS gains, channel i = output q_(i+2); all > 0.

    lambda1 in z2 = dy + lambda1 y; lambda2 in S_L = lambda2 z2 + dz2/dt + z1; lambda3 and k
    in dS_L/dt = -z2 - lambda3 S_L - k sgn(S_L), so dV_L/dt = -sum(lambda1 z1^2 +
    lambda2 z2^2 + lambda3 S_L^2 + k S_L sgn(S_L)).
    """

    k: tuple[float, float, float, float] = PAPER_GAINS_TABLE[0]
    lambda1: tuple[float, float, float, float] = PAPER_GAINS_TABLE[1]
    lambda2: tuple[float, float, float, float] = PAPER_GAINS_TABLE[2]
    lambda3: tuple[float, float, float, float] = PAPER_GAINS_TABLE[3]

    def as_vector(self) -> np.ndarray:
        """gains[16] = (k, lambda1, lambda2, lambda3), the layout of the generated C."""
        v = np.concatenate([np.asarray(g, dtype=float) for g in self.as_tuple()])
        if v.shape != (16,):
            raise ValueError(f"FLBS gains need 4 values per gain, got {self}")
        return v

    def as_tuple(self) -> tuple:
        return (self.k, self.lambda1, self.lambda2, self.lambda3)

    def scaled(self, factor: float) -> FLBSGains:
        """All gains times factor (e.g. for robustness studies)."""
        return FLBSGains(*(tuple(factor * v for v in g) for g in self.as_tuple()))


PAPER_GAINS = FLBSGains()
"""Paper Table 1."""


@dataclass(frozen=True)
class HybridOptions:
    """Options of the hybrid integrator (SI units).

    dt: control tick [s]; substeps: RK4 substeps per tick (1..16); eps: boundary layer of
    tanh(S_L / eps) (eps <= 0: sign(S_L); default 0.1: sign() chatters in fixed-step RK4);
    reinit_u_at_impact: u+ = u_io(x+) (default) or keep u; event_tol: impact time [s];
    torque_limit [N m]: plant torques saturate at +-torque_limit (None or <= 0: off, as in
    the paper; the controller does not know it); fall thresholds: hip_min [m],
    theta_dot_min [rad/s], normal_force_min [N],
    max_step_time [s], scuff_depth [m] (swing foot below the ground behind the stance foot;
    1 cm: the paper's +100 N m disturbance pushes the foot that just lifted off 1.6 mm into
    the ground on the paper gait, a scrape rather than a fall; see the step records' min_foot_y);
    record_trajectory: keep the samples at the control rate;
    friction: Coulomb coefficient mu of the ground (None: the friction cone is not checked);
    contact: "slip" (the stance foot slides under Coulomb friction when the reaction leaves the
    cone and sticks again when it stops; a Fall "slip" when it slides more than max_slip [m]
    in one stance), "strict" (a cone violation is a Fall with cause "slip") or "report"
    (counted in the step records' slip_ticks and impact_slip, the run goes on);
    torque_filter: contact-constrained torques with anti-windup (rabbit.scenario.LowLevel),
    with the margins filter_normal_min [N] and friction_margin (cone friction_margin * mu);
    observer_gain [1/s]: the disturbance observer's K_O (0: off; K_O dt <= 1).

    The defaults a scenario also has are the scenario tables' (rabbit.scenario.LowLevel and
    Plant), which tests/unit/test_core_contract.py ties to the C core's defaults field by
    field, as it ties the others here; torque_limit and friction default to None (off) here,
    150 N m and mu = 0.7 in a scenario and the C core; torque_filter and observer_gain default
    to off here (the paper's bare FLBS low level, which the research tests take apart), on in
    a scenario and the C core (the one-tick observer and the filter, docs/control.md).
    """

    dt: float = LowLevel.dt
    substeps: int = LowLevel.substeps
    eps: float = LowLevel.eps
    gains: FLBSGains = PAPER_GAINS
    reinit_u_at_impact: bool = LowLevel.reinit_u_at_impact
    event_tol: float = 1e-9
    hip_min: float = 0.45
    theta_dot_min: float = 0.0
    normal_force_min: float = 0.0
    max_step_time: float = 2.0
    scuff_depth: float = 0.01
    torque_limit: float | None = None
    record_trajectory: bool = True
    raise_on_fall: bool = False
    friction: float | None = None
    contact: str = Plant.contact
    max_slip: float = Plant.max_slip
    torque_filter: bool = False
    filter_normal_min: float = LowLevel.normal_force_min
    friction_margin: float = LowLevel.friction_margin
    observer_gain: float = 0.0

    def __post_init__(self) -> None:
        if not (self.dt > 0 and math.isfinite(self.dt)):
            raise ValueError(f"HybridOptions.dt must be > 0, got {self.dt}")
        if not (1 <= int(self.substeps) <= N_SUBSTEPS_MAX) or int(self.substeps) != self.substeps:
            raise ValueError(
                f"HybridOptions.substeps must be an integer in 1..{N_SUBSTEPS_MAX}, "
                f"got {self.substeps}"
            )
        if not self.event_tol > 0:
            raise ValueError(f"HybridOptions.event_tol must be > 0, got {self.event_tol}")
        if self.friction is not None and not (self.friction > 0 and math.isfinite(self.friction)):
            raise ValueError(f"HybridOptions.friction must be > 0 or None, got {self.friction}")
        if not (self.filter_normal_min >= 0 and math.isfinite(self.filter_normal_min)):
            raise ValueError(
                f"HybridOptions.filter_normal_min must be >= 0, got {self.filter_normal_min}"
            )
        if not (self.observer_gain >= 0 and self.observer_gain * self.dt <= 1):
            raise ValueError(
                f"HybridOptions.observer_gain must be >= 0 and <= 1 / dt, got {self.observer_gain}"
            )
        if not 0 < self.friction_margin <= 1:
            raise ValueError(
                f"HybridOptions.friction_margin must be in (0, 1], got {self.friction_margin}"
            )
        if not (self.max_slip > 0 and math.isfinite(self.max_slip)):
            raise ValueError(f"HybridOptions.max_slip must be > 0 [m], got {self.max_slip}")
        if self.contact not in CONTACT_MODES:
            raise ValueError(
                f"HybridOptions.contact must be one of {', '.join(CONTACT_MODES)}, "
                f"got {self.contact!r}"
            )
