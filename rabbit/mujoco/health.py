"""The health of a MuJoCo run: its warnings, captured instead of printed, and divergence."""

from __future__ import annotations

import numpy as np


class CapturedWarnings:
    """MuJoCo's warnings (e.g. "Nan, Inf or huge value in QACC"), which it would print on
    the console, collected by text with their counts (the run's notes say them)."""

    def __init__(self, mujoco):
        self.mujoco, self.seen = mujoco, {}
        try:
            self.previous = mujoco.get_mju_user_warning()
            mujoco.set_mju_user_warning(self._on)
            self.installed = True
        except (AttributeError, TypeError):  # an older binding: MuJoCo prints them
            self.installed = False

    def _on(self, message: str) -> None:
        text = " ".join(str(message).split())
        key = text.split(" Time = ")[0]  # the same warning at other times counts once
        self.seen[key] = self.seen.get(key, 0) + 1

    def restore(self) -> None:
        if self.installed:
            try:
                self.mujoco.set_mju_user_warning(self.previous)
            except TypeError:
                pass
            self.installed = False


BAD_WARNINGS = ("BADQPOS", "BADQVEL", "BADQACC", "BADCTRL")


def diverged(mujoco, d) -> str | None:
    """Why the MuJoCo state has diverged, or None. MuJoCo resets its state (to the model's
    rest pose) when it meets a non-finite or huge value: the controller would then read a
    finite but unrelated state and report e.g. theta_dot_reversed, so the warning
    counters are read as well as the state."""
    if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
        return "the MuJoCo state is not finite"
    for name in BAD_WARNINGS:
        if d.warning[int(getattr(mujoco.mjtWarning, f"mjWARN_{name}"))].number > 0:
            what = name[3:].lower()
            return (
                f"MuJoCo met a non-finite or huge value in {what} and reset its state "
                "(the simulation is unstable: a smaller --mujoco-timestep may help)"
            )
    return None
