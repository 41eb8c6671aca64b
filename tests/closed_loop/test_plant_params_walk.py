"""The closed loop on the parametric plant: a walker on set_plant_params walks like the plant
path of the equivalent generated model ([plant] model). The parametric functions themselves:
tests/unit/test_plant_params.py.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import requires_gcc
from control_support import paper_step_at

from rabbit_codegen.params import load_model, plant_param_vector

STEPS = 12


def _walk(tmp_path, name, v=1.2, model="", params=None, feedback="model", steps=STEPS):
    """paper-step at constant demand v: the per-step rows, through rabbit.simulate
    ([plant] model) or, with params, the study's closed loop on set_plant_params."""
    from rabbit.simulate import simulate
    from rabbit.study import mismatch

    sc = paper_step_at(v, steps, model, feedback)
    if params is not None:
        o = mismatch.run_with_plant_params(sc, steps, params)
        assert not o.fell, o.fall_detail
        return np.array(o.v_actual)
    out = tmp_path / name
    summary = simulate(sc, out=out, progress=False, figures=False, animation=False)
    assert not summary["fell"], summary.get("fall")
    return np.genfromtxt(out / "steps.csv", delimiter=",", names=True)["v_actual"]


@requires_gcc
def test_own_params_walk_like_the_plain_plant_path(tmp_path):
    """set_plant_params(the model's own params) == [plant] model = "rabbit" (the plain plant
    path of the C core), per-step speeds to 1e-9."""
    plain = _walk(tmp_path, "plain", model="rabbit")
    par = _walk(tmp_path, "par", params=plant_param_vector(load_model("rabbit")))
    assert len(par) == len(plain) == STEPS
    np.testing.assert_allclose(par, plain, rtol=1e-9, atol=0)


@requires_gcc
@pytest.mark.parametrize("feedback", ["model", "measured"])
def test_heavier_torso_through_params_is_the_heavy_torso_model(tmp_path, feedback):
    """+20 % torso mass through params == the committed rabbit-heavy-torso model file."""
    heavy = load_model("rabbit-heavy-torso")
    params = plant_param_vector(load_model("rabbit"))
    params[1] *= 1.2
    assert params == pytest.approx(plant_param_vector(heavy), rel=1e-15)
    ref = _walk(tmp_path, "heavy", model="rabbit-heavy-torso", feedback=feedback)
    par = _walk(tmp_path, "par", params=params, feedback=feedback)
    np.testing.assert_allclose(par, ref, rtol=1e-9, atol=0)
    assert abs(ref[-1] / 1.2 - 1) > 1e-3  # the mismatch shows (it is not the own model)


@requires_gcc
def test_set_plant_params_refuses_a_wrong_vector():
    from rabbit.study import closed_loop, mismatch
    from rabbit.walk import WalkError

    w = closed_loop.walker(mismatch.scenario(mismatch.MismatchParams(), "model"))
    with pytest.raises(WalkError, match="12 finite"):
        w.set_plant_params([1.0] * 11)
    with pytest.raises(WalkError, match="12 finite"):
        w.set_plant_params([float("nan")] * 12)
