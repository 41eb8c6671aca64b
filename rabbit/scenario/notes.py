"""Warnings and notes on a scenario run for a given number of steps."""

from __future__ import annotations

from .tables import Scenario


def run_warnings(sc: Scenario, n_steps: int) -> list[str]:
    """Warnings on a scenario run for `n_steps` steps (not errors: the run can go on)."""
    out = []
    d = sc.disturbance
    if d is not None and d.amplitude != 0.0 and d.n_steps > 0:
        end = d.first_step + d.n_steps
        if d.first_step >= n_steps:
            out.append(
                f"scenario {sc.name}: the disturbance starts at step {d.first_step}, after the "
                f"last step of this {n_steps}-step run: no disturbance is applied; use "
                f"--steps {end} or more"
            )
        elif end > n_steps:
            out.append(
                f"scenario {sc.name}: the disturbance (steps {d.first_step}-{end - 1}) is cut "
                f"off by --steps {n_steps}: {end - n_steps} of its {d.n_steps} steps are not "
                f"applied; use --steps {end} or more"
            )
    return out


def run_notes(sc: Scenario, n_steps: int) -> list[str]:
    """Facts of a run of `n_steps` steps worth a note in its summary (not warnings)."""
    out = []
    if sc.demand.kind == "steps":
        late = [a for a, _ in sc.demand.changes if a >= n_steps]
        if late:
            out.append(
                f"scenario {sc.name}: demand change(s) after step(s) {late} fall beyond this "
                f"{n_steps}-step run and are not applied"
            )
    return out
