"""Scenarios as TOML files: demand, knobs, controller settings, disturbance, the plant.

Built-in scenarios live in rabbit/scenarios/NAME.toml (paper-step, paper-sine,
paper-disturbance, docs/control.md); any other file can be given by path. Every key is
validated on load; errors name the file, the key and the problem.

The `[plant]` table (`Plant`) holds the simulated robot to physics: engine = "rigid" (or
"mujoco", rabbit.mujoco.plant), model = "" (the controller's model), torque_limit = 150 N m
(on by default; 0 = off), friction = 0.7 (mu) and contact = "strict" (a friction-cone
violation is a fall with cause "slip") or "report" (counted). The older top-level
`torque_limit` key still works: it sets
plant.torque_limit (an error when [plant] gives a different one).
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field, fields, replace
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

SCENARIOS_DIR = Path(__file__).resolve().parent / "scenarios"
KNOBS = ("pace", "torso", "step_length")
"""Knob names: `pace` moves along a gait family (rabbit.gait.family); `torso` and
`step_length` deform the gait (absolute on a single gait, offsets on a family)."""
PLANT_ENGINES = ("rigid", "mujoco")
PLANT_CONTACTS = ("strict", "report")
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

    def derivative(self, s: float) -> float:
        """dv/ds [m/s per step] (0 between the jumps of a step demand)."""
        if self.kind == "sine":
            w = 2.0 * math.pi / self.period
            return self.amplitude * w * math.cos(w * s)
        return 0.0

    def of_step(self, i: int) -> float:
        """The demand of step i (its middle for a sine)."""
        return self.value(i + 0.5) if self.kind == "sine" else self.value(float(i))


@dataclass(frozen=True)
class HighLevel:
    """Adaptive deforming law (eq. 28-30): alpha1, alpha2 nominal [1/s]; update period [s];
    knob_scales (torso [rad], step length [m]) and pace_scale [m/s]: units of the
    pseudo-inverse over several knobs; torso_bounds [rad], step_bounds [m]: the knob domain
    in absolute torso angle at impact and step length (a torso lean beyond about 0.6 rad or
    step lengths outside it are not sensible even where the margins allow them).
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
    """Critic agent (eq. 31-32) and its rules, run by the C core (generated/rabbit_walk.c).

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
    """FLBS and integrator options (rabbit.hybrid.HybridOptions); gains from paper Table 1."""

    dt: float = 1e-3
    substeps: int = 1
    eps: float = 0.1
    reinit_u_at_impact: bool = True
    k: tuple[float, ...] = (75.0, 75.0, 75.0, 75.0)
    lambda1: tuple[float, ...] = (90.0, 90.0, 90.0, 150.0)
    lambda2: tuple[float, ...] = (150.0, 150.0, 300.0, 300.0)
    lambda3: tuple[float, ...] = (75.0, 75.0, 75.0, 150.0)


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

    def active_in(self, i: int) -> bool:
        return self.amplitude != 0.0 and self.first_step <= i < self.first_step + self.n_steps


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
    impulse are checked against the cone every tick. contact: "strict" (a cone violation
    ends the run as a fall with cause "slip") or "report" (the run goes on; violations are
    counted per step as slip_ticks and impact_slip).
    """

    engine: str = "rigid"
    model: str = ""
    torque_limit: float = 150.0
    friction: float = 0.7
    contact: str = "strict"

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


_TABLES = {
    "demand": Demand,
    "high_level": HighLevel,
    "critic": Critic,
    "low_level": LowLevel,
    "disturbance": Disturbance,
    "plant": Plant,
}
_TOP = ("name", "description", "gait", "steps", "knobs", "torque_limit", *_TABLES)


_NONNEGATIVE = (
    "error_floor",
    "rate_band",
    "demand_filter",
    "knob_filter",
    "speed_tube",
    "max_rate",
    "lead",
    "feedback_lag",
)


def _err(path, key, problem) -> ScenarioError:
    return ScenarioError(f"{path}: key '{key}': {problem}")


def _finite(path, key, v, *, positive=False, nonneg=False) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise _err(path, key, f"must be a number, got {v!r}")
    v = float(v)
    if not math.isfinite(v):
        raise _err(path, key, f"must be finite, got {v}")
    if positive and v <= 0:
        raise _err(path, key, f"must be > 0, got {v}")
    if nonneg and v < 0:
        raise _err(path, key, f"must be >= 0, got {v}")
    return v


def _integer(path, key, v, *, minimum=0) -> int:
    if isinstance(v, bool) or not isinstance(v, int):
        raise _err(path, key, f"must be an integer, got {v!r}")
    if v < minimum:
        raise _err(path, key, f"must be >= {minimum}, got {v}")
    return v


