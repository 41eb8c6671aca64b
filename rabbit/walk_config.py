"""The C core's configuration (rabbit_walk_config) and scenario driver (rabbit_walk_scenario)
from the Python objects that describe a run: `HybridOptions` (low level and plant), a
`Scenario` (high level and critic; its demand and disturbance go to the scenario driver,
which feeds the controller's live inputs) and a knob map (a single gait or a gait family).
One place maps every field, so Python, the exported scenario file and the C example run the
very same configuration. A field no Python table holds keeps the C core's default
(rabbit_walk_default_config, read through the field tables: `Config`), e.g. reference_tau
(0.1 s: the time constant with which the limited reference returns to the shaped demand) and
shaping_delay (4 demand_filter: each of the two cascaded critically damped shaping stages
delays a slow signal by 2 tau, and the lead adds that back, so that a sine is not delayed by
the shaping meant for steps). The defaults the scenario tables hold are tied to the C core's
by tests/unit/test_core_contract.py.
"""

from __future__ import annotations

import math
import zlib
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ._cli import InputError
from .gait import Limits
from .knobs import FamilyKnobs, KnobMap
from .results import REACH_TOL
from .scenario import Scenario
from .walk import (
    DEMAND_SINE,
    DEMAND_STEPS,
    FEEDBACK_MEASURED,
    FEEDBACK_MODEL,
    HL_EXTERNAL,
    HL_INTERNAL,
    KNOBS_FAMILY,
    KNOBS_GAIT,
    Config,
    Core,
    ScenarioDriver,
)

if TYPE_CHECKING:
    from .sim.options import HybridOptions

CONTACT_CODES = {"report": 0, "strict": 1, "slip": 2}
"""HybridOptions.contact -> rabbit_walk_config.contact (RABBIT_WALK_CONTACT_*)."""


def hybrid_options(sc: Scenario) -> HybridOptions:
    """The low level and plant of a scenario as HybridOptions (the one place that maps them)."""
    from .sim.options import FLBSGains, HybridOptions

    ll = sc.low_level
    return HybridOptions(
        dt=ll.dt,
        substeps=ll.substeps,
        eps=ll.eps,
        reinit_u_at_impact=ll.reinit_u_at_impact,
        torque_filter=ll.torque_filter,
        filter_normal_min=ll.normal_force_min,
        friction_margin=ll.friction_margin,
        observer_gain=ll.observer_gain,
        gains=FLBSGains(ll.k, ll.lambda1, ll.lambda2, ll.lambda3),
        torque_limit=sc.plant.saturation,
        friction=sc.plant.friction,
        contact=sc.plant.contact,
        max_slip=sc.plant.max_slip,
    )


def low_level(cfg: Config, M: int, o: HybridOptions) -> Config:
    """The low level, falls and plant of HybridOptions."""
    cfg["M"] = M
    cfg["dt"] = o.dt
    cfg["substeps"] = o.substeps
    cfg["eps"] = o.eps
    cfg["gains"] = o.gains.as_vector()
    cfg["reinit_u"] = 1 if o.reinit_u_at_impact else 0
    cfg["event_tol"] = o.event_tol
    cfg["torque_limit"] = o.torque_limit if o.torque_limit is not None else 0.0
    cfg["hip_min"] = o.hip_min
    cfg["theta_dot_min"] = o.theta_dot_min
    cfg["normal_force_min"] = o.normal_force_min
    cfg["max_step_time"] = o.max_step_time
    cfg["scuff_depth"] = o.scuff_depth
    cfg["friction"] = o.friction if o.friction is not None else 0.0
    cfg["contact"] = CONTACT_CODES[o.contact]
    cfg["max_slip"] = o.max_slip
    cfg["torque_filter"] = 1 if o.torque_filter else 0
    cfg["filter_normal_min"] = o.filter_normal_min
    cfg["friction_margin"] = o.friction_margin
    cfg["observer_gain"] = o.observer_gain
    cfg["record"] = 1 if o.record_trajectory else 0
    return cfg


def external(core: Core, M: int, o: HybridOptions, beta, every: int | None) -> Config:
    """A low level commanded from outside (beta, dbeta, tau_dist) every `every` ticks
    (None: once, at the start)."""
    cfg = low_level(Config(core), M, o)
    cfg["high_level"] = HL_EXTERNAL
    cfg["knob_map"] = KNOBS_GAIT
    cfg["beta_nom"] = np.asarray(beta, dtype=float)
    cfg["update_period"] = o.dt * (every if every is not None else 2**30)
    return cfg


