"""The C core as a controller alone (rabbit_walk_control / rabbit_walk_touchdown) on a plant
the caller integrates: here a rigid plant in Python (RK4 at 0.2 ms on rabbit.Model, the
torque ramped over each 1 ms tick, touchdown located between substeps), the way an engine
such as MuJoCo is driven. It must walk like the C core's own closed loop."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import requires_gcc
from control_support import pace_walker

from rabbit.gait import load_gait
from rabbit.model import Model

pytestmark = requires_gcc
STEPS = 6
SUBSTEPS = 5


def _walker(family, v):
    return pace_walker(family, v)


def _python_plant_walk(walker, model, steps, dt=1e-3):
    x = walker.state()["x"][:10].copy()
    t = 0.0
    while len(walker.external_output().steps) < steps:
        out = walker.control(x)
        assert out is not None, walker.fall()
        u0, u1, tau = out
        h = dt / SUBSTEPS

        def f(s, xs, u0=u0, u1=u1, tau=tau):
            u = np.clip(u0 + (u1 - u0) * s / dt, -150.0, 150.0)
            return np.concatenate([xs[5:], model.forward_dynamics(xs[:5], xs[5:], u, tau)])

        for i in range(SUBSTEPS):
            s0 = i * h
            k1 = f(s0, x)
            k2 = f(s0 + h / 2, x + h / 2 * k1)
            k3 = f(s0 + h / 2, x + h / 2 * k2)
            k4 = f(s0 + h, x + h * k3)
            x_new = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            y0 = model.swing_foot(x[:5], x[5:])[0][1]
            p1 = model.swing_foot(x_new[:5], x_new[5:])[0]
            if y0 > 0 >= p1[1] and p1[0] > 0:  # touchdown: linear in the substep
                a = y0 / (y0 - p1[1])
                pre = x + a * (x_new - x)
                imp = model.impact_map(pre[:5], pre[5:])
                post = np.concatenate([imp.q_plus, imp.dq_plus])
                assert walker.touchdown(t + s0 + a * h, pre, post)
                x_new = post  # the rest of the substep is dropped (0.2 ms at most)
            x = x_new
        t += dt
    return walker.external_output()


@pytest.mark.parametrize("v", [1.0, 1.3])
def test_controller_alone_walks_like_the_core_loop(v):
    family = load_gait("family")
    internal = _walker(family, v).run(STEPS)
    external = _python_plant_walk(_walker(family, v), Model.load("rabbit"), STEPS)
    a, b = internal.steps["average_speed"], external.steps["average_speed"]
    assert len(b) == STEPS and np.all(np.isfinite(b))
    np.testing.assert_allclose(b, a, rtol=1e-2)
    # the high level ran on the measured state: the same knob trajectory to within 1e-2
    np.testing.assert_allclose(
        external.steps["v_recommended"], internal.steps["v_recommended"], rtol=1e-2
    )
    assert len(external.samples) > 500 and np.isfinite(external.samples["psi"]).all()
