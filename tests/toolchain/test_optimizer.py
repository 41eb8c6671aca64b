"""The gait optimizer (CasADi + IPOPT): it reproduces the committed gaits, a rerun gives the
same result, and the family's parallel path gives the family of the sequential one."""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("casadi")

from rabbit._library import load_library  # noqa: E402
from rabbit.gait import Gait  # noqa: E402
from rabbit.gait.family_members import _ladder, _Solver, continue_branch  # noqa: E402
from rabbit.gait.family_optimize import (  # noqa: E402
    FamilyTarget,
    backward,
    build_family,
    write_members,
)
from rabbit.gait.optimize import GAITS_DIR, TARGETS, free_data_vector, optimize  # noqa: E402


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


def test_a_short_family_is_the_same_on_two_workers_and_on_one(tmp_path):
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
    # the members' multipliers (their neighbours' warm start) stay out of the file
    write_members(par, short, tmp_path / "short.json")
    data = json.loads((tmp_path / "short.json").read_text())
    assert all(set(m) == {"speed", "z", "beta", "margins"} for m in data["members"])
    assert all(m.duals is not None for m in par)


def test_the_warm_started_route_finds_the_elastic_routes_member():
    """A member started at its neighbour's primal-dual point (the ladder) or at its own
    (a smoothing sweep: another proximity reference) is the member the elastic route
    finds from the reference alone, to the solver's tolerance."""
    solver = _Solver(FamilyTarget())
    start = np.array(json.loads((GAITS_DIR / "low-torque.json").read_text())["beta"])
    m0, z0 = solver.member(free_data_vector(start), 1.0)  # no start: the elastic route
    warm, _ = solver.member(z0, 1.1, start=(z0, m0.duals))
    cold, _ = solver.member(z0, 1.1)
    assert np.abs(np.array(warm.beta) - np.array(cold.beta)).max() < 1e-7
    assert warm.speed == pytest.approx(1.1, abs=1e-8) and warm.duals is not None
    ref = z0 + 0.3 * (np.array(warm.z) - z0)  # a smoothing reference near the member
    again, _ = solver.member(ref, warm.speed, start=(warm.z, warm.duals))
    cold, _ = solver.member(ref, warm.speed)
    assert np.abs(np.array(again.beta) - np.array(cold.beta)).max() < 1e-7
    assert np.abs(np.array(again.beta) - np.array(warm.beta)).max() > 1e-6  # it moved


def test_from_the_top_down_the_members_follow_one_branch():
    """rabbit-uniform's ladder up from 1.0 m/s follows a branch of optima that folds just
    above 1.5 m/s: the warm start at 1.55 fails and the elastic route lands on the branch
    that reaches the top, a jump in z three times the other rungs' (per m/s). Re-solved
    from the top down (backward), every member lies on that branch: no rung is a jump, and
    each member is valid on the 65-node check."""
    family = replace(FamilyTarget(model="rabbit-uniform"), bottom=1.0, top=1.55)
    solver = _Solver(family)
    start = np.array(json.loads((GAITS_DIR / "low-torque.json").read_text())["beta"])
    m0, z0 = solver.member(free_data_vector(start), 1.0)
    ladder = [
        m0,
        *continue_branch(solver, z0, _ladder(1.0, 1.55, family), lambda m: None, duals=m0.duals),
    ]
    lines: list[str] = []
    down = backward(ladder, family, lines.append, solver)

    def rates(members):  # |z_i+1 - z_i| / (v_i+1 - v_i) along the ladder
        z = np.array([m.z for m in members])
        v = np.array([m.speed for m in members])
        return np.linalg.norm(np.diff(z, axis=0), axis=1) / np.diff(v)

    assert [m.speed for m in down] == pytest.approx([m.speed for m in ladder], abs=1e-8)
    up = rates(ladder)
    assert up.max() > 3 * np.median(up), up  # the jump onto the other branch
    assert rates(down).max() < 1.5 * np.median(rates(down)), rates(down)
    assert len([line for line in lines if "from the top down: member" in line]) == len(down) - 1
    library = load_library("rabbit-uniform")  # the compiled verdict, not the optimizer's
    assert all(Gait(np.array(m.beta), library=library).margins().valid for m in down)
