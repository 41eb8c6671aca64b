"""The tables of a scenario as frozen dataclasses: Demand, HighLevel, Critic, LowLevel,
Disturbance, Plant and the Scenario that holds them, with their defaults and units."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

from rabbit_codegen.constants import DEFAULT_EPS, PAPER_GAINS

SCENARIOS_DIR = Path(__file__).resolve().parent.parent / "scenarios"
KNOBS = ("pace", "torso", "step_length")
"""Knob names: `pace` moves along a gait family (rabbit.gait.family); `torso` and
`step_length` deform the gait (absolute on a single gait, offsets on a family)."""
PLANT_ENGINES = ("rigid", "mujoco")
PLANT_CONTACTS = ("slip", "strict", "report")
ALPHA_MAX = 10.0
"""Largest accepted gain alpha1, alpha2 [1/s] of the adaptive law."""


class ScenarioError(ValueError):
    """A scenario file is malformed, incomplete or out of range."""


@dataclass(frozen=True)
class Demand:
    """Desired average speed as a function of the continuous step coordinate s = i + sigma.

    kind "steps": `initial` [m/s], then each (after_step, speed) of `changes` applies from
    step index after_step on (0-based: "1.8 after step 15" = from the 16th step).
    kind "sine": mean + amplitude sin(2 pi s / period) (period in steps).
    The run's demand is the C scenario driver's (rabbit_walk_scenario_demand); `value` is the
    same function for the reports, tied to it bit for bit (tests/unit/test_core_contract.py).
    """

    kind: str = "steps"
    initial: float = 1.0
    changes: tuple[tuple[int, float], ...] = ()
    mean: float = 1.0
    amplitude: float = 0.0
    period: float = 30.0

    def value(self, s: float) -> float:
        if self.kind == "sine":
            return self.mean + self.amplitude * math.sin(2.0 * math.pi * s / self.period)
        v = self.initial
        for after, speed in self.changes:
            if s >= after:
                v = speed
        return v

    def of_step(self, i: int) -> float:
        """The demand of step i (its middle for a sine)."""
        return self.value(i + 0.5) if self.kind == "sine" else self.value(float(i))


@dataclass(frozen=True)
class HighLevel:
    """Adaptive deforming law (eq. 28-30): alpha1, alpha2 nominal [1/s]; update period [s];
    knob_scales (torso [rad], step length [m]) and pace_scale [m/s]: units of the
    pseudo-inverse over several knobs; torso_bounds [rad], step_bounds [m]: the knob domain
    in absolute torso angle at impact and step length (a torso lean beyond about 0.6 rad or
    step lengths outside it are not sensible even where the margins allow them); on a gait
    family widened to contain the family's own gaits along the pace (rabbit.knobs).
    The reference of the law (docs/control.md, "High level"): the demand is clamped to the
    reachable range and shaped by two cascaded critically damped filters of time constant
    demand_filter [s] (0: off); led by lead x T_h, with
    T_h = T / (-ln delta^2) the lag of the walked speed behind F on the gait the robot is
    on (step time T, contraction delta^2 per step; lead 0: off), scaled by the critic's
    alpha1 / alpha1_nominal so that a disturbed low level gets a slower reference; then
    held inside the contact tube [v / (1 + speed_tube), v / (1 - speed_tube)] around the
    last step's walked speed v (0: off), with |dv_r/dt| <= max_rate [m/s^2] (0: no bound). The
    law advances its knobs in time scaled by
    (2 / e) sin^2(pi sigma / e) on sigma < e = impact_window and holds them after, so beta
    is at rest through every impact (1: no window); the low level follows the knobs through
    a critically damped filter of time constant knob_filter [s] (0: a linear ramp over each
    update). integral_band [m/s]: int e dt of eq. 28
    integrates only while |e| is below it and the border is not reached.
    feedback: "model" (the paper: the law tracks the shaped demand, the walked speed is
    never measured) or "measured": the target of the reference becomes
    v_t + b - feedback_lag lam / (1 - lam) (v - v_s), with v the last step's walked speed,
    b an estimate of F - v updated at each step where F and v moved less than
    feedback_steady [m/s] since the last (b += feedback_gain ((F - v) - b)), v_s the shaped
    demand and lam = delta^2 of the gait; the lag term (0: off, 1: dead-beat on the
    step-to-step map) starts after b's first update (docs/control.md)."""

    alpha1: float = 0.3
    alpha2: float = 0.3
    update_period: float = 0.01
    saturation_bisections: int = 6
    knob_scales: tuple[float, ...] = (0.3, 0.05)
    pace_scale: float = 1.0
    torso_bounds: tuple[float, ...] = (1.1, 2.2)
    step_bounds: tuple[float, ...] = (0.3, 0.9)
    demand_filter: float = 0.2
    knob_filter: float = 0.02
    speed_tube: float = 0.3
    impact_window: float = 0.75
    max_rate: float = 0.5
    lead: float = 1.5
    integral_band: float = 0.02
    feedback: str = "model"
    feedback_gain: float = 0.5
    feedback_steady: float = 0.01
    feedback_lag: float = 0.5


