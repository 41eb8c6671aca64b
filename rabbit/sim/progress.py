"""What a run tells its user while it walks: the progress line and the warning when a demand
lies outside the reachable range (once per demand segment)."""

from __future__ import annotations

import sys

import numpy as np

from ..scenario import Scenario


def progress_line(i: int, n: int, v: float, v_des: float, tty: bool, width: int = 30) -> str | None:
    """The progress line after step i (a redrawn bar on a terminal, every 10 steps otherwise)."""
    text = f"step {i:4d}/{n}  v = {v:6.3f} m/s  demand = {v_des:6.3f} m/s"
    if tty:
        done = int(width * i / max(n, 1))
        return f"\r[{'#' * done}{'.' * (width - done)}] {text}"
    return f"rabbit: {text}\n" if i % 10 == 0 or i == n else None


class RunWatch:
    """Per closed step (the C core returns after each): the progress line and the warning
    when a demand is outside the reachable range (once per demand segment)."""

    def __init__(self, sc: Scenario, reachable: dict, n_steps: int, progress, tty, warn):
        self.sc, self.reachable, self.n_steps = sc, reachable, n_steps
        self.progress, self.tty, self.warn = progress, tty, warn
        self.seen = 0
        self.warned: set = set()

    def __call__(self, steps: np.ndarray) -> None:
        for r in steps[self.seen :]:
            if r["out_of_range"] == 1.0:
                self._saturation(int(r["index"]), float(r["v_desired"]))
        self.seen = len(steps)
        if self.progress:
            i = len(steps)
            demand = self.sc.demand.of_step(i)
            line = progress_line(
                i, self.n_steps, float(steps[-1]["average_speed"]), demand, self.tty
            )
            if line:
                print(line, end="", file=sys.stderr, flush=True)

    def _saturation(self, step: int, v_des: float) -> None:
        r = self.reachable
        top = v_des > r["speed_max"]
        key = round(v_des, 3) if self.sc.demand.kind == "steps" else top
        if key in self.warned:
            return
        self.warned.add(key)
        border = r["speed_max"] if top else r["speed_min"]
        self.warn(
            f"\nstep {step}: demand {v_des:.3f} m/s is outside the valid region reachable "
            f"with {'+'.join(self.sc.knobs)} ({r['speed_min']:.3f}-{r['speed_max']:.3f} m/s): "
            f"saturated at the {'top' if top else 'bottom'} border, F = {border:.4f} m/s"
        )