def _table(path, name, cls, raw):
    if not isinstance(raw, dict):
        raise _err(path, name, "must be a table")
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(raw) - set(known))
    if unknown:
        raise _err(path, f"{name}.{unknown[0]}", f"unknown key; {name} takes {', '.join(known)}")
    out = {}
    for k, v in raw.items():
        key = f"{name}.{k}"
        default = getattr(cls(), k)
        if isinstance(default, bool):
            if not isinstance(v, bool):
                raise _err(path, key, f"must be true or false, got {v!r}")
            out[k] = v
        elif isinstance(default, str):
            if not isinstance(v, str):
                raise _err(path, key, f"must be a string, got {v!r}")
            out[k] = v
        elif k == "changes":
            if not isinstance(v, list):
                raise _err(path, key, "must be a list of [after_step, speed] pairs")
            pairs = []
            for item in v:
                if not (isinstance(item, list) and len(item) == 2):
                    raise _err(path, key, f"each change must be [after_step, speed], got {item!r}")
                pairs.append(
                    (_integer(path, key, item[0]), _finite(path, key, item[1], positive=True))
                )
            out[k] = tuple(pairs)
        elif isinstance(default, tuple):
            if not (isinstance(v, list) and len(v) == len(default)):
                raise _err(path, key, f"must be a list of {len(default)} numbers, got {v!r}")
            nonneg = name == "disturbance"
            out[k] = tuple(_finite(path, key, x, positive=not nonneg) for x in v)
        elif isinstance(default, int):
            out[k] = _integer(path, key, v, minimum=1 if k == "substeps" else 0)
        elif cls is Plant and k == "torque_limit":
            out[k] = _torque_limit(path, key, v)
        else:
            signed = k in ("amplitude",)
            out[k] = _finite(
                path,
                key,
                v,
                positive=not signed and k not in _NONNEGATIVE,
                nonneg=k in _NONNEGATIVE,
            )
    obj = cls(**out)
    _check_table(path, name, obj)
    return obj


def _check_table(path, name, obj) -> None:
    if isinstance(obj, HighLevel):
        if obj.feedback not in ("model", "measured"):
            raise _err(
                path, "high_level.feedback", f"must be 'model' or 'measured', got {obj.feedback!r}"
            )
        if not 0 < obj.feedback_gain <= 1:
            raise _err(
                path, "high_level.feedback_gain", f"must be in (0, 1], got {obj.feedback_gain}"
            )
        if not 0 <= obj.feedback_lag <= 1:
            raise _err(
                path, "high_level.feedback_lag", f"must be in [0, 1], got {obj.feedback_lag}"
            )
    if isinstance(obj, Demand):
        if obj.kind not in ("steps", "sine"):
            raise _err(path, "demand.kind", f"must be 'steps' or 'sine', got {obj.kind!r}")
        if obj.kind == "sine" and obj.mean - abs(obj.amplitude) <= 0:
            raise _err(path, "demand.amplitude", "the demanded speed must stay > 0")
        after = [c[0] for c in obj.changes]
        if any(b <= a for a, b in zip(after, after[1:])):
            given = [list(c) for c in obj.changes]
            raise _err(
                path,
                "demand.changes",
                f"the steps must increase strictly, got {given}; list the changes in step order",
            )
    if isinstance(obj, Disturbance) and not 0 < obj.share <= 1:
        raise _err(path, "disturbance.share", f"must be in (0, 1], got {obj.share}")
    if isinstance(obj, Disturbance) and not 0 <= obj.phase < 1:
        raise _err(path, "disturbance.phase", f"must be in [0, 1), got {obj.phase}")
    if isinstance(obj, Critic) and not obj.alpha_min > 0:
        raise _err(path, "critic.alpha_min", "must be > 0")
    if isinstance(obj, HighLevel):
        if not 0 < obj.impact_window <= 1:
            raise _err(
                path, "high_level.impact_window", f"must be in (0, 1], got {obj.impact_window}"
            )
        if not obj.speed_tube < 1:
            raise _err(path, "high_level.speed_tube", f"must be < 1, got {obj.speed_tube}")
        for key in ("torso_bounds", "step_bounds"):
            lo, hi = getattr(obj, key)
            if not lo < hi:
                raise _err(
                    path,
                    f"high_level.{key}",
                    f"must be [low, high] with low < high, got [{lo}, {hi}]; swap them",
                )
        for key in ("alpha1", "alpha2"):
            value = getattr(obj, key)
            if not 0 < value <= ALPHA_MAX:
                raise _err(
                    path,
                    f"high_level.{key}",
                    f"must be in (0, {ALPHA_MAX:g}] 1/s (the paper uses 0.3), got {value:g}; a "
                    "larger gain moves the knobs faster than the gait can follow",
                )
    if isinstance(obj, LowLevel) and obj.substeps > 16:
        raise _err(path, "low_level.substeps", f"must be <= 16, got {obj.substeps}")
    if isinstance(obj, Plant):
        if obj.engine not in PLANT_ENGINES:
            allowed = ", ".join(repr(e) for e in PLANT_ENGINES)
            raise _err(path, "plant.engine", f"must be one of {allowed}, got {obj.engine!r}")
        if obj.engine == "mujoco":
            try:
                import mujoco  # noqa: F401
            except ImportError as exc:
                raise _err(
                    path,
                    "plant.engine",
                    f'"mujoco" needs the mujoco package ({exc}): pip install mujoco, or use '
                    'engine = "rigid"',
                ) from None
        if obj.model != "":
            from codegen.params import ModelFileError, load_model

            try:
                load_model(obj.model)
            except (ModelFileError, FileNotFoundError, OSError, ValueError) as exc:
                raise _err(
                    path, "plant.model", f'{exc} (or "" for the controller\'s own model)'
                ) from None
        if obj.contact not in PLANT_CONTACTS:
            allowed = ", ".join(repr(c) for c in PLANT_CONTACTS)
            raise _err(path, "plant.contact", f"must be one of {allowed}, got {obj.contact!r}")


