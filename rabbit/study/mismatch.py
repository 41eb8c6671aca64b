"""Study kind `mismatch`: random model-parameter perturbations of the plant, with the
paper's model feedback and with measured-speed feedback.

Trial i walks the base scenario (paper-step's controller: the default gait family, the pace
knob; the plant held to physics: torque limit 150 N m, friction mu 0.7, contact "report": a
friction-cone violation is counted, column slip_steps, and the run goes on, because on a
mismatched plant the first impact's transient often leaves the cone for a few ticks even at
5 %; summary.json's strict_contact gives the survival had they ended the run) at a constant
demand of `speed` (1.0 m/s) for `steps` (40) steps, or to a fall, on a plant whose
12 link parameters differ from the controller's model; the controller keeps its own model.
The plant is the parametric plant of the controller's own generated library
(rabbit_plant_*, `Walker.set_plant_params`): no model is generated per trial.

Pairs: trials 2k and 2k + 1 walk the same perturbed robot, with `[high_level] feedback`
"model" (the paper's law: e = F(beta) - v_d, the walked speed is never measured) and
"measured" (the bias estimate of F from the walked speed; docs/control.md). The pair's
magnitude class is `magnitudes[k % len(magnitudes)]` (stratified: every class and feedback
gets the same number of trials, +-1) and its perturbation comes from the random generator of
trial k (rabbit.study.kinds.trial_rng(seed, k)): so a row is a pure function of (params,
index, seed) and the two feedbacks of a pair face the same robot.

Perturbation at magnitude m (a fraction, e.g. 0.2 for the 20 % class): for each of torso,
femur and tibia, in the order length, mass, inertia, com, a relative change r uniform in
[-1, 1] scaled by m for masses and inertias and by m/2 for lengths and COM positions:
value * (1 + scale * r). (At m <= 0.3 the COM stays on its link; a COM beyond its perturbed
link would be clipped to its length, never reached with the built-in model.) Gravity and
the actuators are the model file's.

The row: trial, seed (the pair's 64-bit seed, the same for both rows of a pair), pair,
class (the magnitude [%]), feedback, survived (1: walked all steps), fall_cause, fall_step,
steps_completed, slip_steps (completed steps with a friction-cone violation), speed_error
(survivors: mean |v_actual - v_d| / v_d over the last `tail` (5) steps [-]; empty for a
fall), signed_error (mean (v_actual - v_d) / v_d, same steps),
final_speed [m/s], peak_abs_u [N m], max_friction_ratio, the 12 plant parameters
(torso_length ... tibia_com, the perturbed values), fall_detail.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

import numpy as np

from . import closed_loop
from .kinds import Kind, error_row, trial_rng, trial_scenario, trial_seed

FEEDBACKS = ("model", "measured")
"""Trial 2k + j runs with FEEDBACKS[j]."""

MAGNITUDES = (0.0, 5.0, 10.0, 20.0, 30.0)
"""Default magnitude classes [%]."""

LINKS = ("torso", "femur", "tibia")
KEYS = ("length", "mass", "inertia", "com")
SCALES = {"length": 0.5, "mass": 1.0, "inertia": 1.0, "com": 0.5}
"""The relative perturbation of a key is uniform in +-SCALES[key] * magnitude."""
PARAM_COLUMNS = tuple(f"{link}_{key}" for link in LINKS for key in KEYS)


@dataclass(frozen=True)
class MismatchParams:
    """Parameters of a mismatch study (module doc): base scenario and gait, demand speed
    [m/s], magnitude classes [%], the run (steps, tail steps of the speed error) and the
    plant (torque_limit [N m], friction mu, contact)."""

    scenario: str = "paper-step"
    gait: str = "family"
    knobs: tuple[str, ...] = ("pace",)
    model: str = "rabbit"  # the controller's robot (built-in name, .toml or .urdf)
    speed: float = 1.0
    magnitudes: tuple[float, ...] = MAGNITUDES
    steps: int = 40
    tail: int = 5
    torque_limit: float = 150.0
    friction: float = 0.7
    contact: str = "report"


COLUMNS = (
    "trial",
    "seed",
    "pair",
    "class",
    "feedback",
    "survived",
    "fall_cause",
    "fall_step",
    "steps_completed",
    "slip_steps",
    "speed_error",
    "signed_error",
    "final_speed",
    "peak_abs_u",
    "max_friction_ratio",
    *PARAM_COLUMNS,
    "fall_detail",
)


def check(p: MismatchParams) -> None:
    """ValueError when the parameters cannot make a mismatch study."""
    if not p.magnitudes:
        raise ValueError("mismatch: give at least one magnitude class")
    if any(not 0 <= m < 100 for m in p.magnitudes):
        raise ValueError("mismatch: magnitudes are percentages in [0, 100)")
    if not 1 <= p.tail <= p.steps:
        raise ValueError(f"mismatch: tail = {p.tail} steps must fit in --steps {p.steps}")


def perturbed_params(base: list[float], magnitude: float, rng: np.random.Generator):
    """The 12 plant parameters (rabbit_codegen.params.PLANT_PARAM_NAMES order) of one
    perturbed robot: magnitude [%], draws from rng in that order (module doc)."""
    m = magnitude / 100.0
    out = []
    for i in range(len(LINKS)):
        values = {
            k: base[4 * i + j] * (1.0 + SCALES[k] * m * rng.uniform(-1.0, 1.0))
            for j, k in enumerate(KEYS)
        }
        values["com"] = min(values["com"], values["length"])
        out += [values[k] for k in KEYS]
    return out


@functools.lru_cache(maxsize=8)
def _base(p: MismatchParams):
    """The trial scenario at feedback "model" (once per process and parameter set)."""
    return trial_scenario(p, "mismatch", model="", contact=p.contact)


def scenario(p: MismatchParams, feedback: str):
    """The scenario of one trial (the plant's parameters go through set_plant_params)."""
    sc = _base(p)
    return replace(sc, high_level=replace(sc.high_level, feedback=feedback))


def run_with_plant_params(sc, steps: int, params) -> closed_loop.Outcome:
    """closed_loop.run of `sc` on the parametric plant with link parameters `params`."""
    return closed_loop.run(sc, steps, plant_params=params)


def warm(p: MismatchParams) -> None:
    """Load the gait family, knob maps, reachable ranges and C core of the study."""
    for fb in FEEDBACKS:
        sc = scenario(p, fb)
        closed_loop.warm(sc.gait, sc.high_level, sc.knobs, sc.model)


def trial(p: MismatchParams, index: int, seed: int) -> dict:
    """Trial `index` of a mismatch study with seed `seed` (module doc): its row."""
    from rabbit_codegen.params import plant_param_vector

    from ..walk import WalkError

    pair, feedback = divmod(index, len(FEEDBACKS))
    feedback = FEEDBACKS[feedback]
    magnitude = float(p.magnitudes[pair % len(p.magnitudes)])
    sc = scenario(p, feedback)
    base = plant_param_vector(closed_loop.gait(sc.gait, sc.model).library.params)
    params = perturbed_params(base, magnitude, trial_rng(seed, pair))
    row = {
        "trial": index,
        "seed": trial_seed(seed, pair),
        "pair": pair,
        "class": magnitude,
        "feedback": feedback,
    }
    values = dict(zip(PARAM_COLUMNS, params, strict=True))
    try:
        o = closed_loop.run(sc, p.steps, plant_params=params)
        slips = o.slip_steps
    except WalkError as exc:  # a numerical failure of the core: recorded, not fatal
        return error_row(row, COLUMNS, exc, slip_steps=-1, **values)
    survived = not o.fell and o.steps_completed >= p.steps
    rel = [(a - d) / d for a, d in zip(o.v_actual[-p.tail :], o.v_desired[-p.tail :])]
    return {
        **row,
        "survived": int(survived),
        "fall_cause": o.fall_cause,
        "fall_step": o.fall_step,
        "steps_completed": o.steps_completed,
        "slip_steps": slips,
        "speed_error": sum(abs(e) for e in rel) / p.tail if survived else math.nan,
        "signed_error": sum(rel) / p.tail if survived else math.nan,
        "final_speed": o.v_actual[-1] if o.v_actual else math.nan,
        "peak_abs_u": o.peak_abs_u,
        "max_friction_ratio": o.max_friction_ratio,
        **values,
        "fall_detail": o.fall_detail,
    }


def extra(rows: list[dict], p: MismatchParams) -> dict:
    """summary.json's `speed_error`: per feedback and magnitude class, the survivors' steady
    relative speed error (mean, median, 90th percentile, max) and `design` (the draws)."""
    from .stats import wilson_interval

    table: dict = {}
    strict: dict = {}
    for fb in FEEDBACKS:
        per = {}
        for m in p.magnitudes:
            e = [
                float(r["speed_error"])
                for r in rows
                if r["feedback"] == fb
                and float(r["class"]) == float(m)
                and int(r["survived"])
                and not math.isnan(float(r["speed_error"]))
            ]
            per[f"{float(m):g}"] = {
                "survivors": len(e),
                "mean": float(np.mean(e)) if e else math.nan,
                "median": float(np.median(e)) if e else math.nan,
                "p90": float(np.percentile(e, 90)) if e else math.nan,
                "max": float(np.max(e)) if e else math.nan,
            }
        table[fb] = per
        strict[fb] = {}
        for m in p.magnitudes:
            mine = [r for r in rows if r["feedback"] == fb and float(r["class"]) == float(m)]
            k = sum(int(r["survived"]) and int(r["slip_steps"]) == 0 for r in mine)
            lo, hi = wilson_interval(k, len(mine))
            strict[fb][f"{float(m):g}"] = {
                "trials": len(mine),
                "survived": k,
                "survival_rate": k / len(mine) if mine else math.nan,
                "ci95": [lo, hi],
            }
    return {
        "speed_error": {
            "definition": f"mean |v_actual - v_d| / v_d over the last {p.tail} steps [-]",
            "by_feedback": table,
        },
        "strict_contact": {
            "note": "survival had a friction-cone violation (strict contact: a slip) ended "
            "the run: the survivors with slip_steps = 0",
            "by_feedback": strict,
        },
        "design": {
            "pairs": "trials 2k, 2k+1: the same perturbed robot, feedback model / measured",
            "perturbation": "value * (1 + s m r), r uniform in [-1, 1]; s = 1 for masses "
            "and inertias, 1/2 for lengths and COM positions; m = the class [%] / 100",
            "speed": p.speed,
            "steps": p.steps,
        },
    }


KIND = Kind(
    name="mismatch",
    description=(
        "random perturbations of the plant's 12 link parameters (masses and inertias "
        "+-m, lengths and COMs +-m/2) at stratified magnitude m, the default gait family at "
        "1.0 m/s, model vs measured speed feedback"
    ),
    defaults=MismatchParams(),
    trial=trial,
    columns=COLUMNS,
    x_label="parameter mismatch",
    x_unit="%",
    series="feedback",
    check=check,
    warm=warm,
    extra=extra,
)
