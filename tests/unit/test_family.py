"""The committed gait family (rabbit/gaits/family.json) and its speed knob.

Independent facts: the invariance map's own error margin (y, dy after impact), the 65-node
validity verdict, finite differences of F, the members' own F, and the walked speed of a
closed-loop simulation on the orbit.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import requires_gcc
from control_support import walk_from

from rabbit.gait import GAITS_DIR, Gait, UnknownGaitError, load_gait
from rabbit.gait.family import GaitFamily
from rabbit.sim.low_level import LowLevel
from rabbit.sim.options import HybridOptions
from rabbit.sim.orbit_start import post_impact_orbit_state

pytestmark = requires_gcc


@pytest.fixture(scope="module")
def family() -> GaitFamily:
    return load_gait("family")


def test_family_spans_the_speed_range_with_valid_members(family):
    lo, hi = family.pace_range
    assert lo <= 0.5 and hi >= 1.75, (lo, hi)
    for speed, member in zip(family.speeds, family.members):
        m = member.margins()
        assert m.valid, (speed, m.explain())
        assert m.values["peak_torque"] <= 150.0
        assert m.values["max_friction_ratio"] <= 0.7
        assert m.values["min_normal_force"] >= 20.0
        assert member.speed() == pytest.approx(speed, rel=1e-9)


def test_knob_through_a_member_returns_the_member(family):
    for speed, member in zip(family.speeds, family.members):
        beta, _ = family.beta([speed, 0.0, 0.0])
        np.testing.assert_allclose(beta, member.beta, atol=1e-12)


def test_dense_grid_is_invariant_valid_and_monotone(family):
    scan = family.scan(n_per_segment=16)
    assert np.all(scan["valid"]), scan["pace"][~scan["valid"]]
    assert np.max(scan["inv"]) < 1e-10
    assert np.all(np.diff(scan["speed"]) > 0)
    assert np.max(scan["friction"]) <= 0.7 and np.min(scan["normal_force"]) >= 20.0
    assert np.max(scan["torque"]) <= 150.0


def test_offsets_keep_exact_invariance(family):
    rng = np.random.default_rng(3)
    lo, hi = family.pace_range
    for _ in range(20):
        k = [rng.uniform(lo, hi), rng.uniform(-0.15, 0.15), rng.uniform(-0.05, 0.05)]
        m = family.gait(k).margins()
        assert m.values["invariance_error"] < 1e-10, (k, m.values["invariance_error"])
        # a step the legs cannot reach is clipped below full extension: off the guard,
        # and the verdict says so
        assert m.values["impact_height"] < 1e-10 or "not_transversal" in m.reasons, k


def test_jacobian_matches_finite_differences(family):
    for k in ([0.55, 0.0, 0.0], [1.23, 0.05, -0.01], [1.72, -0.03, 0.01]):
        pt = family.point(k)
        for j, h in enumerate((1e-6, 1e-6, 1e-7)):
            kp, km = np.array(k, float), np.array(k, float)
            kp[j] += h
            km[j] -= h
            fd = (family.point(kp).speed - family.point(km).speed) / (2 * h)
            assert pt.jac[j] == pytest.approx(fd, rel=1e-5, abs=1e-7), (k, j)


@pytest.mark.parametrize("pace", [0.55, 1.33, 1.72])
def test_speed_map_against_closed_loop_walking(family, pace):
    """On the orbit of the family gait at `pace`, the walked speed equals F(k)."""
    beta, _ = family.beta([pace, 0.0, 0.0])
    F = family.point([pace, 0.0, 0.0]).speed
    sim = LowLevel(family.M, HybridOptions(record_trajectory=False), library=family.library)
    q, dq = post_impact_orbit_state(family.library, beta)
    res = walk_from(sim, sim.initial_state(q, dq, beta), beta, n_steps=4)
    assert res.fall is None
    np.testing.assert_allclose(res.average_speeds(), F, rtol=2e-5)


def test_gait_load_refuses_a_family_with_a_clear_error():
    with pytest.raises(UnknownGaitError, match="gait family"):
        Gait.load("family")
    assert isinstance(load_gait(str(GAITS_DIR / "family.json")), GaitFamily)


def test_family_file_errors_name_the_file(tmp_path):
    bad = tmp_path / "broken.json"
    bad.write_text('{"kind": "family", "members": [')
    with pytest.raises(UnknownGaitError, match="broken.json"):
        load_gait(str(bad))


def test_exported_table_evaluates_to_the_chart(family):
    """`gait export --gait family`: Horner on the exported cubics equals the interpolant."""
    rows = [line.split() for line in family.table_text().splitlines() if not line.startswith("#")]
    M, n, S = (int(v) for v in rows[0])
    assert (M, n) == (family.M, family.charts.shape[1])
    knees = np.array(rows[1], dtype=float)
    x = np.array(rows[2], dtype=float)
    coeffs = np.array(rows[3:], dtype=float).reshape(S, 4, n)
    np.testing.assert_array_equal(knees, family.knees)
    for pace in np.linspace(x[0], x[-1], 37):
        i = min(int(np.searchsorted(x, pace, side="right")) - 1, S - 1)
        s = pace - x[i]
        a3, a2, a1, a0 = coeffs[i]
        c = ((a3 * s + a2) * s + a1) * s + a0
        dc = (3 * a3 * s + 2 * a2) * s + a1
        ref, dref = family.chart(pace)
        np.testing.assert_allclose(c, ref, rtol=0, atol=1e-12)
        np.testing.assert_allclose(dc, dref, rtol=0, atol=1e-9)


def test_report_lists_members_and_the_dense_scan(family):
    rep = family.report(n_per_segment=4)
    assert rep["kind"] == "family" and len(rep["members"]) == len(family.speeds)
    assert rep["scan"]["points"] == 4 * (len(family.speeds) - 1) + 1
    assert rep["scan"]["all_valid"] and rep["scan"]["monotone"]
    assert [m["speed"] for m in rep["members"]] == family.speeds.tolist()


def test_family_figure_is_written(family, tmp_path):
    from rabbit.gait.family_plot import plot_family

    path = plot_family(family, tmp_path / "family.png", n_per_segment=2)
    assert path.stat().st_size > 20_000


def test_gait_report_cli_on_the_family(capsys, tmp_path):
    from rabbit.gait.__main__ import main

    assert main(["report", "--gait", "family", "--figure", str(tmp_path / "f.png")]) == 0
    out = capsys.readouterr().out
    assert "dense scan (289 points): all valid" in out and (tmp_path / "f.png").is_file()
    assert main(["report", "--gait", "family", "--json"]) == 0
    import json

    assert json.loads(capsys.readouterr().out)["scan"]["all_valid"] is True
