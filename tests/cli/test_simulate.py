"""Closed-loop scenarios through rabbit.simulate: tracking, scenarios, reachability, files."""

from __future__ import annotations

import csv
import dataclasses
import json

import numpy as np
import pytest

from rabbit.gait import Gait, load_gait
from rabbit.gait.family import GaitFamily
from rabbit.scenario import Demand, Plant, Scenario, load_scenario
from rabbit.simulate import simulate

PAPER_PLANT = Plant(torque_limit=0.0, contact="report")
"""The paper's plant: no torque limit (the `paper` gait needs about 600 N m), friction only
recorded."""


def _run(sc: Scenario, tmp_path, **kw):
    summary = simulate(sc, out=tmp_path, progress=False, figures=False, **kw)
    with (tmp_path / "steps.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    traj = dict(np.load(tmp_path / "trajectory.npz"))
    return summary, rows, traj


def _constant(name: str, v: float, steps: int, gait: str = "paper", **kw) -> Scenario:
    return Scenario(name=name, gait=gait, steps=steps, demand=Demand(kind="steps", initial=v), **kw)


@pytest.mark.parametrize("gait_name", ["paper", "family"])
def test_constant_nominal_demand_tracks_the_speed_map(gait_name, tmp_path):
    gait = load_gait(gait_name)
    if isinstance(gait, GaitFamily):
        F, kw = gait.point(gait.nominal_knobs()).speed, {"knobs": ("pace",)}
    else:
        F, kw = gait.speed(), {"plant": PAPER_PLANT}
    summary, rows, _ = _run(_constant("hold", F, 20, gait=gait_name, **kw), tmp_path)
    assert not summary["fell"] and len(rows) == 20
    v = np.array([float(r["v_actual"]) for r in rows])
    assert np.max(np.abs(v - F)) < 1e-4, v - F


def _swing_foot(q, p):
    e = lambda a: np.stack([-np.cos(a), np.sin(a)], axis=-1)  # noqa: E731
    hip = p.tibia.length * e(q[:, 0]) + p.femur.length * e(q[:, 1])
    return hip - p.femur.length * e(q[:, 3]) - p.tibia.length * e(q[:, 4])


def _recomputed_speeds(traj, p) -> np.ndarray:
    """Step length and time from the samples: the swing foot extrapolated to y = 0, plus the
    stance foot's net slide in the step (stance_foot_x: the steps before, then the slide)."""
    t, q, dq, step = traj["t"], traj["q"], traj["dq"], traj["step"]
    sfx, offset = traj["stance_foot_x"], 0.0
    foot = _swing_foot(q, p)
    h = 1e-7
    foot_next = _swing_foot(q + h * dq, p)
    vel = (foot_next - foot) / h
    change = np.flatnonzero(np.diff(step) != 0)
    t_imp, length = [], []
    for k in change:
        dt = -foot[k, 1] / vel[k, 1]
        t_imp.append(t[k] + dt)
        length.append(foot[k, 0] + vel[k, 0] * dt + sfx[k] - offset)
        offset += length[-1]
    t_imp = np.array(t_imp)
    starts = np.concatenate([[t[0]], t_imp[:-1]])
    return np.array(length) / (t_imp - starts)


def _gait_at(gait, pace: float, beta_c) -> Gait:
    """The gait at a logged (pace, torso angle, step length): offsets from the family chart."""
    if not isinstance(gait, GaitFamily):
        return gait.from_characterization(beta_c)
    c, _ = gait.chart(pace)
    return gait.gait([pace, beta_c[0] - c[3], beta_c[1] - c[0]])


def _shortened(name: str, steps: int) -> Scenario:
    sc = load_scenario(name)
    if sc.disturbance is not None:
        sc = dataclasses.replace(
            sc, disturbance=dataclasses.replace(sc.disturbance, first_step=3, n_steps=6)
        )
    return dataclasses.replace(sc, steps=steps)


@pytest.mark.parametrize("name", ["paper-step", "paper-sine", "paper-disturbance"])
def test_paper_scenarios_walk_and_files_agree(name, tmp_path):
    from rabbit_codegen.params import load_model

    sc = _shortened(name, 20 if name == "paper-step" else 12)
    summary, rows, traj = _run(sc, tmp_path)
    assert not summary["fell"], summary["fall"]
    assert len(rows) == sc.steps
    v = np.array([float(r["v_actual"]) for r in rows])
    v_traj = _recomputed_speeds(traj, load_model("rabbit"))
    np.testing.assert_allclose(v_traj, v, rtol=1e-4)
    gait = load_gait(sc.gait)
    for r in rows:
        bc = [float(r["torso"]), float(r["step_length_c"])]
        assert _gait_at(gait, float(r["pace"]), bc).margins().valid, bc
    for pace, bc in zip(traj["pace"][::50], traj["beta_c"][::50]):
        assert _gait_at(gait, pace, bc).margins().valid, bc
    if sc.disturbance is not None:
        disturbed = [int(r["disturbed"]) for r in rows]
        assert disturbed[3:9] == [1] * 6 and sum(disturbed) == 6
        assert np.abs(traj["tau_dist"]).max() == pytest.approx(100.0)
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["steps_completed"] == sc.steps


def test_reachable_step_demand_settles(tmp_path):
    sc = Scenario(
        name="up",
        gait="low-torque",
        steps=45,
        demand=Demand(kind="steps", initial=1.0, changes=((3, 1.2),)),
    )
    summary, rows, _ = _run(sc, tmp_path)
    seg = summary["segments"][1]
    assert seg["reachable"] and seg["demand"] == 1.2
    assert seg["steps_to_settle"] is not None and seg["steps_to_settle"] <= 35, seg
    v = np.array([float(r["v_actual"]) for r in rows])
    assert np.all(np.abs(v[3 + seg["steps_to_settle"] :] - 1.2) <= 0.02 * 1.2)


def test_unreachable_demand_saturates_and_keeps_walking(tmp_path, capsys):
    sc = Scenario(
        name="too-fast",
        gait="paper",
        steps=10,
        demand=Demand(kind="steps", initial=1.0, changes=((2, 5.0),)),
        plant=PAPER_PLANT,
    )
    summary = simulate(sc, out=tmp_path, progress=True, figures=False)
    err = capsys.readouterr().err
    assert "outside the valid region" in err and "5.000 m/s" in err
    assert not summary["fell"] and summary["steps_completed"] == 10
    seg = summary["segments"][1]
    assert seg["reachable"] is False and seg["saturated_steps"] > 0
    r = summary["reachable"]
    assert r["speed_min"] < 1.0 < r["speed_max"] < 5.0
    assert seg["settled_recommended"] == pytest.approx(seg["settled_speed"], rel=5e-3)


def test_torque_saturation_acts_only_when_reached(tmp_path):
    gait = Gait.load("low-torque")
    peak = gait.margins().values["peak_torque"]
    F = gait.speed()
    runs = {}
    for limit in (None, 2.0 * peak, 0.9 * peak):
        sc = _constant("sat", F, 4, gait="low-torque", torque_limit=limit)
        summary, rows, _ = _run(sc, tmp_path / str(limit))
        assert not summary["fell"]
        runs[limit] = np.array([float(r["v_actual"]) for r in rows])
    np.testing.assert_array_equal(runs[None], runs[2.0 * peak])
    assert np.max(np.abs(runs[0.9 * peak] - runs[None])) > 1e-5


def test_a_fall_is_reported_and_results_up_to_it_are_written(tmp_path, capsys):
    from rabbit.scenario import SCENARIOS_DIR
    from rabbit.simulate import main

    path = tmp_path / "push.toml"
    text = (SCENARIOS_DIR / "paper-disturbance.toml").read_text()
    text = text.replace("amplitude = 100.0", "amplitude = 400.0")
    path.write_text(
        text.replace("first_step = 30", "first_step = 2").replace("share = 0.2", "share = 1.0")
    )
    code = main(
        [
            "--scenario",
            str(path),
            "--out",
            str(tmp_path / "out"),
            "--steps",
            "8",
            "--no-figures",
            "--quiet",
        ]
    )
    out = capsys.readouterr()
    assert code == 1
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["fell"] and summary["fall"]["step"] >= 2
    assert "FELL at t =" in out.out and summary["fall"]["cause"] in out.out
    assert "the robot fell" in out.err
    with (tmp_path / "out" / "steps.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    assert len(rows) == summary["steps_completed"] == summary["fall"]["step"]
    traj = np.load(tmp_path / "out" / "trajectory.npz")
    assert traj["t"][-1] == pytest.approx(summary["fall"]["time"], abs=2e-3)


def test_cli_demo_smoke_writes_figures_and_animation(tmp_path, capsys):
    """`make demo`, shortened: the CLI with figures and the animation."""
    from rabbit.simulate import main

    out = tmp_path / "demo"
    code = main(["--scenario", "paper-step", "--steps", "3", "--out", str(out), "--quiet"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "demand 1.000 m/s -> settled" in printed and "no fall" in printed
    for name in (
        "steps.csv",
        "trajectory.npz",
        "summary.json",
        "speed.png",
        "phase_portraits.png",
        "characterization.png",
        "torques.png",
        "critic.png",
        "snapshots.png",
        "animation.gif",
    ):
        assert (out / name).stat().st_size > 300, name


def test_cli_bad_scenario_exits_2(tmp_path, capsys):
    from rabbit.simulate import main

    assert main(["--scenario", "paper-walk", "--out", str(tmp_path)]) == 2
    assert "unknown scenario 'paper-walk'" in capsys.readouterr().err
    assert main(["--scenario", "paper-step", "--steps", "0", "--out", str(tmp_path)]) == 2
    assert main(["--scenario", "paper-step", "--gait", "nope", "--out", str(tmp_path)]) == 2


@pytest.mark.parametrize("demand", [10.0, 100.0, 0.0, -1.0])
def test_any_demand_saturates_at_the_border_and_keeps_walking(demand, tmp_path):
    """A demand far outside the family's range (or not a speed at all) saturates."""
    sc = Scenario(
        name="any",
        gait="family",
        knobs=("pace",),
        steps=8,
        demand=Demand(kind="steps", initial=1.0, changes=((2, demand),)),
    )
    summary = simulate(sc, out=tmp_path, progress=False, figures=False)
    assert not summary["fell"], summary["fall"]
    assert summary["steps_completed"] == 8
    seg = summary["segments"][1]
    assert seg["reachable"] is False and seg["saturated_steps"] == 6
    r = summary["reachable"]
    border = r["speed_max"] if demand > 1.0 else r["speed_min"]
    rows = list(csv.DictReader((tmp_path / "steps.csv").open()))
    v_rec = [float(row["v_recommended"]) for row in rows]
    # the recommended speed moves monotonically toward the border and never past it
    moves = np.diff(v_rec[1:]) * np.sign(border - 1.0)
    assert np.all(moves >= -1e-9) and np.all(np.abs(np.array(v_rec) - 1.0) <= abs(border - 1.0))
