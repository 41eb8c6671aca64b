"""The sane range of every numeric scenario value, checked when a scenario is read.

A value outside its range is refused with one line naming the file, the key, the range and
why (rabbit.scenario.checks calls `check_ranges` on every table). The ranges are wide: they
keep out what cannot be meant (an integrator step of 1 ns, a billion steps, a 10^6 N m
limit) and would exhaust time or memory, not what is merely unusual. docs/results.md lists
them ("Bounds, signals and exit codes").
"""

from __future__ import annotations

import math
from dataclasses import fields

from rabbit_codegen.constants import N_SUBSTEPS_MAX

from .tables import ScenarioError

MAX_STEPS = 1_000_000
"""Most steps of one run (`steps`, --steps); the memory budget (rabbit.sim.budget) is the
tighter bound for most runs."""

DEMAND_CHANGES_MAX = 64
"""Most changes of a step demand (`demand.changes`): the C scenario driver's
RABBIT_WALK_CHANGES_MAX (a test reads it from the C field table)."""

RANGES: dict[str, tuple[float, float, str]] = {
    # key: (low, high, unit and why)
    "steps": (1, MAX_STEPS, "steps"),
    "low_level.dt": (1e-5, 1e-2, "s (the integrator step; 1 ms in the paper)"),
    "low_level.substeps": (1, N_SUBSTEPS_MAX, "substeps per tick"),
    "low_level.eps": (1e-4, 1.0, "(the FLBS boundary-layer parameter)"),
    "high_level.update_period": (1e-4, 1.0, "s (the high level's period; 10 ms by default)"),
    "high_level.saturation_bisections": (0, 30, "bisections"),
    "high_level.alpha1": (0.0, 10.0, "1/s"),
    "high_level.alpha2": (0.0, 10.0, "1/s"),
    "high_level.knob_scales": (1e-6, 100.0, "(rad, m)"),
    "high_level.pace_scale": (1e-6, 100.0, "m/s"),
    "high_level.torso_bounds": (0.0, 2 * math.pi, "rad"),
    "high_level.step_bounds": (1e-3, 10.0, "m"),
    "high_level.demand_filter": (0.0, 100.0, "s"),
    "high_level.knob_filter": (0.0, 100.0, "s"),
    "high_level.max_rate": (0.0, 100.0, "m/s^2"),
    "high_level.lead": (0.0, 100.0, "(times the lag T_h)"),
    "high_level.integral_band": (1e-6, 100.0, "m/s"),
    "high_level.feedback_steady": (1e-9, 100.0, "m/s"),
    "critic.E_max": (1e-6, 100.0, "(rad, rad/s)"),
    "critic.rate_band": (0.0, 1e3, "1/s"),
    "critic.error_floor": (0.0, 100.0, ""),
    "critic.filter_time": (1e-5, 100.0, "s"),
    "critic.delta_l": (1e-6, 1e3, "s"),
    "critic.delta_m": (1e-6, 1e3, "1/s"),
    "critic.decrease": (1e-6, 1e3, "1/s"),
    "critic.increase": (1e-6, 1e3, "1/s^2"),
    "critic.alpha_min": (1e-6, 10.0, ""),
    "demand.initial": (1e-3, 10.0, "m/s"),
    "demand.mean": (1e-3, 10.0, "m/s"),
    "demand.amplitude": (-10.0, 10.0, "m/s"),
    "demand.period": (1.0, 1e6, "steps"),
    "demand.changes": (0, 10.0, "(after_step, m/s): the speeds"),
    "disturbance.amplitude": (-1e4, 1e4, "N m"),
    "disturbance.joints": (0.0, 100.0, "(weights)"),
    "disturbance.first_step": (0, MAX_STEPS, "steps"),
    "disturbance.n_steps": (0, MAX_STEPS, "steps"),
    "plant.torque_limit": (0.0, 1e4, "N m (0: off)"),
    "plant.friction": (1e-3, 10.0, "(Coulomb mu)"),
    "plant.max_slip": (1e-6, 10.0, "m (the longest slide in one stance)"),
    "low_level.k": (0.0, 1e6, "(FLBS gain)"),
    "low_level.lambda1": (0.0, 1e6, "(FLBS gain)"),
    "low_level.lambda2": (0.0, 1e6, "(FLBS gain)"),
    "low_level.lambda3": (0.0, 1e6, "(FLBS gain)"),
}


def _values(key: str, value) -> list[float]:
    if key == "demand.changes":
        return [float(speed) for _, speed in value]
    if isinstance(value, (tuple, list)):
        return [float(v) for v in value]
    return [float(value)]


def out_of_range(key: str, value) -> str | None:
    """The problem with `value` for `key` (e.g. "low_level.dt"), or None when in range."""
    bound = RANGES.get(key)
    if bound is None or isinstance(value, bool):
        return None
    low, high, unit = bound
    for v in _values(key, value):
        if not low <= v <= high:
            return (
                f"must be in [{low:g}, {high:g}] {unit}, got {v:g}; a value outside it "
                "cannot be meant or would exhaust time or memory"
            ).replace("  ", " ")
    return None


def check_ranges(path, name: str, obj) -> None:
    """Raise ScenarioError for the first field of table `name` outside its range."""
    for f in fields(obj):
        key = f"{name}.{f.name}"
        value = getattr(obj, f.name)
        if isinstance(value, (int, float, tuple, list)):
            problem = out_of_range(key, value)
            if problem is not None:
                raise ScenarioError(f"{path}: key '{key}': {problem}")
