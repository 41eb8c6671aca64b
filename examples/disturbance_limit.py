"""The largest joint disturbance the default gait walks through with strict contact.

    python examples/disturbance_limit.py [--scenario paper-disturbance] [--iterations 8]

Runs the scenario's disturbance profile (same joints, share of the step, first step and
number of steps) with `[plant] contact = "strict"` and bisects its amplitude between 0 and
the scenario's own: the largest amplitude whose run ends without a fall (a slip, or any
other cause) after the last disturbed step plus a few recovery steps. Prints one line per
run and the result.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

if __package__ in (None, ""):
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

from rabbit.scenario import load_scenario  # noqa: E402
from rabbit.simulate import simulate  # noqa: E402

RECOVERY_STEPS = 5


def survives(sc, amplitude: float) -> tuple[bool, str]:
    d = dataclasses.replace(sc.disturbance, amplitude=amplitude)
    steps = d.first_step + d.n_steps + RECOVERY_STEPS
    plant = dataclasses.replace(sc.plant, contact="strict")
    run = dataclasses.replace(sc, disturbance=d, plant=plant, steps=steps)
    summary = simulate(run, progress=False, figures=False)
    fall = summary["fall"]
    return fall is None, "walks" if fall is None else f"{fall['cause']} in step {fall['step']}"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenario", default="paper-disturbance")
    ap.add_argument("--iterations", type=int, default=8)
    args = ap.parse_args(argv)
    sc = load_scenario(args.scenario)
    if sc.disturbance is None or sc.disturbance.amplitude == 0:
        print(f"error: scenario {sc.name} has no disturbance", file=sys.stderr)
        return 2
    good, bad = 0.0, abs(sc.disturbance.amplitude)
    sign = 1.0 if sc.disturbance.amplitude > 0 else -1.0
    ok, what = survives(sc, sign * bad)
    print(f"amplitude {sign * bad:8.3f} N m: {what}")
    if ok:
        print(f"the scenario's own amplitude {sign * bad} N m walks with strict contact")
        return 0
    for _ in range(args.iterations):
        mid = 0.5 * (good + bad)
        ok, what = survives(sc, sign * mid)
        print(f"amplitude {sign * mid:8.3f} N m: {what}")
        good, bad = (mid, bad) if ok else (good, mid)
    print(
        f"largest amplitude without a fall or slip: {sign * good:.2f} N m "
        f"(fails at {sign * bad:.2f} N m; scenario {sc.name}, gait {sc.gait})"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
