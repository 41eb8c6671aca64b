"""A finished (or interrupted) closed-loop run as RunResults: the step rows, the trajectory
arrays, the notes a reader of summary.json should see, and the run's provenance."""

from __future__ import annotations

import hashlib
import subprocess
import sys
from pathlib import Path

import numpy as np

from .gait import UnknownGaitError, gait_path
from .results import RunResults
from .scenario import Scenario
from .walk import WalkOutput


def results(sc, g, knobs, run: WalkOutput, reachable, wall, notes) -> RunResults:
    res = collect(sc, g, knobs, run, reachable, wall)
    res.plant = {
        "engine": sc.plant.engine,
        "torque_limit": sc.plant.saturation,
        "friction": sc.plant.friction,
        "contact": sc.plant.contact,
    }
    res.notes = list(notes) + notes_of(res)
    return res


def notes_of(res: RunResults) -> list[str]:
    """What a reader of summary.json should know: saturation, slips, the fall."""
    rows = res.steps
    out = []
    sat = sum(int(r["saturated"]) for r in rows)
    if sat:
        r = res.reachable
        out.append(
            f"{sat} of {len(rows)} steps saturated: the demand was outside the speed range "
            f"reachable with {'+'.join(res.knobs)} ({r['speed_min']:.3f}-"
            f"{r['speed_max']:.3f} m/s) and was held at its border"
        )
    slips = sum(int(r.get("slip_ticks", 0)) for r in rows)
    impact = sum(int(bool(r.get("impact_slip", 0))) for r in rows)
    if slips or impact:
        out.append(
            f"friction cone violated in {slips} ticks and at {impact} impacts (counted, "
            "contact = report)"
        )
    if res.fall is not None:
        out.append(f"fell in step {res.fall['step']}: {res.fall['cause']}")
    return out


def _plant_contact(run: WalkOutput) -> dict[int, dict]:
    """Per step, the contact as an independent plant measured it (MuJoCo: MujocoOutput.contact);
    empty for the rigid engine, whose plant is the controller's model."""
    return {int(c["step"]): c for c in getattr(run, "contact", None) or []}


