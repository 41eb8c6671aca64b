"""What Python states about the C core, read against the loaded library: the fall names
(rabbit_walk_fall_name), and one home for each default: the scenario tables
(rabbit.scenario), HybridOptions and the constants of rabbit.walk_config against the C core's
rabbit_walk_default_config and rabbit_walk_scenario_default, field by field.

Both sides are read (the C defaults through the field tables of the loaded library, the
Python ones from the dataclasses): no value is written here, so a default changed on one
side only fails, and one changed on both sides passes. Every field of the C config is tied to
a Python default below, named as one each run supplies, or left to the C core alone.
"""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest
from conftest import requires_gcc

from rabbit import walk_config
from rabbit._library import load_library
from rabbit.gait import Limits
from rabbit.mujoco.limits import LIFT_HEIGHT, MAX_UNLOADED
from rabbit.results import REACH_TOL
from rabbit.scenario import Critic, Demand, Disturbance, HighLevel, LowLevel, Plant
from rabbit.sim.options import FLBSGains, HybridOptions
from rabbit.sim.records import FALL_CAUSES
from rabbit.walk import (
    DEMAND_STEPS,
    FALL_NAMES,
    FEEDBACK_MEASURED,
    FEEDBACK_MODEL,
    Config,
    Core,
    ScenarioDriver,
)

pytestmark = requires_gcc


@pytest.fixture(scope="module")
def core():
    return Core.of(load_library("rabbit"))


@pytest.fixture(scope="module")
def c_config(core):
    return Config(core)


@pytest.fixture(scope="module")
def c_scenario(core):
    return ScenarioDriver(core)


def test_fall_names_are_the_c_cores(core):
    """FALL_NAMES[i] is rabbit_walk_fall_name(i) for every cause, and the next code is unknown."""
    names = [core.lib.rabbit_walk_fall_name(i).decode() for i in range(len(FALL_NAMES) + 1)]
    assert names == [*FALL_NAMES, "unknown"]
    assert core.lib.rabbit_walk_fall_name(-1).decode() == "unknown"
    assert FALL_CAUSES == FALL_NAMES[1:] and FALL_NAMES[0] == "none"


def _gains(g) -> np.ndarray:
    return np.concatenate([np.asarray(v, dtype=float) for v in g])


FEEDBACK = {"model": FEEDBACK_MODEL, "measured": FEEDBACK_MEASURED}

# (Python table, its field) -> (C field, how the Python default reads as the C value)
TABLES = {
    (HighLevel, "alpha1"): ("alpha1", float),
    (HighLevel, "alpha2"): ("alpha2", float),
    (HighLevel, "update_period"): ("update_period", float),
    (HighLevel, "saturation_bisections"): ("saturation_bisections", int),
    (HighLevel, "torso_bounds"): ("torso_bounds", np.asarray),
    (HighLevel, "step_bounds"): ("step_bounds", np.asarray),
    (HighLevel, "demand_filter"): ("demand_filter", float),
    (HighLevel, "knob_filter"): ("knob_filter", float),
    (HighLevel, "speed_tube"): ("speed_tube", float),
    (HighLevel, "impact_window"): ("impact_window", float),
    (HighLevel, "max_rate"): ("max_rate", float),
    (HighLevel, "lead"): ("lead", float),
    (HighLevel, "integral_band"): ("integral_band", float),
    (HighLevel, "feedback"): ("feedback", FEEDBACK.__getitem__),
    (HighLevel, "feedback_gain"): ("feedback_gain", float),
    (HighLevel, "feedback_steady"): ("feedback_steady", float),
    (HighLevel, "feedback_lag"): ("feedback_lag", float),
    (Critic, "enabled"): ("critic_enabled", int),
    **{(Critic, n): (n, float) for n in ("E_max", "rate_band", "error_floor", "filter_time")},
    **{(Critic, n): (n, float) for n in ("delta_l", "delta_m", "decrease", "increase")},
    (Critic, "alpha_min"): ("alpha_min", float),
    (LowLevel, "dt"): ("dt", float),
    (LowLevel, "substeps"): ("substeps", int),
    (LowLevel, "eps"): ("eps", float),
    (LowLevel, "reinit_u_at_impact"): ("reinit_u", int),
    (LowLevel, "torque_filter"): ("torque_filter", int),
    (LowLevel, "normal_force_min"): ("filter_normal_min", float),  # the filter's margin
    (LowLevel, "friction_margin"): ("friction_margin", float),
    (LowLevel, "observer_gain"): ("observer_gain", float),
    (Plant, "torque_limit"): ("torque_limit", float),
    (Plant, "friction"): ("friction", float),
    (Plant, "contact"): ("contact", walk_config.CONTACT_CODES.__getitem__),
    (Plant, "max_slip"): ("max_slip", float),
}

