"""The MuJoCo plant's C loop (rabbit/mujoco/c/rabbit_mj_loop.c, rabbit.mujoco.cloop) against
the Python loop, its reference (rabbit.mujoco.plant):

* the same samples, steps, per-step contact statistics, events and fall, bit for bit: on
  walking steps, on a joint-torque pulse, and on a foot that slips on MuJoCo's floor (each
  contact mode);
* without the C loop (no compiler, no headers) the Python loop runs and the notes say why;
  loop="c" then refuses;
* the driver's source keeps the core's rules (units <= 500 lines, functions <= 60) and
  compiles without a warning under -Wall -Wextra.
"""

from __future__ import annotations

import dataclasses
import subprocess
from pathlib import Path

import numpy as np
import pytest
from conftest import requires_gcc
from control_support import pace_walker

mujoco = pytest.importorskip("mujoco")

from rabbit.gait import load_gait  # noqa: E402
from rabbit.mujoco import native  # noqa: E402
from rabbit.mujoco.limits import MAX_UNLOADED  # noqa: E402
from rabbit.mujoco.plant import run_mujoco  # noqa: E402
from rabbit.mujoco.plant_output import mujoco_notes  # noqa: E402
from rabbit.scenario import load_scenario  # noqa: E402
from rabbit.study import closed_loop  # noqa: E402
from rabbit.study.push import PushParams, scenario  # noqa: E402

pytestmark = requires_gcc
SOURCE = Path(native.__file__).resolve().parent / "c"


@pytest.fixture(scope="module")
def family():
    return load_gait("family")


def _walker(family, v=1.0):
    return pace_walker(family, v)


def _both(make_walker, params, steps, **kw):
    py = run_mujoco(make_walker(), params, steps, loop="python", **kw)
    c = run_mujoco(make_walker(), params, steps, loop="c", **kw)
    assert (py.loop, c.loop) == ("python", "c")
    return py, c


def _same(py, c):
    assert py.steps.tobytes() == c.steps.tobytes()
    assert py.samples.tobytes() == c.samples.tobytes()
    assert py.contact == c.contact
    assert py.events == c.events
    assert py.fall == c.fall
    assert py.mujoco_steps == c.mujoco_steps
    assert py.simulated_time == c.simulated_time
    assert py.settings == c.settings


def test_c_loop_walks_the_python_loops_steps_bit_for_bit(family):
    py, c = _both(lambda: _walker(family), family.library.params, 3)
    assert py.fall is None and len(py.steps) == 3 and len(py.samples) > 1000
    _same(py, c)
    np.testing.assert_allclose(c.steps["average_speed"], 1.0, rtol=1e-2)


def test_c_loop_carries_a_pulse_bit_for_bit(family):
    """A 20 N m pulse in step 1 (the push study's scenario): it reaches MuJoCo alike."""
    p = PushParams(first_step=1, steps=4, tail=1)
    sc = scenario(p, 20.0, 0.3)
    py, c = _both(lambda: closed_loop.walker(sc), family.library.params, p.steps)
    _same(py, c)
    assert len(py.steps) >= 2 and py.steps["disturbed"][1] == 1.0
    assert np.abs(py.samples["tau"]).max() == 20.0


def test_a_hop_is_not_a_fall_and_both_loops_count_it(family):
    """paper-disturbance's +100 N m pulses in steps 1 and 2 (its observer_gain 300): at each
    pulse's end the stance foot carries no load for a few ticks and lands again. With
    contact "slip" that is a hop, not a fall (at most MAX_UNLOADED in a row); both loops
    count the ticks alike, bit for bit."""
    base = load_scenario("paper-disturbance")
    sc = dataclasses.replace(
        base, steps=4, disturbance=dataclasses.replace(base.disturbance, first_step=1, n_steps=2)
    )
    py, c = _both(lambda: closed_loop.walker(sc), family.library.params, sc.steps, contact="slip")
    _same(py, c)
    assert c.fall is None and len(c.steps) == sc.steps
    hops = [r for r in c.contact if r["unloaded_ticks"] > 0]
    assert hops and {r["step"] for r in hops} <= {1, 2, 3}
    assert all(0.0 < r["longest_unloaded"] <= MAX_UNLOADED for r in hops)
    assert any("carried no load" in n for n in mujoco_notes(c))


