"""The MuJoCo plant engine (rabbit.mujoco.plant): the C core's controller on the MuJoCo robot.

* paper-step's first steps (demand 1.0 m/s) walk on MuJoCo without a fall, at the demanded
  speed: measured within 0.25 % per step at the default 0.1 ms step (bound 1 %), with the
  stance foot held (below 1 mm/s, 0.1 mm of travel: the foot sphere rolling);
* the same steps agree with the C core's own rigid loop to 1 %;
* slips are detected and named;
* the CLI runs `--plant mujoco` and `[plant] engine = "mujoco"`, writes the plant engine
  into summary.json, and refuses a bad engine name (and "mujoco" without the package).
"""

from __future__ import annotations

import builtins
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
from cli_support import run_module
from conftest import requires_gcc
from control_support import pace_walker

mujoco = pytest.importorskip("mujoco")

from rabbit.gait import load_gait  # noqa: E402
from rabbit.mujoco.limits import LIFT_HEIGHT, MAX_UNLOADED  # noqa: E402
from rabbit.mujoco.plant import SLIP_SPEED, run_mujoco  # noqa: E402
from rabbit.mujoco.plant_output import MujocoOutput  # noqa: E402
from rabbit.scenario import Plant, ScenarioError, load_scenario  # noqa: E402
from rabbit.simulate import simulate  # noqa: E402

pytestmark = requires_gcc
REPO = Path(__file__).resolve().parents[2]
STEPS = 6


@pytest.fixture(scope="module")
def family():
    return load_gait("family")


def _walker(family, v=1.0, friction=0.7):
    return pace_walker(family, v, friction)


def test_paper_step_walks_on_mujoco():
    summary = simulate("paper-step", steps=8, plant="mujoco", progress=False, figures=False)
    assert not summary["fell"], summary.get("fall")
    seg = summary["segments"][0]
    print(f"paper-step on MuJoCo: {seg}; {summary['mujoco']['real_time_factor']:.2f}x real time")
    assert summary["plant"]["engine"] == "mujoco"
    assert summary["mujoco"]["slip_ticks"] == 0 and not summary["mujoco"]["events"]
    # measured: the stance foot at most 0.8 mm/s and 0.06 mm from where it settled
    assert summary["mujoco"]["max_stance_speed"] < 0.1 * SLIP_SPEED
    assert summary["mujoco"]["max_stance_travel"] < 1e-4
    assert abs(seg["settled_speed"] - 1.0) <= 0.01


def test_mujoco_walks_like_the_rigid_core_loop(family):
    rigid = _walker(family).run(STEPS)
    out = run_mujoco(_walker(family), family.library.params, STEPS, friction=0.7)
    assert isinstance(out, MujocoOutput)
    assert out.fall is None and not out.interrupted
    v_mj, v_rigid = out.steps["average_speed"], rigid.steps["average_speed"]
    print(f"MuJoCo {np.round(v_mj, 4)} vs rigid {np.round(v_rigid, 4)}")
    assert len(v_mj) == STEPS
    # measured: within 0.25 % of each other and of the demand
    np.testing.assert_allclose(v_mj, v_rigid, rtol=1e-2)
    np.testing.assert_allclose(v_mj, 1.0, rtol=1e-2)
    np.testing.assert_allclose(out.steps["step_length"], rigid.steps["step_length"], rtol=1e-2)
    assert np.isfinite(out.samples["x"]).all()
    assert len(out.contact) == STEPS and out.mujoco_steps > 0
    assert all(c["strike_steps"] == 0 for c in out.contact[1:])  # the strike is over at once
    assert out.real_time_factor > 0 and out.simulated_time == pytest.approx(
        out.steps["t_impact"][-1], abs=2e-3
    )


def test_touchdown_at_the_step_also_walks(family):
    """The alternative: tell the walker at the MuJoCo step after the strike, hold its
    re-initialized u for the rest of the tick."""
    out = run_mujoco(_walker(family), family.library.params, 3, touchdown_at="step")
    assert out.fall is None
    np.testing.assert_allclose(out.steps["average_speed"], 1.0, rtol=1e-2)


def test_low_friction_is_a_slip(family):
    """mu = 0.3 is below the gait's stance friction ratio (0.34): strict contact ends the
    run as a slip in the first step."""
    out = run_mujoco(
        _walker(family, friction=0.3), family.library.params, 3, friction=0.3, contact="strict"
    )
    assert out.fall is not None and out.fall.cause == "slip", out.fall
    assert out.fall.step == 0


