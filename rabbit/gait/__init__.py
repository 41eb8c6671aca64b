"""rabbit.Gait: an impact-invariant Bezier VHC gait and its compiled hybrid zero dynamics.

A gait is beta, 4 x (M+1) Bezier coefficients (rows q2..q5, docs/control.md). Everything
numeric comes from the generated C (rabbit_gait_m<M>_*): the HZD fixed point, the speed
map F(beta) with its AD Jacobian, the characterization map
beta_c = (torso angle at impact, step length) -> beta, and the validity margins.
"""

from __future__ import annotations

from pathlib import Path

from rabbit_codegen.constants import decode_violations as decode

from .model_record import GaitModelError
from .single import (
    GAITS_DIR,
    HZD_KEYS,
    REASON_TEXT,
    Gait,
    InvalidGaitError,
    Limits,
    Margins,
    UnknownGaitError,
    gait_path,
    read_gait_file,
)

__all__ = [
    "GAITS_DIR",
    "Gait",
    "HZD_KEYS",
    "InvalidGaitError",
    "Limits",
    "Margins",
    "REASON_TEXT",
    "UnknownGaitError",
    "decode",
    "gait_path",
    "read_gait_file",
    "load_gait",
]


def load_gait(name: str | Path = "family", *, model: str | Path = "rabbit"):
    """A committed gait or gait family by name (rabbit/gaits/NAME.json) or path: a `Gait`, or a
    `GaitFamily` for a family file."""
    from .family import GaitFamily

    path = gait_path(name)
    data = read_gait_file(path)
    if data.get("kind") == "family":
        try:
            return GaitFamily.from_file(path, model=model)
        except (InvalidGaitError, GaitModelError):  # each names its own fix
            raise
        except ValueError as exc:  # e.g. members of a degree without generated functions
            raise InvalidGaitError(f"gait family file {path}: {exc}; fix its members") from None
    return Gait.load(str(path), model=model)
