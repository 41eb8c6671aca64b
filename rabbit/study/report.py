"""A study's files and console output: trials.csv, summary.json (strict JSON), the figures
survival.png and speed_error.png, the progress bar and the closing table."""

from __future__ import annotations

import csv
import math
import sys
import time
from pathlib import Path

import numpy as np

from . import stats


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return str(int(v))
    if isinstance(v, float):
        return repr(v) if math.isfinite(v) else ""
    return str(v)


def write_trials_csv(rows: list[dict], columns: tuple[str, ...], path: Path) -> None:
    """One row per trial, in trial order; floats written exactly (repr), nan as empty."""
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(columns)
        for r in rows:
            w.writerow([_cell(r.get(c)) for c in columns])


def read_trials_csv(path: Path) -> list[dict]:
    """trials.csv as dicts of strings (empty cells: "")."""
    with Path(path).open(newline="") as fh:
        return list(csv.DictReader(fh))


def survival_block(rows: list[dict]) -> dict:
    """survival_rate and survival_ci95 per class label, the class table, the overall rate
    and the 50 % survival magnitude (interpolated; logistic fit as a check)."""
    table = stats.class_table(rows)
    k = sum(int(r["survived"]) for r in rows)
    n = len(rows)
    m50 = stats.crossing(table)
    m50["logistic"] = stats.logistic_fit(
        np.array([float(r["class"]) for r in rows]), np.array([int(r["survived"]) for r in rows])
    )
    return {
        "survival_rate": {t["label"]: t["survival_rate"] for t in table},
        "survival_ci95": {t["label"]: t["ci95"] for t in table},
        "classes": table,
        "overall": {
            "trials": n,
            "survived": k,
            "survival_rate": k / n if n else math.nan,
            "ci95": list(stats.wilson_interval(k, n)),
        },
        "magnitude_50": m50,
    }


def _series_of(rows: list[dict], series: str | None) -> dict[str, list[dict]]:
    if series is None:
        return {"": rows}
    out: dict[str, list[dict]] = {}
    for r in rows:
        out.setdefault(str(r[series]), []).append(r)
    return out


