"""Study kind `push`: joint-torque pulses of random phase and stratified magnitude.

Trial i walks the base scenario (paper-step's controller: the default gait family, the pace
knob) at a constant demand of `speed` (1.0 m/s) on the plant held to physics (`plant`:
"rigid", the generated model, or "mujoco", rabbit.mujoco.plant; torque limit 150 N m,
friction mu 0.7, and the plant's default contact unless `contact` names one).
In step `first_step` (3) a pulse of `magnitude` N m acts on the joints with weights
`joints` (all four, 1) for `share` (0.2) of the step's predicted duration, starting at
`phase` of it; the run goes on to `steps` (10) steps in all, or to a fall.

Signs: with `signs` = (+1, -1) (the default) the trials come in pairs: trials 2k and 2k + 1
share pair k's class, phase and seed, and push with +magnitude and -magnitude. The column
`pulse` ("positive", "negative") is the study's series: each sign gets its own survival
table, curve and 50 % magnitude, on the class |magnitude|. Pair k draws what trial k drew
before signs existed, so trial 2k of a study is trial k of the same seed's positive-only
study (signs = (1,), the earlier design, where trial i is pair i).

Magnitude: the class centre `magnitudes[k % len(magnitudes)]` of pair k (a stratified
design: every class and sign gets the same number of trials, +-1; the magnitude is the class
centre exactly, so the positive 100 N m class is the paper's +100 N m x 20 % profile).
Phase: uniform in [0, 1) from the pair's own random generator
(rabbit.study.kinds.trial_rng(seed, k)).

The pulse acts only within its step: one that starts late is cut at the impact, and one
whose start comes after the impact does not act (column pulse_acted = 0).

The row: trial, seed (the pair's 64-bit seed), pulse (the sign), class (|magnitude|) and
magnitude (signed) [N m], phase,
pulse_acted (1: the pulse acted in its step; -1: unknown, the core failed), survived
(1: walked all steps), fall_cause, fall_step, fall_time [s], steps_completed, speed_error
[m/s] (survivors: mean |v_actual - v_desired| over the last `tail` (3) steps; empty for a
fall), peak_speed_error [m/s] (largest |v_actual - v_desired| from the pulse's step on),
final_speed [m/s] (the last completed step's walked speed), peak_abs_u [N m] (the
controller's u, whole run), peak_abs_torque [N m] (applied: min(peak_abs_u, torque_limit)),
max_friction_ratio (stance |F_x| / F_y over the completed steps; a `slip` fall is the tick
that exceeded mu), fall_detail (the core's description of the fall).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, replace

from ..scenario import Disturbance, Plant
from . import closed_loop
from .kinds import Kind, error_row, trial_rng, trial_scenario, trial_seed

PAPER_MAGNITUDE = 100.0
"""The paper's disturbance (section 6): +100 N m on every joint for 20 % of a step."""

MAGNITUDES = (0, 10, 20, 30, 40, 50, 60, 70, 80, 90, 100, 125, 150, 200, 250)
"""Default magnitude classes [N m]: 10 N m apart up to the paper's 100, coarser above."""


@dataclass(frozen=True)
class PushParams:
    """Parameters of a push study (module doc): base scenario and gait, demand speed
    [m/s], the pulse (magnitudes [N m], signs, joints weights, share of a step,
    first_step), the run (steps, tail steps of the speed error) and the plant (engine
    "rigid" or "mujoco", torque_limit [N m], friction mu, contact: None for the plant's
    default, `rabbit.scenario.Plant().contact`, or a [plant] contact mode)."""

    scenario: str = "paper-step"
    gait: str = "family"
    knobs: tuple[str, ...] = ("pace",)
    model: str = "rabbit"  # the controller's robot (built-in name, .toml or .urdf)
    speed: float = 1.0
    magnitudes: tuple[float, ...] = tuple(float(m) for m in MAGNITUDES)
    joints: tuple[float, ...] = (1.0, 1.0, 1.0, 1.0)
    share: float = 0.2
    first_step: int = 3
    steps: int = 10
    tail: int = 3
    torque_limit: float = 150.0
    friction: float = 0.7
    contact: str | None = None
    plant: str = "rigid"
    signs: tuple[float, ...] = (1.0, -1.0)


COLUMNS = (
    "trial",
    "seed",
    "pulse",
    "class",
    "magnitude",
    "phase",
    "pulse_acted",
    "survived",
    "fall_cause",
    "fall_step",
    "fall_time",
    "steps_completed",
    "speed_error",
    "peak_speed_error",
    "final_speed",
    "peak_abs_u",
    "peak_abs_torque",
    "max_friction_ratio",
    "fall_detail",
)


def check(p: PushParams) -> None:
    """ValueError when the parameters cannot make a push study."""
    if not p.magnitudes:
        raise ValueError("push: give at least one magnitude class")
    if any(float(m) < 0 for m in p.magnitudes):
        raise ValueError("push: magnitudes are class centres >= 0; signs gives the sign")
    if not p.signs or len(set(p.signs)) != len(p.signs) or set(p.signs) - {1.0, -1.0}:
        raise ValueError(f"push: signs must be distinct values of +1 and -1, got {p.signs}")
    if p.plant not in ("rigid", "mujoco"):
        raise ValueError(f"--plant must be 'rigid' or 'mujoco', got {p.plant!r}")
    if p.plant == "mujoco":
        from ..mujoco.mjcf import MujocoUnavailableError, require_mujoco

        try:
            require_mujoco()
        except MujocoUnavailableError as exc:
            raise ValueError(f"--plant mujoco: {exc}") from None
    if p.steps <= p.first_step:
        raise ValueError(
            f"--steps {p.steps}: the pulse acts in step {p.first_step}, so a push trial needs "
            f"more than {p.first_step} steps; give --steps {p.first_step + 4} or more"
        )
    if not 1 <= p.tail <= p.steps - p.first_step - 1:
        raise ValueError(
            f"push: tail = {p.tail} steps of speed error must fit after the pulse's step "
            f"({p.steps - p.first_step - 1} steps); give more --steps"
        )


