"""Validation of scenario values: each error names the file, the key and the problem."""

from __future__ import annotations

import math
from dataclasses import replace

from .ranges import DEMAND_CHANGES_MAX, check_ranges
from .tables import (
    ALPHA_MAX,
    PLANT_CONTACTS,
    PLANT_ENGINES,
    Critic,
    Demand,
    Disturbance,
    HighLevel,
    LowLevel,
    Plant,
    Scenario,
    ScenarioError,
)

_NONNEGATIVE = (
    "normal_force_min",
    "observer_gain",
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


def _torque_limit(path, key, v) -> float:
    """An actuator saturation [N m]: a finite number >= 0, 0 = off."""
    return _finite(path, key, v, nonneg=True)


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
        if len(obj.changes) > DEMAND_CHANGES_MAX:
            raise _err(
                path,
                "demand.changes",
                f"must list at most {DEMAND_CHANGES_MAX} changes (the C scenario driver's "
                f"limit), got {len(obj.changes)}",
            )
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
    if isinstance(obj, LowLevel) and obj.observer_gain * obj.dt > 1:
        raise _err(
            path,
            "low_level.observer_gain",
            f"must be <= 1 / dt = {1 / obj.dt:g} 1/s (the observer's discrete update), "
            f"got {obj.observer_gain:g}"
            + (
                " (the default, made for dt = 0.001 s): set it too, e.g. "
                f"observer_gain = {1 / obj.dt:g}"
                if obj.observer_gain == LowLevel.observer_gain
                else ""
            ),
        )
    if isinstance(obj, LowLevel) and not 0 < obj.friction_margin <= 1:
        raise _err(
            path,
            "low_level.friction_margin",
            f"must be in (0, 1] (the filter's cone is friction_margin * mu), "
            f"got {obj.friction_margin:g}",
        )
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
            from rabbit_codegen.model_files import load_model_file as load_model
            from rabbit_codegen.params import ModelFileError

            try:
                load_model(obj.model)
            except (ModelFileError, FileNotFoundError, OSError, ValueError) as exc:
                raise _err(
                    path, "plant.model", f'{exc} (or "" for the controller\'s own model)'
                ) from None
        if obj.contact not in PLANT_CONTACTS:
            allowed = ", ".join(repr(c) for c in PLANT_CONTACTS)
            raise _err(path, "plant.contact", f"must be one of {allowed}, got {obj.contact!r}")
    check_ranges(path, name, obj)  # the sane range of every number (rabbit.scenario.ranges)


def with_engine(sc: Scenario, engine: str, source: str = "--plant") -> Scenario:
    """`sc` with plant.engine = engine, checked as a scenario's [plant] is (errors name
    `source`)."""
    plant = replace(sc.plant, engine=engine)
    _check_table(source, "plant", plant)
    return replace(sc, plant=plant)
