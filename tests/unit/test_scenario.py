"""Scenario files: the built-ins load, bad files are refused with the file, key and problem."""

from __future__ import annotations

import math
import re

import pytest

from rabbit.scenario import SCENARIOS_DIR, ScenarioError, load_scenario

BUILTIN = ("paper-step", "paper-sine", "paper-disturbance")


@pytest.mark.parametrize("name", BUILTIN)
def test_builtin_scenarios_load(name):
    sc = load_scenario(name)
    assert sc.name == name
    assert sc.steps >= 30


def test_paper_step_demand_follows_spec():
    d = load_scenario("paper-step").demand
    assert [d.of_step(i) for i in (0, 14, 15, 49, 50, 79, 80, 109)] == [
        1.0,
        1.0,
        1.8,
        1.8,
        1.2,
        1.2,
        2.0,
        2.0,
    ]


def test_sine_demand_range():
    d = load_scenario("paper-sine").demand
    values = [d.value(s / 10) for s in range(0, 300)]
    assert min(values) == pytest.approx(0.8, abs=1e-3)
    assert max(values) == pytest.approx(1.6, abs=1e-3)


BASE = (SCENARIOS_DIR / "paper-disturbance.toml").read_text()

BAD = {
    "unknown top key": ("speed_limit = 3\n" + BASE, r"'speed_limit'.*unknown"),
    "unknown table key": (
        BASE.replace("share = 0.2", "share = 0.2\nduty = 1"),
        r"'disturbance\.duty'.*unknown",
    ),
    "negative steps": (BASE.replace("steps = 90", "steps = -4"), r"'steps'.*>= 1"),
    "speed nan": (BASE.replace("mean = 1.0", "mean = nan"), r"'demand\.mean'.*finite"),
    "speed string": (BASE.replace("mean = 1.0", 'mean = "fast"'), r"'demand\.mean'.*number"),
    "bad knob": (BASE.replace('knobs = ["pace", "torso"]', 'knobs = ["hip"]'), r"'knobs'"),
    "share > 1": (BASE.replace("share = 0.2", "share = 1.5"), r"'disturbance\.share'"),
    "bad kind": (BASE.replace('kind = "sine"', 'kind = "square"'), r"'demand\.kind'"),
    "speed below zero": (
        BASE.replace("amplitude = 0.3", "amplitude = 1.3"),
        r"'demand\.amplitude'.*> 0",
    ),
    "joints wrong length": (
        BASE.replace("joints = [1.0, 1.0, 1.0, 1.0]", "joints = [1.0]"),
        r"'disturbance\.joints'.*4 numbers",
    ),
    "not toml": ("name = \n", r"not valid TOML"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_scenario_is_refused(case, tmp_path):
    text, pattern = BAD[case]
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(path)
    msg = str(info.value)
    assert str(path) in msg
    assert re.search(pattern, msg), msg


def test_unknown_scenario_name_lists_builtins():
    with pytest.raises(ScenarioError, match="paper-step"):
        load_scenario("paper-walk")


def test_missing_file():
    with pytest.raises(ScenarioError, match="no such file"):
        load_scenario("/nonexistent/x.toml")


def test_disturbance_window():
    """The pulses' window as read (the C scenario driver applies it: tests/cli/test_simulate.py
    checks the disturbed steps of a run)."""
    d = load_scenario("paper-disturbance").disturbance
    assert (d.first_step, d.n_steps, d.share, d.phase) == (30, 20, 0.2, 0.0)
    assert math.isclose(d.amplitude, 100.0)
