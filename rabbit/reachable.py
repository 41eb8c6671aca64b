"""The speed range a knob map reaches inside its valid region, from its start knobs.

The closed loop (the C core, rabbit.walk) clamps the demand to this range; it is computed
once per run, here, with the generated validity verdict of each gait.
"""

from __future__ import annotations

import numpy as np

from .gait.atlas import sweep
from .knobs import KnobMap
from .scenario import HighLevel


def _march(ok, start: float, step: float, limit: int = 2000) -> float:
    """The last value from `start` in increments of `step` where ok() holds, then the border
    bisected to 2^-20 of the increment."""
    good = start
    for _ in range(limit):
        if not ok(good + step):
            break
        good += step
    bad = good + step
    for _ in range(20):
        mid = 0.5 * (good + bad)
        good, bad = (mid, bad) if ok(mid) else (good, mid)
    return float(good)


def reachable_range(knobs: KnobMap, active: tuple[str, ...], params: HighLevel, n: int = 25):
    """Speed range of the valid region (inside the knob domain) around the start.

    A family with the pace knob: march along the pace (offsets at their start, zero) from
    the start to the first invalid gait both ways, then bisect the border; other active
    knobs can add a little at the ends (`basis` says so). A family without the pace knob:
    the same along its torso offset (or its step offset alone). Torso alone on one gait: the
    same along the torso angle. Two knobs on one gait: the connected valid region of an
    atlas sweep over the knob domain.
    """
    k0 = knobs.start()

    def along(index: int, step: float) -> dict:
        def ok(v: float) -> bool:
            k = k0.copy()
            k[index] = v
            return knobs.valid(k)

        ends = [_march(ok, float(k0[index]), sign * step) for sign in (-1, 1)]
        speeds = []
        for v in ends:
            k = k0.copy()
            k[index] = v
            speeds.append(knobs.evaluate(k).speed)
        name = knobs.names[index]
        return {
            "knobs": list(active),
            "basis": name,
            "speed_min": min(speeds),
            "speed_max": max(speeds),
            f"{name}_min": min(ends),
            f"{name}_max": max(ends),
        }

    names = knobs.names
    if "pace" in active:
        return along(names.index("pace"), 0.01)
    if tuple(active) == ("torso",) or (not hasattr(knobs, "gait") and "torso" in active):
        return along(names.index("torso"), 0.01)
    if not hasattr(knobs, "gait"):  # a family's step offset alone
        return along(names.index("step_length"), 0.002)
    gait = knobs.gait
    bc = k0
    torso = np.linspace(*knobs.torso_bounds, 2 * n + 1) if "torso" in active else bc[:1]
    steps = np.linspace(*knobs.step_bounds, 2 * n + 1)
    at = sweep(gait, np.union1d(torso, bc[:1]), np.union1d(steps, bc[1:2]))
    region = at.connected_valid()
    return {
        "knobs": list(active),
        "basis": "atlas",
        "speed_min": float(at.speed[region].min()),
        "speed_max": float(at.speed[region].max()),
        "cells": int(region.sum()),
    }
