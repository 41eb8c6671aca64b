"""The gait layer's errors (one home, so that the gait modules can raise them without
importing each other)."""

from __future__ import annotations


class InvalidGaitError(ValueError):
    """The speed map is asked for a gait that has no valid periodic orbit."""


class UnknownGaitError(KeyError):
    """No committed gait or gait file of that name."""
