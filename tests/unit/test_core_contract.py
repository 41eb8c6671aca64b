"""What Python states about the C core, read against the loaded library: the fall names
(rabbit_walk_fall_name)."""

from __future__ import annotations

import pytest
from conftest import requires_gcc

from rabbit._library import load_library
from rabbit.sim.records import FALL_CAUSES
from rabbit.walk import FALL_NAMES, Core

pytestmark = requires_gcc


@pytest.fixture(scope="module")
def core():
    return Core.of(load_library("rabbit"))


def test_fall_names_are_the_c_cores(core):
    """FALL_NAMES[i] is rabbit_walk_fall_name(i) for every cause, and the next code is unknown."""
    names = [core.lib.rabbit_walk_fall_name(i).decode() for i in range(len(FALL_NAMES) + 1)]
    assert names == [*FALL_NAMES, "unknown"]
    assert core.lib.rabbit_walk_fall_name(-1).decode() == "unknown"
    assert FALL_CAUSES == FALL_NAMES[1:] and FALL_NAMES[0] == "none"
