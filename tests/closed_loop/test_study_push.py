"""The push study's signs and plants: pairs of a positive and a negative pulse that share a
phase and a seed, the positive trials of the earlier positive-only design kept, the plant's
default contact, and `--plant mujoco` (MuJoCo's own contact in the rows)."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO_ROOT, requires_gcc

from rabbit.scenario import Plant
from rabbit.study import closed_loop, kinds, push, runner
from rabbit.study.kinds import trial_seed

pytestmark = requires_gcc
P = dataclasses.replace(push.PushParams(), steps=5, first_step=1, tail=2)


def _text(row: dict) -> dict:
    return {k: json.dumps(v) for k, v in row.items()}  # nan == nan as text


def test_a_pair_is_the_positive_only_trial_and_its_negative_twin():
    old = dataclasses.replace(P, signs=(1.0,))
    for k in (3, 4):
        before = kinds.run_trial("rabbit.study.push", old, k, 11)
        pos = kinds.run_trial("rabbit.study.push", P, 2 * k, 11)
        neg = kinds.run_trial("rabbit.study.push", P, 2 * k + 1, 11)
        assert before["trial"] == k and pos["trial"] == 2 * k and neg["trial"] == 2 * k + 1
        assert (pos["pulse"], neg["pulse"], before["pulse"]) == ("positive", "negative", "positive")
        same = {c: v for c, v in _text(before).items() if c != "trial"}
        assert same == {c: v for c, v in _text(pos).items() if c != "trial"}
        assert neg["seed"] == pos["seed"] == trial_seed(11, k)
        assert neg["phase"] == pos["phase"] and neg["class"] == pos["class"] == P.magnitudes[k]
        assert neg["magnitude"] == -pos["magnitude"] < 0


def test_the_zero_class_has_no_negative_zero():
    row = kinds.run_trial("rabbit.study.push", P, 1, 0)  # pair 0: class 0, negative
    assert row["pulse"] == "negative" and row["class"] == 0.0
    assert math.copysign(1.0, row["magnitude"]) == 1.0


def test_parameters_are_checked():
    for bad in (
        dataclasses.replace(P, magnitudes=(-10.0, 0.0)),
        dataclasses.replace(P, signs=(1.0, 1.0)),
        dataclasses.replace(P, signs=(2.0,)),
        dataclasses.replace(P, plant="bullet"),
    ):
        with pytest.raises(ValueError):
            push.check(bad)


def test_the_trials_walk_the_plants_default_contact():
    assert push.PushParams().contact is None
    assert push._base(P).plant.contact == Plant().contact
    assert push._base(dataclasses.replace(P, contact="report")).plant.contact == "report"


def test_plant_is_only_for_kinds_that_have_one(tmp_path):
    r = subprocess.run(
        [sys.executable, "-m", "rabbit.study", "mismatch", "--trials", "2", "--out",
         str(tmp_path / "m"), "--plant", "mujoco"],
        capture_output=True, text=True, cwd=REPO_ROOT, timeout=120,
    )  # fmt: skip
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --plant"), r.stderr


def test_a_push_study_on_mujoco(tmp_path):
    pytest.importorskip("mujoco")
    from rabbit.mujoco.plant import run_mujoco

    params = dataclasses.replace(P, magnitudes=(0.0, 20.0))
    doc = runner.run_study(
        "push", 4, tmp_path / "mj", workers=1, seed=2, params=params, plant="mujoco",
        progress=False, figures=False,
    )  # fmt: skip
    assert doc["plant"]["engine"] == "mujoco" and doc["params"]["plant"] == "mujoco"
    assert doc["series"]["positive"]["survival_rate"]["0"] == 1.0
    # a row's friction ratio is MuJoCo's own stance contact (as a MuJoCo run's steps.csv)
    mj = dataclasses.replace(params, plant="mujoco")
    row = kinds.run_trial("rabbit.study.push", mj, 2, 2)
    sc = push.scenario(mj, row["magnitude"], row["phase"])
    assert sc.plant.engine == "mujoco"
    out = run_mujoco(
        closed_loop.walker(sc), closed_loop.gait("family").library.params, mj.steps,
        friction=sc.plant.friction, torque_limit=sc.plant.saturation, contact=sc.plant.contact,
    )  # fmt: skip
    closed = {int(i) for i in out.steps["index"]}
    assert row["steps_completed"] == len(out.steps)
    assert row["max_friction_ratio"] == max(
        c["max_cone_ratio"] for c in out.contact if c["step"] in closed
    )


def test_a_late_pulse_that_saturates_the_stance_hip_is_walked_through():
    """+100 N m from phase 0.839 of step 3 (a trial of the +100 N m class, seed 11): the
    onset's unknown tick leaves a tracking error whose correction, on top of the cancelling
    torque, reaches the 150 N m limit. Clipping each joint on its own then held the stance
    hip at the limit for some 60 ms while the outputs diverged, and the robot fell back
    (theta_dot_reversed in step 3, measured); with the limit taken in the outputs' metric
    (core/rabbit_torque_box.c) the limit binds for a few ticks (8, measured) and the walk
    goes on."""
    sc = push.scenario(push.PushParams(), 100.0, 0.839)
    out = closed_loop.walker(sc).run(10)
    s = out.samples
    applied = s["x"][:, 10:14] - s["dhat"]
    at_limit = np.abs(applied).max(axis=1) >= 150.0 - 1e-9
    assert at_limit.sum() >= 3  # the limit binds
    assert out.fall is None, out.fall
    assert s["step"][-1] >= 9


@pytest.mark.parametrize("phase", [0.76, 0.771])
def test_a_pulse_end_that_lifts_the_stance_foot_is_a_hop(phase):
    """+100 N m from phase 0.76 or 0.771 of step 3 (trials of the +100 N m class, seed 11):
    for one tick after the pulse ends the observer still subtracts it, and the stuck foot's
    reaction would pull. The rigid plant lifts the foot (both feet in the air), it skims
    below 0.3 mm for 10-28 ms (measured 16.8 and 12.6 ms) and lands again; the walk goes on,
    where before the flight phase both were a fall normal_force (lift-off) in step 3. The
    swing foot strikes while the stance foot is still in the air (the impact map with the
    old stance foot moving)."""
    from rabbit.mujoco.limits import LIFT_HEIGHT, MAX_UNLOADED

    out = closed_loop.walker(push.scenario(push.PushParams(), 100.0, phase)).run(10)
    assert out.fall is None, out.fall
    steps = {int(r["index"]): r for r in out.steps}
    assert steps[3]["flights"] >= 1 and steps[3]["flight_time"] > 0.01
    assert steps[3]["flight_time"] <= MAX_UNLOADED and 0 < steps[3]["max_lift"] < LIFT_HEIGHT
    assert all(steps[k]["flights"] == 0 for k in steps if k < 3)