# HybridOptions field -> C field; torque_limit and friction default to None (off) there, the
# integrator's research default, while a scenario and the C core walk with 150 N m, mu = 0.7.
HYBRID = {
    "dt": "dt",
    "substeps": "substeps",
    "eps": "eps",
    "reinit_u_at_impact": "reinit_u",
    "event_tol": "event_tol",
    "hip_min": "hip_min",
    "theta_dot_min": "theta_dot_min",
    "normal_force_min": "normal_force_min",
    "max_step_time": "max_step_time",
    "scuff_depth": "scuff_depth",
    "record_trajectory": "record",
    "contact": "contact",
    "max_slip": "max_slip",
    "filter_normal_min": "filter_normal_min",
    "friction_margin": "friction_margin",
}
HYBRID_OFF = {"torque_limit", "friction"}
# HybridOptions is the paper's bare low level: the filter and the observer, on in a scenario
# and the C core, are off there
HYBRID_BARE = {"torque_filter": False, "observer_gain": 0.0}
HYBRID_PYTHON_ONLY = {"gains", "raise_on_fall"}  # gains: tested with LowLevel's below

# C config fields each run sets from its gait, knob map, reachable range or research hook
CALLER_SUPPLIED = {
    "M",
    "knob_map",
    "active",
    "k0",
    "valid_knob",
    "valid_range",
    "beta_nom",
    "family_n_chart",
    "family_n_segments",
    "family_knees",
    "family_breaks",
    "family_coeffs",
    "high_level",
    "speed_min",
    "speed_max",
    "failure_bits",  # RABBIT_MARGIN_FAILURE_BITS of the generated header
}


def _default(table, name):
    return {f.name: f for f in fields(table)}[name].default


def _same(c_value, py_value) -> bool:
    return np.array_equal(np.asarray(c_value), np.asarray(py_value)) and (
        np.asarray(c_value).shape == np.asarray(py_value).shape
    )


@pytest.mark.parametrize(
    ("table", "name"), list(TABLES), ids=[f"{t.__name__}.{n}" for t, n in TABLES]
)
def test_scenario_table_default_is_the_c_default(c_config, table, name):
    c_name, as_c = TABLES[(table, name)]
    py = as_c(_default(table, name))
    assert _same(c_config[c_name], py), (c_name, c_config[c_name], py)


def test_knob_scales_and_gains_are_the_c_defaults(c_config):
    hl, ll = HighLevel(), LowLevel()
    assert _same(c_config["knob_scales"], [hl.pace_scale, *hl.knob_scales])
    assert _same(c_config["gains"], _gains((ll.k, ll.lambda1, ll.lambda2, ll.lambda3)))
    assert _same(c_config["gains"], FLBSGains().as_vector())
    assert _same(c_config["gains"], HybridOptions().gains.as_vector())


@pytest.mark.parametrize("name", sorted(HYBRID))
def test_hybrid_options_default_is_the_c_default(c_config, name):
    py = getattr(HybridOptions(), name)
    if name == "contact":
        py = walk_config.CONTACT_CODES[py]
    assert _same(c_config[HYBRID[name]], float(py) if isinstance(py, bool) else py), name