@dataclass(frozen=True)
class Critic:
    """Critic agent (eq. 31-32) and its rules, run by the C core (core/rabbit_walk_*.c).

    E_max: bound on ||(y, dy)|| (rad, rad/s); rate_band [1/s] and error_floor: dead band of
    the d||e||/dt > 0 test; filter_time [s]: low-pass of d||e||/dt; delta_l [s], delta_m
    [1/s]; decrease [1/s]: relative decrease rate of alpha; increase [1/s^2]: increase rate;
    alpha_min: floor of the decrease rule.
    """

    enabled: bool = True
    E_max: float = 0.05
    rate_band: float = 0.05
    error_floor: float = 0.005
    filter_time: float = 0.01
    delta_l: float = 0.5
    delta_m: float = 2.0
    decrease: float = 2.0
    increase: float = 0.5
    alpha_min: float = 0.05


@dataclass(frozen=True)
class LowLevel:
    """FLBS and integrator options (rabbit.sim.options.HybridOptions); gains from paper Table 1.

    torque_filter: contact-constrained torques (docs/control.md): each tick the applied torque
    is the one closest to the low level's with |u_i| <= the plant's torque_limit, stance normal
    force >= normal_force_min [N] and |F_t| <= friction_margin * friction * F_n (on the
    controller's model at the measured state), and the integrated u restarts from it when the
    filter or the limit acted (anti-windup). On by default; off: the plant clips u and the
    integrator winds up.
    observer_gain [1/s]: K_O of the generalized-momentum disturbance observer (0: off); its
    estimate of the joint disturbance is taken off the low level's torque before the filter,
    and it is reset at each impact (docs/control.md). K_O dt <= 1; the default 1000 = 1 / dt
    at the default tick is the one-tick observer (the estimate is the last tick's disturbance).
    """

    dt: float = 1e-3
    substeps: int = 1
    eps: float = DEFAULT_EPS
    reinit_u_at_impact: bool = True
    torque_filter: bool = True
    normal_force_min: float = 20.0
    friction_margin: float = 0.9
    observer_gain: float = 1000.0
    k: tuple[float, ...] = PAPER_GAINS[0]
    lambda1: tuple[float, ...] = PAPER_GAINS[1]
    lambda2: tuple[float, ...] = PAPER_GAINS[2]
    lambda3: tuple[float, ...] = PAPER_GAINS[3]


@dataclass(frozen=True)
class Disturbance:
    """Joint-torque pulses unknown to the controller: `amplitude` [N m] times `joints` (4
    weights) for `share` of each step's predicted duration, starting at `phase` of it (0: at
    the step's start, as in the paper), for `n_steps` steps from step index `first_step`."""

    amplitude: float = 0.0
    joints: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    share: float = 0.2
    first_step: int = 0
    phase: float = 0.0
    n_steps: int = 0