def collect(sc: Scenario, g, knobs, run: WalkOutput, reachable: dict, wall: float) -> RunResults:
    rows = []
    plant = _plant_contact(run)
    for r in run.steps:
        rows.append(
            {
                "step": int(r["index"]),
                "t_start": float(r["t_start"]),
                "t_impact": float(r["t_impact"]),
                "step_length": float(r["step_length"]),
                "v_actual": float(r["average_speed"]),
                "v_desired": float(r["v_desired"]),
                "v_recommended": float(r["v_recommended"]),
                "pace": float(r["pace"]),
                "torso": float(r["torso"]),
                "step_length_c": float(r["step_length_c"]),
                "psi": float(r["psi"]),
                "alpha1": float(r["alpha1"]),
                "alpha2": float(r["alpha2"]),
                "saturated": int(r["saturated"] == 1.0),
                "disturbed": int(r["disturbed"] == 1.0),
                "peak_abs_u": float(r["peak_abs_u"]),
                "peak_abs_u_cmd": float(r["peak_abs_u_cmd"]),
                "filter_ticks": int(r["filter_ticks"]),
                "min_normal_force": float(r["min_normal_force"]),
                "max_friction_ratio": float(r["max_friction_ratio"]),
                "slip_ticks": int(r["slip_ticks"]),
                "impact_slip": int(r["impact_slip"]),
                "slide": float(r["slide"]),
                "jam_ticks": int(r["jam_ticks"]),
                "flights": int(r["flights"]),
                "flight_time": float(r["flight_time"]),
                "max_lift": float(r["max_lift"]),
            }
        )
        c = plant.get(rows[-1]["step"])
        if c is not None:  # the plant's own contact, not the controller's prediction
            rows[-1]["min_normal_force"] = float(c["min_stance_force"])
            rows[-1]["max_friction_ratio"] = float(c["max_cone_ratio"])
            rows[-1]["slip_ticks"] = int(c["slip_ticks"])
    s = run.samples
    n = len(s)
    x = np.asarray(s["x"]).reshape(n, 14)
    stance_x = np.zeros(n)
    offset, k = 0.0, 0
    # each step moves the stance foot by its length and by the stance foot's slide (slip)
    impacts = [(float(r["t_impact"]), float(r["step_length"] + r["slide_net"])) for r in run.steps]
    slide = np.asarray(s["stance_foot"]).reshape(n, 2)[:, 0]
    for i, t in enumerate(s["t"]):
        while k < len(impacts) and t >= impacts[k][0] - 1e-12:
            offset += impacts[k][1]
            k += 1
        stance_x[i] = offset + slide[i]
    knob_arrays = {"beta_c": np.column_stack([s["torso"], s["step_length"]])}
    if "pace" in knobs.names:
        knob_arrays["pace"] = np.array(s["pace"])
    trajectory = {
        "t": np.array(s["t"]),
        "q": x[:, 0:5],
        "dq": x[:, 5:10],
        "u": x[:, 10:14],
        "step": np.array(s["step"]).astype(int),
        **knob_arrays,
        "psi": np.array(s["psi"]),
        "alpha": np.asarray(s["alpha"]).reshape(n, 2),
        "v_desired": np.array(s["v_desired"]),
        "tau_dist": np.asarray(s["tau"]).reshape(n, 4),
        "y_norm": np.array(s["y_norm"]),
        "stance_foot_x": stance_x,
    }
    fall = None
    if run.fall is not None:
        f = run.fall
        fall = {"time": f.time, "step": f.step, "cause": f.cause, "detail": f.detail}
    d = sc.disturbance
    return RunResults(
        scenario=sc.name,
        gait=g.name,
        knobs=sc.knobs,
        steps=rows,
        trajectory=trajectory,
        reachable=reachable,
        fall=fall,
        wall_time=wall,
        simulated_time=float(s["t"][-1] - s["t"][0]) if n else 0.0,
        demand_kind=sc.demand.kind,
        demand_changes=[list(c) for c in sc.demand.changes],
        disturbance=None
        if d is None
        else {
            "first_step": d.first_step,
            "n_steps": d.n_steps,
            "share": d.share,
            "amplitude": d.amplitude,
        },
    )


def sha256_of(path) -> str | None:
    try:
        return hashlib.sha256(Path(path).read_bytes()).hexdigest()
    except (OSError, TypeError):
        return None


def git_commit() -> str | None:
    root = Path(__file__).resolve().parent.parent
    if not (root / ".git").exists():
        return None
    try:
        proc = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return proc.stdout.strip() or None if proc.returncode == 0 else None


def provenance(sc: Scenario, g, gait_name, command) -> dict:
    from importlib import metadata

    try:
        version = metadata.version("rabbit-biped")
    except metadata.PackageNotFoundError:
        version = None
    params = g.library.params
    try:
        gait_file = str(gait_path(gait_name))
    except UnknownGaitError:
        gait_file = None
    scenario_file = sc.source or None
    return {
        "provenance": {
            "package": "rabbit",
            "version": version,
            "git_commit": git_commit(),
            "command": list(command) if command is not None else list(sys.argv),
            "model": {"file": str(params.source), "sha256": sha256_of(params.source)},
            "gait": {"file": gait_file, "sha256": sha256_of(gait_file) if gait_file else None},
            "scenario": {
                "file": scenario_file,
                "sha256": sha256_of(scenario_file) if scenario_file else None,
            },
        },
        "reachable_definition": (
            "speed range of the valid region the knobs reach from the start gait "
            "(rabbit.reachable.reachable_range: along the pace, or the connected valid "
            "region of an atlas sweep inside high_level.torso_bounds/step_bounds); "
            "`python -m rabbit.gait atlas` reports the valid cells of its own grid"
        ),
    }
