"""One meaning of --model everywhere (the controller's robot), and a gait file refused on a
model other than the one it was optimized for."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import pytest
from cli_support import run_module
from conftest import MODELS_DIR

from rabbit.gait import load_gait
from rabbit.gait.model_record import GaitModelError, model_record
from rabbit.scenario import ScenarioError, load_scenario
from rabbit_codegen.model_files import model_hash
from rabbit_codegen.params import load_model


def _run(args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    return run_module(*args, cwd=cwd, timeout=600)


def test_committed_gaits_record_rabbits_hash():
    want = model_hash(load_model("rabbit"))
    for name in ("family", "paper", "low-torque", "fast"):
        data = json.loads((MODELS_DIR.parent / "gaits" / f"{name}.json").read_text())
        assert data["model"]["hash"] == want, name
    # the hash is of the physics, not of the file's text
    assert model_record(MODELS_DIR / "rabbit.urdf")["hash"] == want
    assert model_hash(load_model("rabbit-uniform")) != want


def test_rabbits_family_is_refused_on_another_model(uniform_model):
    with pytest.raises(GaitModelError) as info:
        load_gait("family", model="rabbit-uniform")
    text = str(info.value)
    assert "was optimized for model 'rabbit'" in text and "not for 'rabbit-uniform'" in text


@pytest.mark.parametrize(
    "args",
    [
        ["rabbit.gait", "report", "--gait", "family"],
        ["rabbit.gait", "export", "--gait", "family"],
        ["rabbit.simulate", "--scenario", "paper-step", "--out", "run", "--steps", "2"],
        ["rabbit.study", "push", "--trials", "1", "--out", "study", "--workers", "1"],
    ],
    ids=lambda a: " ".join(a[:2]),
)
def test_clis_refuse_a_family_of_another_model_with_status_2(tmp_path, uniform_model, args):
    proc = _run([*args, "--model", "rabbit-uniform"], tmp_path)
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert lines[-1].startswith("error: gait family 'family' was optimized for model 'rabbit'")
    assert not (tmp_path / "run").exists() and not (tmp_path / "study").exists()


def test_gait_optimize_for_another_model_needs_an_out(tmp_path):
    proc = _run(
        ["rabbit.gait", "optimize", "--gait", "low-torque", "--model", "rabbit-uniform"], tmp_path
    )
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "--model rabbit-uniform: give --out FILE.json or --out DIR" in proc.stderr


def test_a_scenario_names_the_controllers_model(tmp_path):
    path = tmp_path / "mine.toml"
    path.write_text('name = "mine"\nmodel = "rabbit-uniform"\n')
    sc = load_scenario(path)
    assert sc.model == "rabbit-uniform" and sc.plant.model == ""
    assert load_scenario("paper-step").model == "rabbit"
    path.write_text('name = "mine"\nmodel = "no-such-robot"\n')
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    assert "key 'model'" in str(info.value) and "unknown model 'no-such-robot'" in str(info.value)


def test_a_single_gait_optimized_for_a_model_runs_on_it_only(tmp_path, uniform_model, model):
    """A gait file with rabbit-uniform's record loads on rabbit-uniform, not on rabbit."""
    data = json.loads((MODELS_DIR.parent / "gaits" / "low-torque.json").read_text())
    data["model"] = model_record("rabbit-uniform")
    path = tmp_path / "uniform-gait.json"
    path.write_text(json.dumps(data))
    assert load_gait(str(path), model="rabbit-uniform").library is uniform_model.library
    with pytest.raises(GaitModelError):
        load_gait(str(path), model="rabbit")


UNIFORM_FAMILY = MODELS_DIR.parents[1] / "examples" / "own-robot" / "rabbit-uniform-family.json"


def test_rabbit_uniform_walks_paper_step_on_its_own_family(uniform_model):
    """The own-robot flow end to end on rabbit-uniform (equal links, other masses): its family
    (examples/own-robot, optimized by `rabbit.gait optimize --model rabbit-uniform`) gives the
    whole 0.4-1.8 m/s range, and paper-step walks all 110 steps: 1.0 m/s held, 1.8 and 1.2
    reached, 2.0 refused at the border. Before the filter acted right after an impact it
    fell in step 81 (the re-initialized u lifted the new stance foot within that tick)."""
    from rabbit.simulate import simulate

    summary = simulate(
        "paper-step", gait=str(UNIFORM_FAMILY), model="rabbit-uniform", progress=False,
        figures=False, animation=False,
    )  # fmt: skip
    assert not summary["fell"], summary.get("fall")
    reach = summary["reachable"]
    assert reach["speed_min"] == pytest.approx(0.4, abs=1e-6)
    assert reach["speed_max"] == pytest.approx(1.8, abs=1e-6)
    seg = summary["segments"]
    assert [s["demand"] for s in seg] == [1.0, 1.8, 1.2, 2.0]
    assert sum(s["steps"] for s in seg) == 110
    assert seg[0]["settled_speed"] == pytest.approx(1.0, rel=1e-3)
    assert seg[1]["settled_speed"] == pytest.approx(1.8, rel=0.02)
    assert seg[2]["settled_speed"] == pytest.approx(1.2, rel=0.01)
    assert seg[3]["settled_speed"] < 1.8 + 1e-3  # 2.0 is out of reach: held at the border