def test_hybrid_options_differ_only_where_documented():
    """Every field of HybridOptions is tied to the C core above, or named as off by default."""
    names = {f.name for f in fields(HybridOptions)}
    assert names == set(HYBRID) | HYBRID_OFF | HYBRID_PYTHON_ONLY | set(HYBRID_BARE)
    assert all(getattr(HybridOptions(), n) is None for n in HYBRID_OFF)
    assert {n: getattr(HybridOptions(), n) for n in HYBRID_BARE} == HYBRID_BARE


@pytest.mark.parametrize("name", sorted(HYBRID_BARE))
def test_the_c_core_and_a_scenario_turn_on_what_hybrid_options_leaves_off(c_config, name):
    assert c_config[name] != HYBRID_BARE[name]  # the same field names in C
    assert _same(c_config[name], float(getattr(LowLevel(), name)))


def test_python_constants_are_the_c_defaults(c_config):
    assert c_config["reach_tol"] == REACH_TOL  # the summary's "demand inside the range"
    assert _same(c_config["limits"], Limits().as_array())  # the validity verdict's limits
    # the rigid plant's flight judge is MuJoCo's hop judge (rabbit.mujoco.limits)
    assert c_config["max_flight"] == MAX_UNLOADED and c_config["max_lift"] == LIFT_HEIGHT


def test_every_c_config_field_has_one_home(c_config):
    tied = {c for c, _ in TABLES.values()} | set(HYBRID.values()) | HYBRID_OFF
    tied |= {"knob_scales", "gains", "reach_tol", "limits", "max_flight", "max_lift"}
    tied |= {"saturation_tol", "reference_tau", "shaping_delay"}  # C only: Python never sets them
    untied = set(c_config.layout.fields) - tied - CALLER_SUPPLIED
    assert not untied, f"C config fields with no Python default tied to them: {sorted(untied)}"


def test_demand_and_disturbance_defaults_are_the_c_scenario_defaults(c_scenario):
    dm, d = Demand(), Disturbance()
    assert dm.kind == "steps" and c_scenario["demand_kind"] == DEMAND_STEPS
    assert c_scenario["demand_initial"] == dm.initial
    assert c_scenario["demand_n_changes"] == len(dm.changes)
    assert c_scenario["demand_amplitude"] == dm.amplitude
    assert c_scenario["demand_period"] == dm.period
    assert c_scenario["dist_amplitude"] == d.amplitude
    assert _same(c_scenario["dist_joints"], d.joints)
    assert c_scenario["dist_share"] == d.share
    assert c_scenario["dist_phase"] == d.phase
    assert c_scenario["dist_first_step"] == d.first_step
    assert c_scenario["dist_n_steps"] == d.n_steps
    # the one difference: a sine's mean is 1.0 m/s in Python and 0 in C, where it is only
    # read with demand_kind = sine, which a caller sets together with its mean
    assert (c_scenario["demand_mean"], dm.mean) == (0.0, 1.0)


@pytest.mark.parametrize("name", ["paper-step", "paper-sine"])
def test_the_python_demand_is_the_c_drivers_bit_for_bit(core, name):
    """Demand.value (the reports) and rabbit_walk_scenario_demand (the run) on 4,000 points of
    s, the step demand's change points included; the C rate against central differences of
    the C demand."""
    from rabbit.scenario import load_scenario

    sc = load_scenario(name)
    drv = walk_config.driver(core, sc)
    s_grid = np.concatenate(
        [np.linspace(0.0, sc.steps, 4000), [float(a) for a, _ in sc.demand.changes]]
    )
    py = [sc.demand.value(float(s)) for s in s_grid]
    c = [core.lib.rabbit_walk_scenario_demand(drv.address, float(s)) for s in s_grid]
    assert py == c
    h = 1e-6
    for s in (0.3, 7.1, 22.9, 41.05):
        v = [core.lib.rabbit_walk_scenario_demand(drv.address, s + e) for e in (h, -h)]
        rate = core.lib.rabbit_walk_scenario_demand_rate(drv.address, s)
        assert rate == pytest.approx((v[0] - v[1]) / (2 * h), rel=1e-6, abs=1e-9)
