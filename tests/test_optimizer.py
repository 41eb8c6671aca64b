"""The gait optimizer (CasADi + IPOPT): it reproduces the committed gaits, a rerun gives the
same result, and the family's parallel path gives the family of the sequential one."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("casadi")

from rabbit.gait.family_optimize import FamilyTarget, build_family  # noqa: E402
from rabbit.gait.optimize import GAITS_DIR, TARGETS, optimize  # noqa: E402


def test_low_torque_is_reproduced_and_a_rerun_is_identical():
    first = optimize(TARGETS["low-torque"], log=lambda m: None)
    again = optimize(TARGETS["low-torque"], log=lambda m: None)
    assert first.beta == again.beta  # bit for bit
    committed = np.array(json.loads((GAITS_DIR / "low-torque.json").read_text())["beta"])
    assert np.abs(np.array(first.beta) - committed).max() < 1e-8
    assert (
        first.valid
        and first.model["hash"]
        == json.loads((GAITS_DIR / "low-torque.json").read_text())["model"]["hash"]
    )


def test_a_short_family_is_the_same_on_two_workers_and_on_one():
    short = replace(FamilyTarget(), bottom=0.9, top=1.1, smoothing_sweeps=1)
    lines: list[str] = []
    par, ends_par = build_family(short, log=lines.append, workers=2)
    seq, ends_seq = build_family(short, log=lambda m: None, workers=1)
    assert [m.speed for m in par] == pytest.approx([0.9, 1.0, 1.1], abs=1e-9)
    assert [m.beta for m in par] == [m.beta for m in seq]  # bit for bit
    assert (
        ends_par
        == ends_seq
        == {
            "top": "reached the ladder's end (1.1 m/s)",
            "bottom": "reached the ladder's end (0.9 m/s)",
        }
    )
    assert any("smoothed 1.0000 m/s" in line for line in lines)
