"""Figure of a gait family: the members and the dense scan along the pace knob.

Four panels against the pace [m/s]: the speed map F (and F − pace), the step length and the
torso angle at impact, the stance friction ratio and the minimum normal force against their
limits, the peak torque and delta^2. Members are marked; the lines are the dense scan of
`GaitFamily.scan`, so what lies between members is shown, not assumed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .family import GaitFamily
from .single import Limits


def plot_family(family: GaitFamily, path: Path, n_per_segment: int = 16) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    limits = Limits()
    scan = family.scan(n_per_segment, limits)
    pace = scan["pace"]
    chart = family.chart_array(pace)
    members = [g.margins(limits).values for g in family.members]
    speeds = family.speeds
    fig, axes = plt.subplots(2, 2, figsize=(12, 8), sharex=True, layout="constrained")
    (ax_f, ax_shape), (ax_contact, ax_torque) = axes

    ax_f.plot(pace, scan["speed"], color="tab:blue", lw=1.4, label="F(pace) (dense scan)")
    ax_f.plot(speeds, speeds, "o", ms=4, mfc="none", color="navy", label="members")
    ax_err = ax_f.twinx()
    ax_err.plot(pace, 1e3 * (scan["speed"] - pace), color="0.5", lw=0.8)
    ax_err.set_ylabel("F − pace [mm/s]", color="0.4")
    ax_f.set_ylabel("speed map F [m/s]")
    ax_f.set_title(f"Gait family '{family.name}' (M = {family.M}, {len(speeds)} members)")
    ax_f.legend(loc="upper left", fontsize=8)

    ax_shape.plot(pace, chart[:, 0], color="tab:brown", lw=1.4, label="step length [m]")
    ax_shape.plot(speeds, [m["step_length"] for m in members], "o", ms=4, mfc="none", color="k")
    ax_torso = ax_shape.twinx()
    ax_torso.plot(pace, chart[:, 3], color="tab:green", lw=1.4)
    ax_torso.set_ylabel("torso angle at impact [rad]", color="tab:green")
    ax_shape.set_ylabel("step length [m]", color="tab:brown")
    ax_shape.set_title("Shape along the knob")

    ax_contact.plot(pace, scan["friction"], color="tab:red", lw=1.4, label="max |F_x|/F_y")
    ax_contact.axhline(limits.mu, color="tab:red", ls="--", lw=0.8, label=f"μ = {limits.mu}")
    ax_contact.plot(
        speeds, [m["max_friction_ratio"] for m in members], "o", ms=4, mfc="none", color="k"
    )
    ax_fn = ax_contact.twinx()
    ax_fn.plot(pace, scan["normal_force"], color="tab:purple", lw=1.4)
    ax_fn.axhline(limits.min_normal_force, color="tab:purple", ls="--", lw=0.8)
    ax_fn.set_ylabel("min stance F_n [N]", color="tab:purple")
    ax_contact.set_ylabel("stance friction ratio", color="tab:red")
    ax_contact.set_xlabel("pace [m/s]")
    ax_contact.legend(loc="upper left", fontsize=8)
    ax_contact.set_title("Contact on the orbit (limits dashed)")

    ax_torque.plot(pace, scan["torque"], color="tab:orange", lw=1.4, label="peak |u|")
    ax_torque.axhline(limits.torque_limit, color="tab:orange", ls="--", lw=0.8)
    ax_torque.plot(speeds, [m["peak_torque"] for m in members], "o", ms=4, mfc="none", color="k")
    ax_d2 = ax_torque.twinx()
    ax_d2.plot(speeds, [m["delta2"] for m in members], "s-", ms=3, color="tab:cyan", lw=0.8)
    ax_d2.set_ylabel("δ² (members)", color="tab:cyan")
    ax_torque.set_ylabel("peak torque on the orbit [N m]", color="tab:orange")
    ax_torque.set_xlabel("pace [m/s]")
    ax_torque.set_title("Effort and step-to-step contraction")
    for ax in axes.ravel():
        ax.grid(True, alpha=0.3)
    if not np.all(scan["valid"]):
        for p in pace[~scan["valid"]]:
            for ax in axes.ravel():
                ax.axvline(p, color="red", alpha=0.2)
    path = Path(path)
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path