@dataclass(frozen=True)
class Plant:
    """The simulated robot the controller walks, held to physics (the `[plant]` table).

    engine: "rigid", the generated rigid-body model with impulsive impacts, or "mujoco",
    the MuJoCo model of the same robot with soft near-rigid contact (rabbit.mujoco.plant;
    needs `pip install mujoco`). model: "" = the controller's own model, or another model file
    (name or path, e.g. "rabbit-heavy-torso"): the plant walks with that model's dynamics,
    contact and impact map while the controller keeps its own (model mismatch; the plant's
    C is generated once into the cache). torque_limit [N m]: actuator saturation, the plant applies
    u clipped to +-torque_limit (the controller does not know it); 0 turns it off (as in the
    paper). friction: Coulomb mu (> 0) of the ground; the stance reaction and each impact
    impulse are checked against the cone every tick. contact: how the rigid plant's stance
    contact is judged: "slip" (the stance foot slides under Coulomb friction when its reaction
    leaves the cone and sticks again when it stops, docs/control.md; a fall with cause "slip"
    when it slides more than max_slip [m] in one stance; steps.csv reports each step's slide),
    "strict" (a cone violation ends the run as a fall with cause "slip") or "report" (the
    run goes on; violations are counted per step as slip_ticks and impact_slip). An impact
    impulse outside the cone is a fall "slip" in "slip" and "strict" (an impact that slides
    is not modelled). On MuJoCo, "slip" is MuJoCo's own contact judged by max_slip.
    """

    engine: str = "rigid"
    model: str = ""
    torque_limit: float = 150.0
    friction: float = 0.7
    contact: str = "slip"
    max_slip: float = 0.02

    @property
    def saturation(self) -> float | None:
        """torque_limit [N m], or None when it is off (torque_limit = 0)."""
        return float(self.torque_limit) if self.torque_limit > 0 else None


@dataclass(frozen=True)
class Scenario:
    """A scenario (see the module doc). `torque_limit` reads the plant's actuator saturation
    (plant.saturation: None when off); the keyword Scenario(..., torque_limit=L) of older
    code still sets plant.torque_limit (None or 0: off)."""

    name: str
    description: str = ""
    gait: str = "family"
    steps: int = 30
    knobs: tuple[str, ...] = ("torso",)
    demand: Demand = field(default_factory=Demand)
    high_level: HighLevel = field(default_factory=HighLevel)
    critic: Critic = field(default_factory=Critic)
    low_level: LowLevel = field(default_factory=LowLevel)
    disturbance: Disturbance | None = None
    plant: Plant = field(default_factory=Plant)
    source: str = ""
    model: str = "rabbit"  # the controller's robot: a built-in name, a .toml or a .urdf path

    @property
    def torque_limit(self) -> float | None:
        """The plant's actuator saturation [N m] (plant.saturation); None when off."""
        return self.plant.saturation


_UNSET = object()
_dataclass_init = Scenario.__init__


def _scenario_init(self, *args, torque_limit=_UNSET, **kw) -> None:
    """The dataclass __init__, plus the older keyword torque_limit (None: off), which sets
    plant.torque_limit and must agree with a non-default plant.torque_limit given with it."""
    if torque_limit is not _UNSET:
        if len(args) > [f.name for f in fields(Scenario)].index("plant"):
            raise TypeError("Scenario(torque_limit=...) needs `plant` by keyword")
        value = 0.0 if torque_limit is None else float(torque_limit)
        if not (value >= 0 and math.isfinite(value)):
            raise ScenarioError(f"Scenario.torque_limit must be >= 0 or None, got {torque_limit}")
        plant = kw.get("plant", Plant())
        if plant.torque_limit not in (Plant.torque_limit, value):
            raise ScenarioError(
                f"Scenario(torque_limit={torque_limit}) disagrees with plant.torque_limit = "
                f"{plant.torque_limit}; give only plant"
            )
        kw["plant"] = replace(plant, torque_limit=value)
    _dataclass_init(self, *args, **kw)


_scenario_init.__qualname__ = "Scenario.__init__"
Scenario.__init__ = _scenario_init  # type: ignore[method-assign]
