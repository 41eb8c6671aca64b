"""Figures of a closed-loop walking run (paper figs. 3-8), drawn from its result files.

The simulation CLI (`python -m rabbit.simulate --out DIR`) writes steps.csv,
trajectory.npz and summary.json into DIR (formats: `rabbit.results`, docs/results.md).
`plot_all(DIR)` reads and checks them (a missing or malformed file raises
`ResultFileError` naming the file and the problem) and writes every figure of `FIGURES`
as a PNG, then snapshots.png; `animate(DIR)` writes animation.gif.

One module per figure, each ``plot_*`` function taking the loaded `Run` and returning a
matplotlib `Figure` (Agg canvas, no pyplot state): `phase` (phase portraits), `speed`,
`characterization`, `torques`, `critic`, and `animation` (GIF and snapshots). The run
analysis they share is `analysis`, the drawing helpers `style`, the robot's points from
the generated kinematics `pose`.

A steps.csv with a header and no rows (a fall in the first step) is valid: the figures
that need steps are drawn empty.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from pathlib import Path

from matplotlib.figure import Figure

from ..results import ResultFileError, Run, load_run
from .animation import ANIMATION_FILE, SNAPSHOTS_FILE, animate, plot_snapshots, snapshots
from .characterization import plot_characterization
from .critic import plot_critic
from .phase import plot_phase_portraits
from .speed import plot_speed
from .style import save_figure
from .torques import plot_torques

log = logging.getLogger("rabbit")

FIGURES: dict[str, Callable[[Run], Figure]] = {
    "phase_portraits.png": plot_phase_portraits,
    "speed.png": plot_speed,
    "characterization.png": plot_characterization,
    "torques.png": plot_torques,
    "critic.png": plot_critic,
}
"""File name -> the function drawing it, in the order `plot_all` writes them."""


def plot_all(out_dir: Path) -> list[Path]:
    """Read a run's result files in out_dir and write every figure there as PNG.

    Returns the paths: `FIGURES` in order, then snapshots.png.
    """
    out_dir = Path(out_dir)
    run = load_run(out_dir)
    paths = [save_figure(make(run), out_dir / name) for name, make in FIGURES.items()]
    paths.append(save_figure(plot_snapshots(run), out_dir / SNAPSHOTS_FILE))
    log.debug("figures of %s: %s", out_dir, ", ".join(p.name for p in paths))
    return paths


__all__ = [
    "ANIMATION_FILE",
    "FIGURES",
    "SNAPSHOTS_FILE",
    "ResultFileError",
    "Run",
    "animate",
    "load_run",
    "plot_all",
    "plot_characterization",
    "plot_critic",
    "plot_phase_portraits",
    "plot_snapshots",
    "plot_speed",
    "plot_torques",
    "save_figure",
    "snapshots",
]