@functools.lru_cache(maxsize=8)
def _base(p: PushParams):
    """The trial scenario without its pulse (once per process and parameter set)."""
    contact = Plant().contact if p.contact is None else p.contact
    return trial_scenario(p, "push", engine=p.plant, contact=contact)


def scenario(p: PushParams, magnitude: float, phase: float):
    """The scenario of one push: the base with its pulse."""
    return replace(
        _base(p),
        disturbance=Disturbance(
            amplitude=float(magnitude),
            joints=tuple(p.joints),
            share=float(p.share),
            first_step=int(p.first_step),
            phase=float(phase),
            n_steps=1,
        ),
    )


def warm(p: PushParams) -> None:
    """Load the gait family, knob map, reachable range and C core of the study."""
    sc = _base(p)
    closed_loop.warm(sc.gait, sc.high_level, sc.knobs, sc.model, engine=p.plant)


def trial(p: PushParams, index: int, seed: int) -> dict:
    """Trial `index` of a push study with seed `seed` (module doc): its row."""
    from ..walk import WalkError

    pair, sign = divmod(index, len(p.signs))
    size = float(p.magnitudes[pair % len(p.magnitudes)])
    magnitude = size * p.signs[sign] if size else size
    phase = float(trial_rng(seed, pair).random())
    row = {
        "trial": index,
        "seed": trial_seed(seed, pair),
        "pulse": "positive" if p.signs[sign] > 0 else "negative",
        "class": size,
        "magnitude": magnitude,
        "phase": phase,
    }
    try:
        o = closed_loop.run(scenario(p, magnitude, phase), p.steps)
    except WalkError as exc:  # a numerical failure of the core: recorded, not fatal
        return error_row(row, COLUMNS, exc, pulse_acted=-1)
    errors = [abs(a - d) for a, d in zip(o.v_actual, o.v_desired)]
    survived = not o.fell and o.steps_completed >= p.steps
    after = errors[p.first_step :]
    if o.steps_completed > p.first_step:
        acted = o.disturbed[p.first_step]
    else:  # the fall came in the pulse's step, which walked its orbit until the pulse
        acted = int(magnitude != 0.0)
    return {
        **row,
        "pulse_acted": acted,
        "survived": int(survived),
        "fall_cause": o.fall_cause,
        "fall_step": o.fall_step,
        "fall_time": o.fall_time,
        "steps_completed": o.steps_completed,
        "speed_error": sum(errors[-p.tail :]) / p.tail if survived else math.nan,
        "peak_speed_error": max(after) if after else math.nan,
        "final_speed": o.v_actual[-1] if o.v_actual else math.nan,
        "peak_abs_u": o.peak_abs_u,
        "peak_abs_torque": min(o.peak_abs_u, p.torque_limit)
        if p.torque_limit > 0
        else o.peak_abs_u,
        "max_friction_ratio": o.max_friction_ratio,
        "fall_detail": o.fall_detail,
    }


def _profile(rows: list[dict], p: PushParams, magnitude: float) -> dict:
    """Survival of the trials whose pulse was exactly `magnitude` (signed) [N m]."""
    from .stats import wilson_interval

    hit = [r for r in rows if float(r["magnitude"]) == magnitude]
    k, n = sum(int(r["survived"]) for r in hit), len(hit)
    lo, hi = wilson_interval(k, n)
    return {
        "magnitude": magnitude,
        "share": p.share,
        "joints": list(p.joints),
        "phase": "uniform in [0, 1)",
        "trials": n,
        "survived": k,
        "survival_rate": k / n if n else math.nan,
        "ci95": [lo, hi],
        "in_study": n > 0,
    }


def extra(rows: list[dict], p: PushParams) -> dict:
    """summary.json's `paper_profile`: survival of the +100 N m x 20 % pulse at a random
    phase (the positive 100 N m class; no trials when the study has no such class),
    `negative_profile`: the same for -100 N m, `pulses_not_acted`: the trials whose pulse
    started after the impact, and `plant`: the plant the trials walked."""
    missed = [r for r in rows if float(r["magnitude"]) != 0.0 and int(r["pulse_acted"]) == 0]
    base = _base(p).plant
    return {
        "pulses_not_acted": {
            "trials": len(missed),
            "note": "pulses of nonzero magnitude whose start came after the step's impact "
            "(phase near 1): they did not act, and their trials count as survivals",
        },
        "paper_profile": _profile(rows, p, PAPER_MAGNITUDE),
        "negative_profile": _profile(rows, p, -PAPER_MAGNITUDE),
        "plant": {
            "engine": base.engine,
            "contact": base.contact,
            "torque_limit": base.torque_limit,
            "friction": base.friction,
        },
    }


KIND = Kind(
    name="push",
    description=(
        "joint-torque pulses (all four joints, 20 % of one step) at a random phase, "
        "stratified magnitude and both signs on the default gait family at 1.0 m/s, the "
        "plant's default contact"
    ),
    defaults=PushParams(),
    trial=trial,
    columns=COLUMNS,
    x_label="pulse magnitude",
    x_unit="N m",
    series="pulse",
    check=check,
    warm=warm,
    extra=extra,
)
