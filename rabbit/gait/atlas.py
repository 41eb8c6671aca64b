"""Gait atlas: F(beta(beta_c)) and the validity verdict over a grid of beta_c.

beta_c = (torso angle at impact, step length) through the characterization map around a
nominal gait. The reachable speed range is read off the valid region connected to the
nominal: along the torso axis alone (step frozen) and over both knobs.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rabbit_codegen.constants import REASONS

from .single import Gait, Limits

REASON_NAMES = [name for name, _ in REASONS]


@dataclass
class Atlas:
    """Grid results; arrays are indexed [i_torso, i_step]."""

    gait: str
    nominal: np.ndarray  # beta_c of the nominal gait
    torso: np.ndarray  # [rad]
    step: np.ndarray  # [m]
    speed: np.ndarray  # [m/s]
    valid: np.ndarray  # bool
    reason: np.ndarray  # index into REASON_NAMES of the first failure, -1 if valid
    peak_torque: np.ndarray  # [N m]

    def nominal_index(self) -> tuple[int, int]:
        return (
            int(np.argmin(abs(self.torso - self.nominal[0]))),
            int(np.argmin(abs(self.step - self.nominal[1]))),
        )

    def connected_valid(self) -> np.ndarray:
        """Valid cells connected (4-neighbourhood) to the nominal cell."""
        from scipy.ndimage import label

        labels, _ = label(self.valid)
        i, j = self.nominal_index()
        if not self.valid[i, j]:
            return np.zeros_like(self.valid)
        return labels == labels[i, j]

    def torso_only(self) -> dict:
        """Reachable speeds moving the torso angle alone (step at the nominal value)."""
        i0, j = self.nominal_index()
        ok = self.valid[:, j]
        lo = hi = i0
        while lo > 0 and ok[lo - 1]:
            lo -= 1
        while hi < len(ok) - 1 and ok[hi + 1]:
            hi += 1
        v = self.speed[lo : hi + 1, j]
        return {
            "speed_min": float(v.min()),
            "speed_max": float(v.max()),
            "torso_min": float(self.torso[lo]),
            "torso_max": float(self.torso[hi]),
            "border_low": self._border(lo - 1, j),
            "border_high": self._border(hi + 1, j),
        }

    def both(self) -> dict:
        region = self.connected_valid()
        v = self.speed[region]
        return {
            "speed_min": float(v.min()),
            "speed_max": float(v.max()),
            "cells": int(region.sum()),
        }

    def _border(self, i: int, j: int) -> str:
        if i < 0 or i >= len(self.torso):
            return "edge of the grid"
        r = int(self.reason[i, j])
        return REASON_NAMES[r] if r >= 0 else "valid"


def sweep(
    gait: Gait, torso: np.ndarray, step: np.ndarray, limits: Limits | None = None, progress=None
) -> Atlas:
    """Evaluate speed and margins of the characterized gait at every (torso, step) pair."""
    limits = limits or Limits()
    nominal = gait.nominal_characterization()
    speed = np.full((len(torso), len(step)), np.nan)
    valid = np.zeros_like(speed, dtype=bool)
    reason = -np.ones_like(speed, dtype=int)
    peak = np.full_like(speed, np.nan)
    for i, t in enumerate(torso):
        for j, s in enumerate(step):
            g = gait.from_characterization([t, s])
            m = g.margins(limits)
            speed[i, j] = g.hzd()["speed"]
            valid[i, j] = m.valid
            peak[i, j] = m.values["peak_torque"]
            if m.reasons:
                reason[i, j] = REASON_NAMES.index(m.reasons[0])
        if progress:
            progress(i + 1, len(torso))
    return Atlas(
        gait.name, nominal, np.asarray(torso), np.asarray(step), speed, valid, reason, peak
    )


def default_grid(gait: Gait, n: int) -> tuple[np.ndarray, np.ndarray]:
    """n x n grid (n odd) with the nominal beta_c exactly on a node."""
    nominal = gait.nominal_characterization()
    half = n // 2
    torso = nominal[0] + np.linspace(-0.6, 0.6, 2 * half + 1)
    step = nominal[1] + np.linspace(-0.3, 0.3, 2 * half + 1)
    return torso, step[step > 0.15]


def write_csv(atlas: Atlas, path: Path) -> None:
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["torso", "step_length", "speed", "valid", "reason", "peak_torque"])
        for i, t in enumerate(atlas.torso):
            for j, s in enumerate(atlas.step):
                r = int(atlas.reason[i, j])
                w.writerow(
                    [
                        f"{t:.6f}",
                        f"{s:.6f}",
                        f"{atlas.speed[i, j]:.8g}",
                        int(atlas.valid[i, j]),
                        REASON_NAMES[r] if r >= 0 else "",
                        f"{atlas.peak_torque[i, j]:.6g}",
                    ]
                )


def plot(atlas: Atlas, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    fig, ax = plt.subplots(figsize=(8, 6), constrained_layout=True)
    T, S = np.meshgrid(atlas.torso, atlas.step, indexing="ij")
    region = atlas.connected_valid()
    speed = np.where(atlas.valid, atlas.speed, np.nan)
    cf = ax.contourf(S, T, speed, levels=20, cmap="viridis")
    cs = ax.contour(S, T, speed, levels=np.arange(0.2, 3.0, 0.1), colors="k", linewidths=0.5)
    ax.clabel(cs, fmt="%.1f", fontsize=7)
    fig.colorbar(cf, ax=ax, label="F(β) [m/s] (valid region)")
    used = sorted({int(r) for r in atlas.reason.ravel() if r >= 0})
    colors = plt.cm.Set2(np.linspace(0, 1, max(len(used), 1)))
    shade = np.full(atlas.reason.shape, np.nan)
    for k, r in enumerate(used):
        shade[atlas.reason == r] = k
    if used:
        ax.pcolormesh(
            S,
            T,
            shade,
            cmap=ListedColormap(colors),
            vmin=-0.5,
            vmax=len(used) - 0.5,
            alpha=0.55,
            shading="nearest",
        )
    ax.contour(S, T, region.astype(float), levels=[0.5], colors="red", linewidths=1.5)
    ax.plot(atlas.nominal[1], atlas.nominal[0], "r*", ms=14, label="nominal gait")
    ax.axvline(atlas.nominal[1], color="k", ls="--", lw=1, label="torso angle alone")
    handles = [Patch(color=c, alpha=0.55, label=REASON_NAMES[r]) for c, r in zip(colors, used)]
    handles += ax.get_legend_handles_labels()[0]
    ax.legend(handles=handles, loc="upper left", fontsize=8, framealpha=0.9)
    t_only, both = atlas.torso_only(), atlas.both()
    ax.set_title(
        f"Gait atlas around '{atlas.gait}': torso alone {t_only['speed_min']:.2f}–"
        f"{t_only['speed_max']:.2f} m/s, both knobs {both['speed_min']:.2f}–"
        f"{both['speed_max']:.2f} m/s",
        fontsize=10,
    )
    ax.set_xlabel("step length [m]")
    ax.set_ylabel("torso angle at impact [rad]")
    fig.savefig(path, dpi=130)
    plt.close(fig)


ATLAS_MEASURES = (
    "valid cells of this grid connected to the nominal gait; rabbit.simulate reports the "
    "range its knobs reach from the start gait (a family's pace, or the scenario's "
    "torso_bounds/step_bounds), which can differ: see docs/results.md"
)


def run_atlas(gait: Gait, out: Path, n: int = 41) -> Atlas:
    """Sweep, write atlas.csv, atlas.png and atlas.json (reachable ranges) into out.

    The three files are written beside `out` first and moved in only when all are complete,
    and `out` is created only then: a failed or interrupted atlas leaves no empty folder
    and no half-written file (other files in `out` are kept)."""
    from ..results import discard, stage, write_json

    torso, step = default_grid(gait, n)
    atlas = sweep(
        gait,
        torso,
        step,
        progress=lambda i, k: print(f"\ratlas: {i}/{k} torso rows", end="", flush=True),
    )
    print()
    summary = {
        "gait": gait.name,
        "nominal_beta_c": atlas.nominal.tolist(),
        "torso_only": atlas.torso_only(),
        "both": atlas.both(),
        "measures": ATLAS_MEASURES,
        "grid": {
            "torso": [float(torso[0]), float(torso[-1]), n],
            "step_length": [float(step[0]), float(step[-1]), n],
        },
    }
    tmp = stage(out)
    try:
        write_csv(atlas, tmp / "atlas.csv")
        plot(atlas, tmp / "atlas.png")
        write_json(summary, tmp / "atlas.json")
        out.mkdir(parents=True, exist_ok=True)
        for name in ATLAS_FILES:
            os.replace(tmp / name, out / name)
    finally:
        discard(tmp)
    t, b = summary["torso_only"], summary["both"]
    print(
        f"torso angle alone: {t['speed_min']:.3f}–{t['speed_max']:.3f} m/s "
        f"(torso {t['torso_min']:.3f}–{t['torso_max']:.3f} rad; borders: "
        f"{t['border_low']} / {t['border_high']})"
    )
    print(f"both knobs:        {b['speed_min']:.3f}–{b['speed_max']:.3f} m/s")
    print(f"({ATLAS_MEASURES})")
    print(f"wrote {out / 'atlas.csv'}, {out / 'atlas.png'}, {out / 'atlas.json'}")
    return atlas


ATLAS_FILES = ("atlas.csv", "atlas.png", "atlas.json")
