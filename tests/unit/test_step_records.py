"""A commanded run's step records (rabbit.sim.records.HybridResult.steps) are the C core's
rabbit_walk_step records themselves: every field of the C field table reads as an attribute,
bit for bit, so a field added in C appears in Python without an edit."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import requires_gcc

from rabbit._library import load_library
from rabbit.sim.records import result_of
from rabbit.walk import Core, WalkOutput

pytestmark = requires_gcc


@pytest.fixture(scope="module")
def core():
    return Core.of(load_library("rabbit"))


def _state() -> dict:
    beta = np.zeros((4, 4))
    return {
        "t": 0.0,
        "x": np.zeros(14),
        "beta": beta,
        "dbeta": beta,
        "step": 2,
        "t_step_start": 0.0,
        "complete": True,
        "ticks": 7,
    }


def test_every_c_step_field_reads_as_an_attribute_bit_for_bit(core):
    records = np.zeros(3, dtype=core.step_dtype)
    flat = records.view(np.float64).reshape(-1)  # every field of rabbit_walk_step is a double
    flat[:] = np.random.default_rng(23).standard_normal(flat.size) * 1e3
    out = WalkOutput(np.zeros(0, dtype=core.sample_dtype), records, None)
    steps = result_of(out, _state(), recorded=False).steps
    assert len(steps) == len(records)
    for i, step in enumerate(steps):
        for name in core.step_dtype.names:
            got = np.asarray(getattr(step, name))
            assert got.tobytes() == records[i][name].tobytes(), (i, name)
