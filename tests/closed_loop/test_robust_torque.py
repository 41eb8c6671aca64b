"""Contact robust to a torque box (issue 19 item 4, rabbit.gait.robust_torque): the exact
worst case equals the worst corner evaluated directly, an optimized robust gait holds it at
every node of the 65-node check, and the option is validated."""

from __future__ import annotations

import itertools
import json
import subprocess
import sys

import numpy as np
import pytest

import rabbit
from rabbit.gait import Gait, load_gait
from rabbit.gait.family_members import FamilyTarget
from rabbit.gait.optimize_target import GaitTarget
from rabbit.gait.robust_torque import (
    box_bounds,
    check_option,
    orbit_states,
    robust_margins,
    worst_friction_ratio,
    worst_rows,
)

MU, FMIN = 0.7, 20.0


def _corner_rows(F0, Fu, u, ds):
    """The three contact rows at every d in ds (k, 4), from the reaction F0 + Fu (u + d)."""
    F = F0[:, None] + Fu @ (u[:, None] + ds.T)  # (2, k)
    return np.stack([F[1] - FMIN, MU * F[1] - F[0], MU * F[1] + F[0]]), F


@pytest.mark.parametrize("sign", ["both", "positive", "negative", "all-joints", "all-joints-both"])
def test_worst_case_equals_the_worst_corner_at_random_states(sign):
    lib = rabbit.Model.load("rabbit").library
    affine = lib["rabbit_stance_reaction_affine"]
    rng = np.random.default_rng(19)
    d_max = 60.0
    lo, hi = box_bounds(d_max, sign)
    if sign.startswith("all-joints"):
        ds = np.array([[lo] * 4, [d_max] * 4])
    else:
        ds = np.array(list(itertools.product((lo, hi), repeat=4)))
    assert len(ds) == (2 if sign.startswith("all-joints") else 16)
    for _ in range(200):
        q = np.array([1.3, 1.6, 1.7, 2.0, 1.8]) + rng.normal(0, 0.3, 5)
        dq = rng.normal(0, 2.0, 5)
        u = rng.normal(0, 60.0, 4)
        F0, Fu = affine(q, dq, np.zeros(4))
        rows, F = _corner_rows(F0, Fu, u, ds)
        Fn = F0 + Fu @ u
        exact = worst_rows(Fn[:, None], Fu[:, :, None], lo, hi, MU, FMIN, sign)[:, 0]
        np.testing.assert_allclose(exact, rows.min(axis=1), rtol=0, atol=1e-9)
        # the worst ratio over the set, from a dense sample of it, never beats the corners'
        ratio = worst_friction_ratio(Fn[:, None], Fu[:, :, None], lo, hi, sign)[0]
        direct = np.where(F[1] > 0, np.abs(F[0]) / F[1], np.inf).max()
        assert ratio == pytest.approx(direct, rel=1e-12)
        t = rng.uniform(size=(500, 1 if sign.startswith("all-joints") else 4))
        inner = lo + (hi - lo) * (np.repeat(t, 4, axis=1) if t.shape[1] == 1 else t)
        inside, Fi = _corner_rows(F0, Fu, u, inner)
        assert np.all(inside.min(axis=1) >= exact - 1e-9)
        if np.isfinite(ratio):  # F_y > 0 at every corner, so inside the set too
            assert np.all(Fi[1] > 0)
            assert np.max(np.abs(Fi[0]) / Fi[1]) <= ratio * (1 + 1e-12)


def test_the_gait_margin_is_the_worst_corner_on_the_orbit():
    family = load_gait("family")
    gait = family.members[6]
    o = gait.orbit()
    q, dq = orbit_states(gait, o)
    affine = gait.library["rabbit_stance_reaction_affine"]
    ds = np.array(list(itertools.product((-25.0, 25.0), repeat=4)))
    window = (0.0, 0.3)
    worst_fn, worst_fr, worst_ratio = np.inf, np.inf, 0.0
    for j in range(q.shape[1]):
        F0, Fu = affine(q[:, j], dq[:, j], np.zeros(4))
        # the reconstructed state gives the orbit's own reaction at the orbit's torque
        np.testing.assert_allclose(F0 + Fu @ o["torque"][:, j], [o["fx"][j], o["fy"][j]], atol=1e-8)
        if not window[0] <= o["sigma"][j] <= window[1]:
            continue
        rows, F = _corner_rows(F0, Fu, o["torque"][:, j], ds)
        worst_fn = min(worst_fn, F[1].min())
        worst_fr = min(worst_fr, rows[1:].min())
        lifts = np.any(F[1] <= 0)  # a corner lifts the foot: no friction ratio (inf)
        worst_ratio = max(worst_ratio, np.inf if lifts else (np.abs(F[0]) / F[1]).max())
    m = robust_margins(gait, 25.0, "both", window)
    assert m["min_normal_force"] == pytest.approx(worst_fn, abs=1e-8)
    assert m["friction_margin"] == pytest.approx(worst_fr, abs=1e-8)
    assert m["max_friction_ratio"] == pytest.approx(worst_ratio, rel=1e-12)
    m10 = robust_margins(gait, 10.0, "both", window)  # a smaller box: finite, and it holds
    assert np.isfinite(m10["max_friction_ratio"]) and m10["valid"] and not m["valid"]
    assert m["valid"] == (worst_fn >= FMIN and worst_fr >= 0)


