"""A first tour of rabbit from Python: the model, a gait family, a closed-loop run, its results.

    python examples/python/quickstart.py [OUT_DIR]

Everything numeric runs in the generated C (compiled once into the cache on first use).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

import rabbit
from rabbit import results
from rabbit.simulate import simulate


def main(out: Path) -> None:
    # 1. The model: absolute link angles q (stance tibia, stance femur, torso, swing femur,
    #    swing tibia), measured clockwise from the backward horizontal; stance foot at 0.
    model = rabbit.Model.load("rabbit")
    q = np.array([1.85, 1.95, 1.65, 1.25, 1.05])
    dq = np.array([0.8, 0.4, 0.1, -0.9, -1.2])
    print("mass matrix diagonal:", np.round(np.diag(model.mass_matrix(q)), 4))
    print("ddq with zero torque:", np.round(model.forward_dynamics(q, dq), 3))

    # 2. The gait family: the pace knob is the speed of the periodic orbit in m/s.
    family = rabbit.load_gait("family")
    lo, hi = family.pace_range
    point = family.point([1.2, 0.0, 0.0])
    print(f"family: paces {lo:.2f}-{hi:.2f} m/s; at pace 1.2: F = {point.speed:.6f} m/s")
    gait = family.gait([1.2, 0.0, 0.0])
    hzd = gait.hzd()
    print(f"  step time {hzd['step_time']:.3f} s, delta^2 {hzd['delta2']:.3f}")
    print(f"  {gait.margins().explain()}")

    # 3. A closed-loop run: the paper's step demand, 20 steps, in the C core.
    summary = simulate("paper-step", steps=20, out=out, progress=False, animation=False)
    print(
        f"run: {summary['steps_completed']} steps, real-time factor "
        f"{summary['real_time_factor']:.0f}, fell: {summary['fell']}"
    )

    # 4. The results, read back as numpy arrays (or pandas DataFrames with pandas=True).
    run = results.load(out)
    v = run.steps["v_actual"]
    print(f"walked speed: first step {v[0]:.4f} m/s, last step {v[-1]:.4f} m/s")
    print(f"figures: {sorted(p.name for p in out.glob('*.png'))}")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else Path("out/quickstart"))
