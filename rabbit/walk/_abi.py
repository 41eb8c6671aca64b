"""The C core's interface as ctypes sees it (rabbit_walk.h, rabbit_walk_scenario.h): return
codes, modes, the plant functions, fall causes, the output struct and the argument and result
types of each entry."""

from __future__ import annotations

import ctypes

from rabbit_codegen.params import N_PLANT_PARAMS as N_PLANT_PARAMS

DONE, FULL, STEP, UPDATE, FELL, TICK = 0, 1, 2, 3, 4, 5
KNOBS_GAIT, KNOBS_FAMILY = 0, 1
HL_INTERNAL, HL_EXTERNAL = 0, 1
FEEDBACK_MODEL, FEEDBACK_MEASURED = 0, 1
DEMAND_STEPS, DEMAND_SINE = 0, 1
"""rabbit_walk_scenario.h: the scenario driver's demand kinds."""

PLANT_FUNCTIONS = (
    "rabbit_forward_dynamics",
    "rabbit_stance_force",
    "rabbit_swing_foot",
    "rabbit_kinematics",
    "rabbit_impact_map",
)
"""The members of rabbit_walk_plant, in order."""

PLANT_PARAM_FUNCTIONS = tuple(n.replace("rabbit_", "rabbit_plant_", 1) for n in PLANT_FUNCTIONS)
"""The parametric plant functions (link parameters as the last input), in the same order."""

PLANT_SLIDING_FUNCTIONS = (
    "rabbit_sliding_dynamics",
    "rabbit_sliding_impact_map",
    "rabbit_flight_dynamics",
    "rabbit_foot_inverse_inertia",
)
"""The members of rabbit_walk_plant after params: the stance foot sliding and in the air
(contact "slip")."""

PLANT_PARAM_SLIDING_FUNCTIONS = tuple(
    n.replace("rabbit_", "rabbit_plant_", 1) for n in PLANT_SLIDING_FUNCTIONS
)

FALL_NAMES = (  # indexed by the C core's RABBIT_WALK_FALL_* (rabbit_walk_fall_name)
    "none",
    "hip_low",
    "theta_dot_reversed",
    "normal_force",
    "no_impact",
    "scuff",
    "diverged",
    "slip",
)


class WalkError(RuntimeError):
    """The C core refused a configuration or a generated function failed."""


class Output(ctypes.Structure):
    """rabbit_walk_output: where a C span writes its samples and step records."""

    _fields_ = [
        ("samples", ctypes.c_void_p),
        ("samples_cap", ctypes.c_long),
        ("n_samples", ctypes.c_long),
        ("steps", ctypes.c_void_p),
        ("steps_cap", ctypes.c_long),
        ("n_steps", ctypes.c_long),
        ("stop_each_step", ctypes.c_int),
        ("stop_each_tick", ctypes.c_int),
    ]


_P = ctypes.c_void_p
_D = ctypes.c_double

SIGNATURES = {
    "rabbit_walk_sizeof": (ctypes.c_size_t, []),
    "rabbit_walk_struct_size": (ctypes.c_long, [ctypes.c_int]),
    "rabbit_walk_fields": (
        ctypes.c_int,
        [ctypes.c_int, ctypes.c_int, ctypes.POINTER(ctypes.c_char_p), _P, _P, _P],
    ),
    "rabbit_walk_default_config": (None, [_P]),
    "rabbit_walk_scenario_default": (None, [_P]),
    "rabbit_walk_scenario_check": (ctypes.c_char_p, [_P]),
    "rabbit_walk_scenario_demand": (_D, [_P, _D]),
    "rabbit_walk_scenario_demand_rate": (_D, [_P, _D]),
    "rabbit_walk_set_input": (None, [_P, _P, _P]),
    "rabbit_walk_set_demand": (None, [_P, _D, _D]),
    "rabbit_walk_set_step_demand": (None, [_P, _D]),
    "rabbit_walk_set_disturbance": (None, [_P, _P]),
    "rabbit_walk_init": (ctypes.c_int, [_P, _P, _P]),
    "rabbit_walk_set_state": (
        ctypes.c_int,
        [_P, _D, _P, _P, _P, ctypes.c_int, _D, ctypes.c_int],
    ),
    "rabbit_walk_run": (ctypes.c_int, [_P, ctypes.c_long, _D, _P]),
    "rabbit_walk_command": (None, [_P, _P, _P, _P]),
    "rabbit_walk_peek": (None, [_P, _P]),
    "rabbit_walk_get_state": (None, [_P, _P, _P, _P, _P, _P, _P, _P, _P, _P]),
    "rabbit_walk_fall": (
        ctypes.c_int,
        [_P, _P, _P, ctypes.POINTER(ctypes.c_char_p)],
    ),
    "rabbit_walk_knobs": (ctypes.c_int, [_P, _P, _P, _P, _P]),
    "rabbit_walk_valid": (ctypes.c_int, [_P, _P]),
    "rabbit_walk_hzd": (ctypes.c_int, [_P, _P, _P, _P]),
    "rabbit_walk_locate_impact": (ctypes.c_int, [_P, _P, _D, _D, _D, _P]),
    "rabbit_walk_strerror": (ctypes.c_char_p, [ctypes.c_int]),
    "rabbit_walk_fall_name": (ctypes.c_char_p, [ctypes.c_int]),
    "rabbit_walk_critic": (None, [_P, _D, _D, _P, _P]),
    "rabbit_walk_calls": (ctypes.c_int, [_P, _P]),
    "rabbit_walk_set_plant": (None, [_P, _P]),
    "rabbit_walk_control": (ctypes.c_int, [_P, _P, _P, _P, _P, _P]),
    "rabbit_walk_touchdown": (ctypes.c_int, [_P, _D, _P, _P, _P]),
    "rabbit_walk_call_name": (ctypes.c_char_p, [ctypes.c_int]),
    "rabbit_walk_follow": (None, [_P, _P, _D, _D, _D]),
}
"""Entry point -> (result type, argument types)."""


def declare(cdll: ctypes.CDLL) -> None:
    """Set the result and argument types of the C core's entry points in cdll."""
    for name, (res, args) in SIGNATURES.items():
        fn = getattr(cdll, name)
        fn.restype = res
        fn.argtypes = args