@pytest.mark.parametrize(
    "kwargs, fragment",
    [
        ({"robust_torque": -1.0}, "finite and in [0"),
        ({"robust_torque": float("nan")}, "finite"),
        ({"robust_torque": float("inf")}, "finite"),
        ({"robust_torque": "50"}, "must be a number"),
        ({"robust_torque": 10.0, "robust_torque_sign": "up"}, "must be one of"),
        ({"robust_torque": 10.0, "robust_torque_window": (0.5, 0.2)}, "start < end"),
        ({"robust_torque": 10.0, "robust_torque_window": (0.0, 1.5)}, "<= 1"),
        ({"robust_torque": 10.0, "robust_torque_window": (0.1,)}, "two phases"),
    ],
)
def test_the_option_is_validated(kwargs, fragment):
    with pytest.raises(ValueError, match="robust_torque") as exc:
        GaitTarget("t", **kwargs)
    assert fragment in str(exc.value)
    with pytest.raises(ValueError) as exc:
        FamilyTarget(**kwargs)
    assert fragment in str(exc.value)
    check_option(25.0, "all-joints", [0.0, 0.2])  # a list from JSON is accepted
    listed = GaitTarget("t", robust_torque=5.0, robust_torque_window=[0, 0.5])
    assert listed.robust_torque_window == (0.0, 0.5)


@pytest.mark.parametrize(
    "args",
    [
        ["report", "--gait", "low-torque", "--robust-torque", "nan"],
        ["report", "--gait", "low-torque", "--robust-torque", "-5"],
        ["optimize", "--gait", "low-torque", "--robust-torque", "-5", "--out", "x.json"],
        ["report", "--gait", "low-torque", "--robust-torque", "5", "--robust-sign", "up"],
    ],
)
def test_a_bad_option_on_the_cli_is_one_error_line(args, tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "rabbit.gait", *args], capture_output=True, text=True, cwd=tmp_path
    )
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: --robust-torque"), out.stderr
    assert not (tmp_path / "x.json").exists()


def test_report_prints_the_robust_margin(tmp_path):
    out = subprocess.run(
        [sys.executable, "-m", "rabbit.gait", "report", "--gait", "low-torque", "--json"]
        + ["--robust-torque", "10", "--robust-window", "0", "0.2"],
        capture_output=True,
        text=True,
        check=True,
    )
    rep = json.loads(out.stdout)["robust_torque"]
    direct = robust_margins(Gait.load("low-torque"), 10.0, "both", (0.0, 0.2))
    assert rep == direct
    text = subprocess.run(
        [sys.executable, "-m", "rabbit.gait", "report", "--gait", "low-torque"]
        + ["--robust-torque", "10", "--robust-window", "0", "0.2"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert "robust contact for u + d, d both in [-10, 10] N m at phases 0-0.2" in text
    assert f"friction margin {direct['friction_margin']:7.1f} N" in text


def test_an_optimized_robust_member_holds_the_box_at_every_node():
    pytest.importorskip("casadi")
    from rabbit.gait.family_members import _Solver
    from rabbit.gait.optimize import verify

    family = json.loads((rabbit.gait.GAITS_DIR / "family.json").read_text())
    plain = next(m for m in family["members"] if abs(m["speed"] - 1.0) < 1e-9)
    d_max = 25.0
    before = robust_margins(Gait(plain["beta"]), d_max)
    assert not before["valid"]  # the default member leaves the cone somewhere in the box
    target = FamilyTarget(robust_torque=d_max)
    solver = _Solver(target)
    member, _ = solver.member(np.array(plain["z"]), 1.0)
    gait = Gait(member.beta)
    after = robust_margins(gait, d_max)
    assert after["valid"] and after["nodes"] == 65
    assert member.margins["robust_torque_normal_margin"] >= 0
    assert member.margins["robust_torque_friction_margin"] >= 0
    # every corner at every node of the 65-node check, evaluated directly
    o = gait.orbit()
    q, dq = orbit_states(gait, o)
    affine = gait.library["rabbit_stance_reaction_affine"]
    ds = np.array(list(itertools.product((-d_max, d_max), repeat=4)))
    for j in range(q.shape[1]):
        F0, Fu = affine(q[:, j], dq[:, j], np.zeros(4))
        _, F = _corner_rows(F0, Fu, o["torque"][:, j], ds)
        assert np.all(F[1] >= FMIN) and np.all(np.abs(F[0]) <= MU * F[1])
    # the fine-grid check of the optimizer rejects the default member under the same box
    prob, member_t = solver.problem(1.0)
    _, failures, _ = verify(np.array(plain["beta"]), member_t, prob.p)
    assert "robust_torque" in failures


def test_the_default_family_holds_a_small_pulse_only():
    from rabbit.gait.robust_torque import report

    family = load_gait("family")
    small = report(family, (20.0, "all-joints", (0.0, 0.35)), n_per_segment=1)
    assert all(m["valid"] for m in small["members"]) and small["scan"]["all_valid"]
    paper = report(family, (100.0, "all-joints", (0.0, 0.35)), n_per_segment=1)
    assert not any(m["valid"] for m in paper["members"])  # the onset table
    assert paper["scan"]["max_friction_ratio"] > 0.7