def figures(rows: list[dict], kind, out: Path) -> list[Path]:
    """survival.png (survival rate per class, 95 % Wilson interval as error bars, the 50 %
    point) and speed_error.png (survivors' speed error against the class)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    unit = f" [{kind.x_unit}]" if kind.x_unit else ""
    groups = _series_of(rows, kind.series)
    paths = []

    fig, ax = plt.subplots(figsize=(7, 4.2))
    for k, (name, rs) in enumerate(groups.items()):
        block = survival_block(rs)
        t = block["classes"]
        x = np.array([c["class"] for c in t])
        p = np.array([c["survival_rate"] for c in t])
        lo = np.array([c["ci95"][0] for c in t])
        hi = np.array([c["ci95"][1] for c in t])
        label = f"{kind.series} = {name}" if kind.series else "survival rate (95 % Wilson CI)"
        yerr = np.clip([p - lo, hi - p], 0.0, None)
        line = ax.errorbar(x, p, yerr=yerr, fmt="o-", capsize=3, label=label)
        color = line[0].get_color()
        below = k % 2 == 1  # a second series labels its classes below the points
        for xi, pi, c in zip(x, p, t):
            ax.annotate(
                f"{c['survived']}/{c['trials']}",
                (xi, pi),
                textcoords="offset points",
                xytext=(0, -13 if below else 7),
                ha="center",
                fontsize=7,
                color=color,
            )
        v = block["magnitude_50"]["value"]
        if v is not None:
            ax.axvline(v, ls="--", lw=0.8, color=color)
            who = f"{name}: " if kind.series else ""
            ax.annotate(
                f"{who}50 % at {v:.1f}{unit}",
                (v, 0.5),
                textcoords="offset points",
                xytext=(5, 8 + 12 * k),
                fontsize=8,
                color=color,
            )
    ax.axhline(0.5, ls=":", lw=0.8, color="gray")
    ax.set_ylim(-0.05, 1.1)
    ax.set_xlabel(f"{kind.x_label}{unit}")
    ax.set_ylabel("survival rate")
    ax.set_title(f"{kind.name} study: {len(rows)} trials")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    paths.append(out / "survival.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4.2))
    positive = True
    for name, rs in groups.items():
        ok = [r for r in rs if int(r["survived"]) and math.isfinite(float(r["speed_error"]))]
        x = np.array([float(r["class"]) for r in ok])
        e = np.array([float(r["speed_error"]) for r in ok])
        positive = positive and bool(e.size) and bool(np.all(e > 0))
        label = f"{kind.series} = {name}" if kind.series else "survivors"
        ax.plot(x, e, ".", alpha=0.4, label=label)
        t = [c for c in stats.class_table(rs) if math.isfinite(c["speed_error_mean"])]
        ax.plot(
            [c["class"] for c in t], [c["speed_error_mean"] for c in t], "-", lw=1, label="mean"
        )
    if positive:
        ax.set_yscale("log")
    ax.set_xlabel(f"{kind.x_label}{unit}")
    ax.set_ylabel("speed error [m/s]")
    ax.set_title("speed error of the survivors (mean |v - v_d|, last steps)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    paths.append(out / "speed_error.png")
    fig.savefig(paths[-1], dpi=120)
    plt.close(fig)
    return paths


class Progress:
    """A progress bar on stderr: redrawn on a terminal, a plain line every 10 % otherwise."""

    def __init__(self, total: int, enabled: bool = True, stream=None, width: int = 30):
        self.total, self.enabled, self.width = total, enabled, width
        self.stream = stream if stream is not None else sys.stderr
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.done = self.survived = 0
        self.start = time.perf_counter()
        self.next_line = max(1, total // 10)

    def update(self, row: dict) -> None:
        self.done += 1
        self.survived += int(row["survived"])
        if not self.enabled:
            return
        dt = time.perf_counter() - self.start
        rate = self.done / dt if dt > 0 else 0.0
        eta = (self.total - self.done) / rate if rate > 0 else math.nan
        text = (
            f"{self.done}/{self.total} trials, {rate:.1f}/s, eta {eta:.0f} s, survived "
            f"{self.survived}/{self.done}"
        )
        if self.tty:
            full = int(self.width * self.done / max(self.total, 1))
            bar = "#" * full + "." * (self.width - full)
            print(f"\r[{bar}] {text}", end="", file=self.stream, flush=True)
        elif self.done >= self.next_line or self.done == self.total:
            print(f"rabbit.study: {text}", file=self.stream, flush=True)
            self.next_line = self.done + max(1, self.total // 10)

    def close(self) -> None:
        if self.enabled and self.tty and self.done:
            print(file=self.stream, flush=True)


def format_summary(summary: dict) -> str:
    """The closing table: survival per class with its interval, the 50 % magnitude."""
    unit = summary.get("x_unit", "")
    u = f" {unit}" if unit else ""
    ex = summary["executor"]
    lines = [
        f"{summary['kind']} study: {summary['trials_completed']} of {summary['trials']} trials "
        f"in {summary['wall_time']:.1f} s ({summary['trials_per_second']:.1f} trials/s, "
        f"{ex['type']}, {ex['workers']} workers)"
    ]
    blocks = summary["series"] if "series" in summary else {"": summary}
    for name, b in blocks.items():
        if name:
            lines.append(f"{summary['series_column']} = {name}:")
        for c in b["classes"]:
            lo, hi = c["ci95"]
            err = c["speed_error_mean"]
            lines.append(
                f"  {c['label']:>6}{u}: survived {c['survived']:4d}/{c['trials']:<4d} "
                f"{100 * c['survival_rate']:5.1f} % (95 % CI {100 * lo:5.1f}-{100 * hi:5.1f} %)"
                + (f", speed error {err:.2e} m/s" if math.isfinite(err) else "")
            )
        m = b["magnitude_50"]
        if m["value"] is not None:
            lines.append(
                f"  50 % survival at {m['value']:.1f}{u} (interpolated between "
                f"{m['bracket'][0]:g} and {m['bracket'][1]:g}{u})"
                + (
                    f"; logistic fit {m['logistic']['value']:.1f}{u} (95 % CI "
                    f"{m['logistic']['ci95'][0]:.1f}-{m['logistic']['ci95'][1]:.1f})"
                    if m["logistic"]["value"] is not None
                    else ""
                )
            )
        else:
            lines.append(f"  50 % survival: none ({m.get('reason')})")
    for key, name in (("paper_profile", "paper profile"), ("negative_profile", "its negative")):
        pp = summary.get(key)
        if pp and pp.get("trials"):
            lo, hi = pp["ci95"]
            lines.append(
                f"{name} ({pp['magnitude']:+g} N m x {100 * pp['share']:g} %, random phase): "
                f"survived {pp['survived']}/{pp['trials']} = {100 * pp['survival_rate']:.1f} % "
                f"(95 % CI {100 * lo:.1f}-{100 * hi:.1f} %)"
            )
    return "\n".join(lines)