@pytest.mark.parametrize("mu", [0.30, 0.32])
def test_rigid_stick_slip_and_mujoco_agree_on_a_sliding_stance(family, mu):
    """Below the gait's stance friction ratio (0.34, late in the step), with the bare low
    level (no filter, no observer) and contact "slip" on both plants: the stance foot starts
    to slide late in step 0, backwards, and soon after loses its load. The rigid plant's
    stick-slip judge (rigid Coulomb contact) and MuJoCo's soft contact agree on when the
    foot starts to slide (|dx_f| past SLIP_SPEED) to 2 ms (measured: 1 ms or less) and end
    the walk the same way; MuJoCo's foot sphere unloads a little sooner than the rigid
    foot's F_n crosses zero. Then the foot lifts on both: the rigid plant's flight and
    MuJoCo's free foot rise past LIFT_HEIGHT (1 mm) within 5 ms of each other (measured: 0
    and 2 ms), before MAX_UNLOADED has passed, and that ends both runs."""
    rigid = _walker(family, friction=mu).run(3)
    foot = rigid.samples["stance_foot"]
    moving = np.flatnonzero(np.abs(foot[:, 1]) > SLIP_SPEED)
    assert moving.size, "the rigid stance foot must slide"
    t_slide = float(rigid.samples["t"][moving[0]])
    assert foot[-1, 0] - foot[0, 0] < -1e-4  # backwards, by most of a millimetre
    out = run_mujoco(_walker(family, friction=mu), family.library.params, 3, friction=mu,
                     contact="slip")  # fmt: skip
    slips = [e["time"] for e in out.events if e["kind"] == "slip"]
    print(f"mu {mu}: slide {t_slide:.3f} / {slips[:1]} s, fall {rigid.fall} / {out.fall}")
    assert slips and abs(slips[0] - t_slide) <= 2e-3
    assert rigid.fall is not None and out.fall is not None
    assert rigid.fall.cause == out.fall.cause == "normal_force"
    assert rigid.fall.step == out.fall.step == 0
    assert out.fall.detail.startswith("the stance foot left the floor"), out.fall
    assert rigid.fall.detail.startswith("the stance foot lifted off"), rigid.fall
    lifted = float(rigid.fall.detail.split(", ")[1].split(" mm up")[0]) * 1e-3
    assert lifted > LIFT_HEIGHT and rigid.fall.time - t_slide < MAX_UNLOADED
    assert abs(out.fall.time - rigid.fall.time) <= 5e-3


def test_engine_in_a_scenario_file(tmp_path):
    path = tmp_path / "s.toml"
    text = (REPO / "rabbit" / "scenarios" / "paper-step.toml").read_text()
    path.write_text(text + '\n[plant]\nengine = "mujoco"\n')
    assert load_scenario(path).plant.engine == "mujoco"
    path.write_text(text + '\n[plant]\nengine = "bullet"\n')
    with pytest.raises(ScenarioError, match=r"'plant\.engine'.*one of 'rigid', 'mujoco'"):
        load_scenario(path)


def test_mujoco_engine_without_the_package_names_pip(monkeypatch, tmp_path):
    real_import = builtins.__import__

    def no_mujoco(name, *args, **kw):
        if name == "mujoco":
            raise ImportError("No module named 'mujoco'")
        return real_import(name, *args, **kw)

    monkeypatch.setattr(builtins, "__import__", no_mujoco)
    path = tmp_path / "s.toml"
    path.write_text('name = "x"\n[plant]\nengine = "mujoco"\n')
    with pytest.raises(ScenarioError, match="pip install mujoco"):
        load_scenario(path)
    assert Plant().engine == "rigid"


def _cli(*args, cwd):
    return run_module("rabbit.simulate", *args, cwd=cwd, timeout=300)


def test_cli_plant_mujoco(tmp_path):
    out = tmp_path / "run"
    r = _cli(
        "--scenario", "paper-step", "--steps", "4", "--plant", "mujoco", "--out", str(out),
        "--no-figures", cwd=tmp_path,
    )  # fmt: skip
    assert r.returncode == 0, r.stderr
    rows = (out / "steps.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + 4
    summary = json.loads((out / "summary.json").read_text())
    assert summary["plant"]["engine"] == "mujoco"
    assert summary["mujoco"]["timestep"] == 1e-4 and summary["mujoco"]["real_time_factor"] > 0
    assert not summary["fell"]


def test_cli_refuses_a_bad_engine(tmp_path):
    r = _cli(
        "--scenario", "paper-step", "--steps", "2", "--plant", "bullet", "--out",
        str(tmp_path / "x"), "--no-figures", cwd=tmp_path,
    )  # fmt: skip
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), r.stderr
    assert "--plant" in lines[0] and "'bullet'" in lines[0] and "'mujoco'" in lines[0]
    assert not (tmp_path / "x").exists()


def test_measured_feedback_holds_paper_step_segments_on_mujoco(tmp_path):
    """paper-step on MuJoCo with feedback = "measured": the walked speed within 2 % of the
    demand on steps 8-14 (1.0 m/s) and 60-79 (1.2 m/s, ten steps after the 1.8 -> 1.2 drop)."""
    sc = load_scenario("paper-step")
    sc = dataclasses.replace(
        sc, steps=80, high_level=dataclasses.replace(sc.high_level, feedback="measured")
    )
    out = tmp_path / "measured"
    summary = simulate(sc, out=out, plant="mujoco", progress=False, figures=False, animation=False)
    assert not summary["fell"], summary.get("fall")
    rows = np.genfromtxt(out / "steps.csv", delimiter=",", names=True)
    for first, last, v in ((8, 15, 1.0), (60, 80, 1.2)):
        err = np.abs(rows["v_actual"][first:last] / v - 1)
        assert err.max() <= 0.02, (first, err.round(4))
    # steps.csv holds MuJoCo's own stance contact: inside its elliptic cone (mu = 0.7), no
    # slip (the controller's prediction on the measured state spikes past 1 at touchdowns)
    assert rows["max_friction_ratio"].max() <= 0.7 * (1 + 1e-9)
    assert rows["slip_ticks"].sum() == 0