def with_engine(sc: Scenario, engine: str, source: str = "--plant") -> Scenario:
    """`sc` with plant.engine = engine, checked as a scenario's [plant] is (errors name
    `source`)."""
    plant = replace(sc.plant, engine=engine)
    _check_table(source, "plant", plant)
    return replace(sc, plant=plant)


def _torque_limit(path, key, v) -> float:
    """An actuator saturation [N m]: a finite number >= 0, 0 = off."""
    return _finite(path, key, v, nonneg=True)


def resolve_scenario_path(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.is_dir():
        raise ScenarioError(f"scenario file {p}: is a folder; give a .toml file or a built-in name")
    if p.suffix == ".toml" or len(p.parts) > 1:
        if not p.is_file():
            raise ScenarioError(f"scenario file {p}: no such file; check the path")
        return p
    builtin = SCENARIOS_DIR / f"{name_or_path}.toml"
    if not builtin.is_file():
        known = ", ".join(sorted(q.stem for q in SCENARIOS_DIR.glob("*.toml")))
        raise ScenarioError(
            f"unknown scenario {str(name_or_path)!r}: built-in scenarios are "
            f"{known}, or pass a path to a .toml file"
        )
    return builtin


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load and validate a scenario (built-in name or TOML path)."""
    path = resolve_scenario_path(name_or_path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    unknown = sorted(set(raw) - set(_TOP))
    if unknown:
        raise _err(path, unknown[0], f"unknown key; a scenario takes {', '.join(_TOP)}")
    if "name" not in raw or not isinstance(raw["name"], str) or not raw["name"]:
        raise _err(path, "name", "missing or not a non-empty string")
    kw: dict = {"name": raw["name"], "source": str(path)}
    for key in ("description", "gait"):
        if key in raw:
            if not isinstance(raw[key], str):
                raise _err(path, key, f"must be a string, got {raw[key]!r}")
            kw[key] = raw[key]
    if "steps" in raw:
        kw["steps"] = _integer(path, "steps", raw["steps"], minimum=1)
    if "knobs" in raw:
        knobs = raw["knobs"]
        if not (
            isinstance(knobs, list)
            and 1 <= len(knobs) <= len(KNOBS)
            and all(k in KNOBS for k in knobs)
            and len(set(knobs)) == len(knobs)
        ):
            raise _err(path, "knobs", f"must be 1 to 3 distinct of {KNOBS}, got {knobs!r}")
        kw["knobs"] = tuple(knobs)
    for name, cls in _TABLES.items():
        if name in raw:
            kw[name] = _table(path, name, cls, raw[name])
    if "torque_limit" in raw:  # the older top-level key: the plant's torque limit
        legacy = _torque_limit(path, "torque_limit", raw["torque_limit"])
        plant = kw.get("plant", Plant())
        if "torque_limit" in raw.get("plant", {}) and plant.torque_limit != legacy:
            raise _err(
                path,
                "torque_limit",
                f"{legacy:g} disagrees with plant.torque_limit = {plant.torque_limit:g}; "
                "give only plant.torque_limit",
            )
        kw["plant"] = replace(plant, torque_limit=legacy)
    return Scenario(**kw)


def run_warnings(sc: Scenario, n_steps: int) -> list[str]:
    """Warnings on a scenario run for `n_steps` steps (not errors: the run can go on)."""
    out = []
    d = sc.disturbance
    if d is not None and d.amplitude != 0.0 and d.n_steps > 0:
        end = d.first_step + d.n_steps
        if d.first_step >= n_steps:
            out.append(
                f"scenario {sc.name}: the disturbance starts at step {d.first_step}, after the "
                f"last step of this {n_steps}-step run: no disturbance is applied; use "
                f"--steps {end} or more"
            )
        elif end > n_steps:
            out.append(
                f"scenario {sc.name}: the disturbance (steps {d.first_step}-{end - 1}) is cut "
                f"off by --steps {n_steps}: {end - n_steps} of its {d.n_steps} steps are not "
                f"applied; use --steps {end} or more"
            )
    return out


def run_notes(sc: Scenario, n_steps: int) -> list[str]:
    """Facts of a run of `n_steps` steps worth a note in its summary (not warnings)."""
    out = []
    if sc.demand.kind == "steps":
        late = [a for a, _ in sc.demand.changes if a >= n_steps]
        if late:
            out.append(
                f"scenario {sc.name}: demand change(s) after step(s) {late} fall beyond this "
                f"{n_steps}-step run and are not applied"
            )
    return out
