"""RABBIT as a Pinocchio model: the project's reference builder (rabbit/pinocchio_reference.py)."""

from __future__ import annotations

from rabbit.pinocchio_reference import T_INV, T_MAP, to_pinocchio
from rabbit.pinocchio_reference import build_pinocchio_model as _build


def build_pinocchio_model(pin, p):
    """pin.Model of the model parameters p (pin is imported by the caller, for its check)."""
    del pin
    return _build(p)


__all__ = ["T_INV", "T_MAP", "build_pinocchio_model", "to_pinocchio"]
