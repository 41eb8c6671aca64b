"""Model mismatch ([plant] model) and measured-speed feedback ([high_level] feedback).

The plant path of the C core (its own RK4 over the plant's forward dynamics and the
controller's du/dt) is checked against the fused generated step on the same model, then
used with a 20 % heavier torso: the paper's law (feedback = "model") walks off the demand,
the measured feedback brings the walked speed back.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from conftest import requires_gcc
from control_support import paper_step_at

from rabbit.scenario import ScenarioError, load_scenario
from rabbit.simulate import simulate

pytestmark = requires_gcc
STEPS = 80


def _run(tmp_path, name, v=1.0, model="", feedback="model", steps=STEPS):
    sc = paper_step_at(v, steps, model, feedback)
    out = tmp_path / name
    summary = simulate(sc, out=out, progress=False, figures=False, animation=False)
    assert not summary["fell"], summary.get("fall")
    rows = np.genfromtxt(out / "steps.csv", delimiter=",", names=True)
    return summary, rows


def test_plant_path_on_the_same_model_is_the_fused_step(tmp_path):
    """model = "rabbit" walks the plant path (RK4 over forward dynamics + du/dt in C) on
    the controller's own model: the same walk as the generated closed-loop step, to the
    rounding of a different evaluation order."""
    _, fused = _run(tmp_path, "fused", v=1.2, steps=12)
    _, plant = _run(tmp_path, "plant", v=1.2, model="rabbit", steps=12)
    np.testing.assert_allclose(plant["v_actual"], fused["v_actual"], rtol=1e-9, atol=0)
    np.testing.assert_allclose(plant["t_impact"], fused["t_impact"], rtol=1e-10, atol=0)


@pytest.fixture(scope="module")
def heavy(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("mismatch")
    return {
        (fb, v): _run(tmp, f"{fb}-{v}", v=v, model="rabbit-heavy-torso", feedback=fb)[1]
        for fb in ("model", "measured")
        for v in (1.0, 1.2)
    }


@pytest.mark.parametrize("v", [1.0, 1.2])
def test_model_feedback_walks_off_the_demand_on_a_heavier_robot(heavy, v):
    rows = heavy[("model", v)]
    err = rows["v_actual"][-5:].mean() / v - 1
    assert err > 0.05  # the heavier torso walks faster on the same gait
    np.testing.assert_allclose(rows["v_recommended"][-5:], v, rtol=5e-3)  # F is on target


@pytest.mark.parametrize("v", [1.0, 1.2])
def test_measured_feedback_holds_the_demand_on_a_heavier_robot(heavy, v):
    rows = heavy[("measured", v)]
    err = abs(rows["v_actual"][-5:].mean() / v - 1)
    assert err <= 0.01, err
    # the bias estimate is what moved F below the demand: F - v_actual ~ the mismatch
    assert rows["v_recommended"][-1] < 0.95 * v


def test_unknown_plant_model_is_refused(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('name = "x"\nsteps = 3\n[plant]\nmodel = "no-such-robot"\n')
    with pytest.raises(ScenarioError, match="plant.model"):
        load_scenario(bad)
    bad.write_text('name = "x"\nsteps = 3\n[high_level]\nfeedback = "psychic"\n')
    with pytest.raises(ScenarioError, match="high_level.feedback"):
        load_scenario(bad)


def _drop(tmp_path, name, lag, plant=None, steps=66):
    """paper-step to step `steps` (1.0, 1.8 after step 15, 1.2 after step 50), measured."""
    sc = load_scenario("paper-step")
    sc = dataclasses.replace(
        sc,
        steps=steps,
        high_level=dataclasses.replace(sc.high_level, feedback="measured", feedback_lag=lag),
    )
    out = tmp_path / name
    summary = simulate(sc, out=out, plant=plant, progress=False, figures=False, animation=False)
    assert not summary["fell"], summary.get("fall")
    return np.genfromtxt(out / "steps.csv", delimiter=",", names=True)


def _settled_from(rows, v, first, tol=0.02):
    """The first step from which every later step is within tol of v."""
    ok = np.abs(rows["v_actual"] / v - 1) <= tol
    for k in range(first, len(ok)):
        if ok[k:].all():
            return k
    return None


def test_lag_correction_speeds_up_the_1_8_to_1_2_drop(tmp_path):
    """The zero dynamics carry the walked speed to the orbit by lam ~ 0.7 per step; the
    lag correction (feedback_lag 0.5) makes the step-to-step error contract by about
    lam / 2, so the drop settles within 2 % in fewer steps than with the bias alone."""
    plain = _settled_from(_drop(tmp_path, "plain", 0.0), 1.2, 50)
    led = _settled_from(_drop(tmp_path, "led", 0.5), 1.2, 50)
    assert led is not None and plain is not None
    assert led < plain, (led, plain)
    assert led <= 60, led  # steps 60-65 within 2 % of 1.2 m/s