def test_c_loop_diverges_like_the_python_loop(family, capfd):
    """A 1e12 N m pulse: MuJoCo warns (huge QACC) and resets its state; both loops stop with
    the fall "diverged" at the same step, and MuJoCo's warning goes to the events (the
    run's notes), not to the console."""
    p = PushParams(first_step=1, steps=4, tail=1)
    sc = scenario(p, 1e12, 0.3)
    py, c = _both(lambda: closed_loop.walker(sc), family.library.params, p.steps)
    _same(py, c)
    assert c.fall is not None and c.fall.cause == "diverged" and c.fall.step == 1
    warned = [e for e in c.events if e["kind"] == "mujoco_warning"]
    assert warned and "Nan, Inf or huge value in QACC" in warned[0]["detail"]
    assert "WARNING" not in capfd.readouterr().err


@pytest.mark.parametrize("contact", ["strict", "report", "slip"])
def test_c_loop_slips_like_the_python_loop(family, contact):
    """MuJoCo's floor at mu = 0.3 under a gait that needs 0.34: the foot slides on it (the
    controller judges with its own mu = 0.7)."""
    py, c = _both(lambda: _walker(family), family.library.params, 2, friction=0.3, contact=contact)
    _same(py, c)
    assert py.fall is not None
    if contact == "strict":
        assert py.fall.cause == "slip"
    else:
        assert sum(e["kind"] == "slip" for e in py.events) > 1


def test_without_the_c_loop_the_python_loop_runs_and_says_why(family, monkeypatch):
    monkeypatch.setattr(native, "c_loop", lambda: (None, "no C compiler (test)"))
    out = run_mujoco(_walker(family), family.library.params, 1)
    assert out.loop == "python" and "no C compiler (test)" in out.loop_note
    assert any("the C loop is not available (no C compiler (test))" in n for n in mujoco_notes(out))
    with pytest.raises(RuntimeError, match="C loop is not available"):
        run_mujoco(_walker(family), family.library.params, 1, loop="c")


def test_driver_source_is_small_and_builds_without_warnings(tmp_path):
    from c_source_support import functions as _functions

    for path in sorted(SOURCE.glob("rabbit_mj_*.[ch]")):
        text = path.read_text()
        assert text.count("\n") <= 500, path.name
        long = [(head, n) for head, n in _functions(text) if n > 60]
        assert not long, (path.name, long)
    include, lib = native.mujoco_files()
    from rabbit import _paths

    proc = subprocess.run(
        ["gcc", "-std=c99", "-O2", "-fPIC", "-shared", "-Wall", "-Wextra", "-Werror",
         f"-I{_paths.core_dir()}", f"-I{_paths.generated_dir()}", f"-I{include}",
         str(SOURCE / "rabbit_mj_loop.c"), str(lib), "-lm", "-o", str(tmp_path / "l.so")],
        capture_output=True, text=True,
    )  # fmt: skip
    assert proc.returncode == 0, proc.stderr


def test_mujoco_warnings_raised_in_c_reach_the_notes():
    """The C loop calls mj_step with the GIL released; MuJoCo's warnings then still reach the
    handler the run installs (rabbit.mujoco.health), as in the Python loop."""
    import ctypes

    from rabbit.mujoco.health import CapturedWarnings

    _, lib = native.mujoco_files()
    mj = ctypes.CDLL(str(lib))  # the same libmujoco the driver links (already loaded)
    captured = CapturedWarnings(mujoco)
    try:
        mj.mju_warning(b"a warning from C. Time = 1.0")
        mj.mju_warning(b"a warning from C. Time = 2.0")
    finally:
        captured.restore()
    assert captured.seen == {"a warning from C.": 2}


def test_the_environment_can_ask_for_the_python_loop(family, monkeypatch):
    monkeypatch.setenv("RABBIT_MUJOCO_LOOP", "python")
    out = run_mujoco(_walker(family), family.library.params, 1)
    assert out.loop == "python" and "RABBIT_MUJOCO_LOOP=python" in out.loop_note
