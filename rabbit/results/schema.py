"""The files of a run folder and their one schema: each steps.csv column and trajectory.npz
array with its unit, description and whether a reader requires it (docs/results.md).
Everything else here (column tuples, unit tables, array shapes) is derived from it."""

from __future__ import annotations

from dataclasses import dataclass

STEPS_FILE = "steps.csv"
TRAJECTORY_FILE = "trajectory.npz"
SUMMARY_FILE = "summary.json"
COLUMNS_FILE = "columns.json"
FILES = (STEPS_FILE, TRAJECTORY_FILE, SUMMARY_FILE, COLUMNS_FILE)
"""The data files of a run folder (figures and animation.gif come beside them)."""


@dataclass(frozen=True)
class Column:
    """A steps.csv column: unit, description; required by readers (older runs may lack the
    others); integer: read back as int."""

    unit: str
    description: str
    required: bool = False
    integer: bool = False


@dataclass(frozen=True)
class Array:
    """A trajectory.npz array over the n control ticks: unit, description; widths: allowed
    sizes of the second axis (None: 1-D, length n); required by readers."""

    unit: str
    description: str
    widths: tuple[int, ...] | None = None
    required: bool = False


STEPS: dict[str, Column] = {
    "step": Column("-", "step index, 0-based", required=True, integer=True),
    "t_start": Column("s", "time of the step's start (the previous impact)", required=True),
    "t_impact": Column("s", "time of the step's impact", required=True),
    "step_length": Column("m", "walked step length (swing foot x at the impact)", required=True),
    "v_actual": Column(
        "m/s", "walked average speed of the step, step_length / duration", required=True
    ),
    "v_desired": Column("m/s", "demanded speed of the step", required=True),
    "v_recommended": Column(
        "m/s", "speed F of the gait the high level recommends at the step's end", required=True
    ),
    "pace": Column("m/s", "pace knob (gait family); empty/nan on a single gait"),
    "torso": Column(
        "rad", "torso angle at impact of the commanded gait (beta_c[0])", required=True
    ),
    "step_length_c": Column("m", "step length of the commanded gait (beta_c[1])"),
    "psi": Column("-", "critic's performance index at the step's end", required=True),
    "alpha1": Column("1/s", "gain alpha1 of the adaptive law at the step's end", required=True),
    "alpha2": Column("1/s", "gain alpha2 of the adaptive law at the step's end", required=True),
    "peak_abs_u": Column(
        "N m", "largest applied |u| over the step's joints and ticks (<= the torque limit)"
    ),
    "peak_abs_u_cmd": Column(
        "N m", "largest commanded |u| (the low level's, before the limit and the torque filter)"
    ),
    "filter_ticks": Column(
        "-", "ticks where a contact constraint of the torque filter acted", integer=True
    ),
    "min_normal_force": Column("N", "smallest normal ground reaction of the stance foot"),
    "max_friction_ratio": Column("-", "largest |F_x| / F_y of the stance foot"),
    "saturated": Column(
        "0/1", "the demand was held at the border of the reachable range", integer=True
    ),
    "disturbed": Column("0/1", "a disturbance pulse acted during the step", integer=True),
    "slip_ticks": Column("-", "ticks outside the friction cone (contact = report)"),
    "impact_slip": Column("0/1", "the impact impulse left the friction cone"),
    "slide": Column(
        "m", "path length of the stance foot's slide in the step (contact = slip; else 0)"
    ),
    "jam_ticks": Column(
        "-",
        "ticks with the cone violated and no unique slide (Painleve: the foot jams)",
        integer=True,
    ),
    "flights": Column(
        "-",
        "times the stance foot lifted off and flew (rigid plant, contact = slip; else 0)",
        integer=True,
    ),
    "flight_time": Column("s", "time the stance foot was in the air in the step"),
    "max_lift": Column("m", "the stance foot's highest point above the ground in the step"),
}
"""steps.csv, one row per completed step, in column order."""

TRAJECTORY: dict[str, Array] = {
    "t": Array("s", "time at each control tick", required=True),
    "q": Array("rad", "joint and absolute angles q1..q5", (5,), required=True),
    "dq": Array("rad/s", "their rates", (5,), required=True),
    "u": Array(
        "N m", "joint torques applied (after the plant's torque limit)", (4,), required=True
    ),
    "step": Array("-", "step index of each tick", required=True),
    "beta_c": Array("rad, m", "commanded torso angle at impact and step length", (1, 2)),
    "pace": Array("m/s", "commanded pace (gait family only)"),
    "psi": Array("-", "critic's performance index", required=True),
    "alpha": Array("1/s", "gains alpha1, alpha2 of the adaptive law", (2,)),
    "v_desired": Array("m/s", "demanded speed"),
    "tau_dist": Array("N m", "disturbance torques on the 4 joints", (4,)),
    "y_norm": Array("rad, rad/s", "output error ||(y, dy)|| of the low level"),
    "stance_foot_x": Array("m", "x of the stance foot (its slide included, contact = slip)"),
}
"""trajectory.npz, arrays at the control rate (a run may add others, e.g. names, units)."""

STEP_COLUMNS = tuple(STEPS)
"""The columns steps.csv is written with."""
REQUIRED_STEP_COLUMNS = tuple(n for n, c in STEPS.items() if c.required)
"""The columns a reader requires; the others of STEP_COLUMNS are optional (runs written by
older versions lack some)."""
OPTIONAL_STEP_COLUMNS = tuple(n for n, c in STEPS.items() if not c.required)
INTEGER_STEP_COLUMNS = tuple(n for n, c in STEPS.items() if c.integer)
STEP_UNITS = {n: (c.unit, c.description) for n, c in STEPS.items()}
"""Column -> (unit, description)."""

TRAJECTORY_ARRAYS = {n: a.widths for n, a in TRAJECTORY.items() if a.required}
"""Required array -> allowed widths of the second axis (None: a 1-D array of length n)."""
OPTIONAL_TRAJECTORY_ARRAYS = {n: a.widths for n, a in TRAJECTORY.items() if not a.required}
TRAJECTORY_UNITS = {n: (a.unit, a.description) for n, a in TRAJECTORY.items()}
"""Array -> (unit, description)."""