def scenario(core: Core, sc: Scenario, knobs: KnobMap, o: HybridOptions, reachable: dict) -> Config:
    """The whole closed loop of a scenario on a knob map, high level in C."""
    unknown = [k for k in sc.knobs if k not in knobs.names]
    if unknown:
        raise ValueError(f"knobs {unknown} not available; this gait has {knobs.names}")
    cfg = low_level(Config(core), knobs.M, o)
    hp, cr = sc.high_level, sc.critic
    cfg["high_level"] = HL_INTERNAL
    cfg["active"] = [1 if n in sc.knobs else 0 for n in knobs.names]
    cfg["k0"] = knobs.start()
    cfg["knob_scales"] = knobs.scales
    cfg["torso_bounds"] = knobs.torso_bounds  # the scenario's, on a family widened to
    cfg["step_bounds"] = knobs.step_bounds  # contain its gaits (rabbit.knobs)
    cfg["limits"] = Limits().as_array()
    if isinstance(knobs, FamilyKnobs):
        fam = knobs.family
        pp = fam._interp
        cfg["knob_map"] = KNOBS_FAMILY
        cfg["family_n_chart"] = pp.c.shape[2]
        cfg["family_n_segments"] = pp.c.shape[1]
        cfg["family_knees"] = fam.knees
        cfg["family_breaks"] = pp.x
        cfg["family_coeffs"] = np.ascontiguousarray(pp.c).ravel()

    else:
        cfg["knob_map"] = KNOBS_GAIT
        cfg["beta_nom"] = knobs.gait.beta
    basis = reachable.get("basis")
    if basis in knobs.names and f"{basis}_min" in reachable:  # the march's verified segment
        cfg["valid_knob"] = knobs.names.index(basis)
        cfg["valid_range"] = (reachable[f"{basis}_min"], reachable[f"{basis}_max"])
    cfg["update_period"] = hp.update_period
    cfg["alpha1"], cfg["alpha2"] = hp.alpha1, hp.alpha2
    cfg["saturation_bisections"] = hp.saturation_bisections
    cfg["demand_filter"] = hp.demand_filter
    cfg["knob_filter"] = hp.knob_filter
    cfg["speed_tube"] = hp.speed_tube
    cfg["impact_window"] = hp.impact_window
    cfg["max_rate"] = hp.max_rate
    cfg["lead"] = hp.lead
    cfg["integral_band"] = hp.integral_band
    cfg["feedback"] = FEEDBACK_MEASURED if hp.feedback == "measured" else FEEDBACK_MODEL
    cfg["feedback_gain"] = hp.feedback_gain
    cfg["feedback_steady"] = hp.feedback_steady
    cfg["feedback_lag"] = hp.feedback_lag
    cfg["speed_min"], cfg["speed_max"] = reachable["speed_min"], reachable["speed_max"]
    cfg["reach_tol"] = REACH_TOL
    cfg["critic_enabled"] = 1 if cr.enabled else 0
    for name in (
        "E_max",
        "rate_band",
        "error_floor",
        "filter_time",
        "delta_l",
        "delta_m",
        "decrease",
        "increase",
        "alpha_min",
    ):
        cfg[name] = getattr(cr, name)
    cfg.driver = driver(core, sc)
    return cfg


def driver(core: Core, sc: Scenario) -> ScenarioDriver:
    """The scenario driver of a scenario: its demand schedule and disturbance pulses, fed to
    the controller through its live inputs every tick (rabbit_walk_scenario_input)."""
    drv = ScenarioDriver(core)
    dm, d = sc.demand, sc.disturbance
    drv["demand_kind"] = DEMAND_SINE if dm.kind == "sine" else DEMAND_STEPS
    drv["demand_initial"] = dm.initial
    drv["demand_n_changes"] = len(dm.changes)
    if dm.changes:
        drv["demand_changes"] = np.array(dm.changes, dtype=float).ravel()
    drv["demand_mean"], drv["demand_amplitude"] = dm.mean, dm.amplitude
    drv["demand_period"] = dm.period
    if d is not None:
        drv["dist_amplitude"] = d.amplitude
        drv["dist_joints"] = d.joints
        drv["dist_share"] = d.share
        drv["dist_phase"] = d.phase
        drv["dist_first_step"] = d.first_step
        drv["dist_n_steps"] = d.n_steps
    else:
        drv["dist_amplitude"] = 0.0
    return drv


def export_text(cfg: Config, header: list[str]) -> str:
    """The configuration as text for the C example: '#' comment lines, then one line per
    field of the configuration and then of its scenario driver, `name v1 v2 ...`, each value
    written exactly (integers as integers, doubles with repr's 17 significant digits)."""
    lines = [f"# {h}" for h in header]
    structs = [cfg] if cfg.driver is None else [cfg, cfg.driver]
    for struct in structs:
        for name, value in struct.items():
            values = np.atleast_1d(value)
            if name == "family_coeffs":
                n = cfg["family_n_chart"] * cfg["family_n_segments"] * 4
                values = values[:n]
            elif name == "demand_changes":
                values = values[: 2 * struct["demand_n_changes"]]
            lines.append(" ".join([name, *(_exact(v) for v in values.tolist())]))
    return "\n".join(lines) + "\n"


def seal(text: str) -> str:
    """`text` (whole lines) with the end line examples/run_file.c requires: `end LINES
    CRC32`, the number of lines before it and zlib's CRC-32 (8 hex digits) of their bytes
    (UTF-8). The C reader refuses a run file without it, or whose count or checksum differs:
    a file cut short, or with lines deleted, duplicated or edited. A program that edits a run
    file on purpose reseals it with this (after dropping the old end line)."""
    if text and not text.endswith("\n"):
        text += "\n"
    data = text.encode()
    lines = data.count(b"\n")
    return f"{text}end {lines} {zlib.crc32(data):08x}\n"


def _exact(v: int | float) -> str:
    if isinstance(v, int):
        return str(v)
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    if math.isnan(v):
        return "nan"
    return repr(v)


def write_export(cfg: Config, sc: Scenario, g, n_steps: int, path) -> None:
    """Write the run's configuration for examples/walker.c (`export_text`, sealed with its
    end line by `seal`; --export-c), whose library must be built from the model's generated
    C (named in the header)."""
    p = g.library.params
    text = export_text(
        cfg,
        [
            f"rabbit C-core run: scenario {sc.name}, gait {g.name} (M = {g.M}), {n_steps} steps",
            "written by `python -m rabbit.simulate --export-c`; run it with examples/walker.c",
            f"model '{p.name}' ({p.source}); build examples/walker.c on its generated C: "
            f"make -C examples RABBIT={g.library.generated_dir}",
        ],
    )
    try:
        Path(path).write_text(seal(f"steps {n_steps}\n" + text))
    except OSError as exc:
        raise InputError(f"--export-c {path}: cannot write ({exc.strerror})") from None
