"""Monte Carlo studies (`python -m rabbit.study`): seeds, statistics, files, CLI errors, and
the same trials.csv from the local process pool and from a Dask cluster.

The Dask test starts a `distributed.LocalCluster` of 2 worker processes on 127.0.0.1; it is
skipped when dask[distributed] is not installed (the `test` extra installs it).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from study_support import local_cluster

from rabbit.study import closed_loop, kinds, push, runner, stats
from rabbit.study.__main__ import main
from rabbit.study.kinds import Kind, trial_rng, trial_seed
from rabbit.study.report import read_trials_csv

SMALL = dict(trials=8, seed=7, steps=7, progress=False, figures=False)
"""A small push study: 8 trials (4 pairs: classes 0-30 N m, each positive and negative),
7 steps each (pulse in step 3)."""


@pytest.fixture(scope="module")
def built():
    """Build and load the generated library once here, before any worker starts."""
    closed_loop.warm()


# --- statistics -------------------------------------------------------------------------


def test_wilson_interval_known_values():
    assert stats.wilson_interval(5, 10) == pytest.approx((0.236593, 0.763407), abs=1e-6)
    assert stats.wilson_interval(0, 10) == pytest.approx((0.0, 0.277533), abs=1e-6)
    assert stats.wilson_interval(10, 10) == pytest.approx((0.722467, 1.0), abs=1e-6)
    # the textbook example: 81 of 263
    assert stats.wilson_interval(81, 263) == pytest.approx((0.2553, 0.3662), abs=1e-4)
    lo, hi = stats.wilson_interval(0, 0)
    assert math.isnan(lo) and math.isnan(hi)
    with pytest.raises(ValueError):
        stats.wilson_interval(3, 2)


def test_fifty_percent_crossing_interpolates():
    table = [
        {"class": 0.0, "survival_rate": 1.0},
        {"class": 10.0, "survival_rate": 0.7},
        {"class": 20.0, "survival_rate": 0.3},
        {"class": 30.0, "survival_rate": 0.0},
    ]
    m = stats.crossing(table)
    assert m["value"] == pytest.approx(15.0) and m["bracket"] == [10.0, 20.0]
    assert stats.crossing(table[:1])["value"] is None
    assert "smallest" in stats.crossing(table[2:])["reason"]


def test_logistic_fit_recovers_its_midpoint():
    rng = np.random.default_rng(1)
    x = np.repeat(np.arange(0.0, 101.0, 10.0), 200)
    y = (rng.random(x.size) < 1 / (1 + np.exp((x - 40.0) / 8.0))).astype(float)
    fit = stats.logistic_fit(x, y)
    assert fit["value"] == pytest.approx(40.0, abs=2.0)
    lo, hi = fit["ci95"]
    assert lo < fit["value"] < hi and hi - lo < 5.0
    assert stats.logistic_fit(x, np.ones_like(x))["value"] is None


# --- seeds and trials --------------------------------------------------------------------


def test_trial_seed_is_the_spawned_seed_sequence():
    children = np.random.SeedSequence(7).spawn(5)
    for i, child in enumerate(children):
        assert trial_seed(7, i) == int(child.generate_state(1, np.uint64)[0])
    assert trial_seed(7, 3) != trial_seed(8, 3)
    assert trial_rng(7, 3).random() == trial_rng(7, 3).random()


def test_push_trial_is_pure_and_matches_simulate(built):
    """A trial's row depends on (params, index, seed) alone; its closed loop is the one of
    rabbit.simulate.simulate on the same scenario."""
    from rabbit.simulate import simulate

    p = dataclasses.replace(push.PushParams(), steps=7)
    a = kinds.run_trial("rabbit.study.push", p, 4, 7)
    b = kinds.run_trial("rabbit.study.push", p, 4, 7)
    assert json.dumps(a) == json.dumps(b)  # (nan != nan: compare the text)
    assert a["magnitude"] == p.magnitudes[2] and 0 <= a["phase"] < 1
    sc = push.scenario(p, a["magnitude"], a["phase"])
    s = simulate(sc, steps=p.steps, progress=False, figures=False)
    assert s["fell"] == (not a["survived"])
    assert s["steps_completed"] == a["steps_completed"]
    assert s["peak_abs_u_cmd"] == a["peak_abs_u"]  # the study's is the controller's u
    assert s["max_friction_ratio"] == a["max_friction_ratio"]
    if a["survived"]:
        tail = s["segments"][-1]
        o = closed_loop.run(sc, p.steps)
        assert tail["settled_speed"] == pytest.approx(np.mean(o.v_actual[-5:]), rel=1e-12)


# --- the pool, Dask and the files ---------------------------------------------------------


def test_pool_and_dask_give_the_same_rows(built, tmp_path):
    pytest.importorskip("distributed")
    pool = runner.run_study("push", out=tmp_path / "pool", workers=2, **SMALL)
    with local_cluster() as cluster:
        dask = runner.run_study(
            "push", out=tmp_path / "dask", scheduler=cluster.scheduler_address, **SMALL
        )
    a = (tmp_path / "pool" / "trials.csv").read_text()
    b = (tmp_path / "dask" / "trials.csv").read_text()
    assert a == b
    rows = read_trials_csv(tmp_path / "pool" / "trials.csv")
    assert [int(r["trial"]) for r in rows] == list(range(8))
    assert [int(r["seed"]) for r in rows] == [trial_seed(7, i // 2) for i in range(8)]
    assert pool["executor"]["type"] == "process pool" and dask["executor"]["type"] == "dask"
    assert dask["executor"]["workers"] == 2
    for key in ("survival_rate", "survival_ci95", "classes", "magnitude_50", "overall"):
        for sign in ("positive", "negative"):
            assert pool["series"][sign][key] == dask["series"][sign][key]


def test_summary_json_keys_and_figures(built, tmp_path):
    out = tmp_path / "study"
    small = {**SMALL, "figures": True}
    runner.run_study("push", out=out, workers=1, **small)
    assert sorted(p.name for p in out.iterdir()) == sorted(runner.FILES)
    doc = json.loads((out / "summary.json").read_text())  # strict JSON: no NaN
    for key in (
        "kind",
        "params",
        "seed",
        "trials",
        "trials_completed",
        "series_column",
        "series",
        "paper_profile",
        "negative_profile",
        "plant",
        "wall_time",
        "workers",
        "executor",
    ):
        assert key in doc, key
    assert doc["trials"] == doc["trials_completed"] == 8
    assert doc["series_column"] == "pulse" and set(doc["series"]) == {"positive", "negative"}
    assert doc["plant"]["engine"] == "rigid"
    for block in doc["series"].values():
        for key in ("survival_rate", "survival_ci95", "classes", "overall", "magnitude_50"):
            assert key in block, key
        assert set(block["survival_rate"]) == {f"{m:g}" for m in push.MAGNITUDES[:4]}
        for label, rate in block["survival_rate"].items():
            lo, hi = block["survival_ci95"][label]
            assert lo <= rate <= hi
        assert block["survival_rate"]["0"] == 1.0
    assert doc["paper_profile"]["trials"] == 0  # 8 trials reach the 30 N m classes only
    assert doc["negative_profile"]["trials"] == 0
    rows = read_trials_csv(out / "trials.csv")
    assert list(rows[0]) == list(push.COLUMNS)
    for r in rows:
        assert (r["speed_error"] == "") == (r["survived"] == "0")


# --- a plug-in kind (a stand-in for `mismatch`), interrupts ------------------------------


@dataclasses.dataclass(frozen=True)
class ToyParams:
    steps: int = 1
    classes: tuple[float, ...] = (0.0, 0.5, 1.0)


def _toy_trial(p: ToyParams, index: int, seed: int) -> dict:
    x = p.classes[index % len(p.classes)]
    rng = trial_rng(seed, index)
    survived = int(rng.random() >= x)
    return {
        "trial": index,
        "seed": trial_seed(seed, index),
        "class": x,
        "feedback": ("model", "measured")[(index // len(p.classes)) % 2],
        "survived": survived,
        "fall_cause": "" if survived else "toy",
        "speed_error": float(rng.random()) if survived else math.nan,
    }


KIND = Kind(
    name="toy",
    description="a study kind of this test module",
    defaults=ToyParams(),
    trial=_toy_trial,
    columns=("trial", "seed", "class", "feedback", "survived", "fall_cause", "speed_error"),
    x_label="mismatch",
    series="feedback",
)


def test_a_registered_kind_runs_on_the_pool_with_series(tmp_path, monkeypatch):
    monkeypatch.setitem(kinds.KIND_MODULES, "toy", __name__)
    doc = runner.run_study(
        "toy", trials=60, out=tmp_path / "toy", workers=2, seed=3, progress=False
    )
    assert set(doc["series"]) == {"model", "measured"}
    assert sum(b["overall"]["trials"] for b in doc["series"].values()) == 60
    assert doc["series"]["model"]["survival_rate"]["0"] == 1.0
    assert (tmp_path / "toy" / "survival.png").is_file()
    rows = read_trials_csv(tmp_path / "toy" / "trials.csv")
    assert rows == read_trials_csv(tmp_path / "toy" / "trials.csv")
    again = runner.run_study(
        "toy", trials=60, out=tmp_path / "again", workers=1, seed=3, progress=False
    )
    assert again["series"] == doc["series"]
    assert read_trials_csv(tmp_path / "again" / "trials.csv") == rows


def test_interrupt_keeps_the_done_trials_in_partial(tmp_path, monkeypatch):
    monkeypatch.setitem(kinds.KIND_MODULES, "toy", __name__)
    out = tmp_path / "toy"
    runner.run_study("toy", trials=6, out=out, workers=1, progress=False, figures=False)
    before = (out / "trials.csv").read_text()

    def rows(self, module, params, seed, indices):
        for i in indices[:4]:
            yield _toy_trial(params, i, seed)
        raise KeyboardInterrupt

    monkeypatch.setattr(runner.Pool, "rows", rows)
    with pytest.raises(KeyboardInterrupt):
        runner.run_study("toy", trials=50, out=out, workers=1, progress=False)
    assert (out / "trials.csv").read_text() == before
    partial = tmp_path / "toy.partial"
    doc = json.loads((partial / "summary.json").read_text())
    assert doc["trials_completed"] == 4 and "interrupted (Ctrl-C)" in doc["partial"]
    assert len(read_trials_csv(partial / "trials.csv")) == 4


# --- the command line --------------------------------------------------------------------


def _status(argv, capsys) -> tuple[int, str]:
    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code
    return rc, capsys.readouterr().err


@pytest.mark.parametrize(
    "argv",
    [
        ["bogus", "--trials", "4", "--out", "{out}"],
        ["push", "--trials", "0", "--out", "{out}"],
        ["push", "--trials", "4", "--out", "{out}", "--workers", "2", "--scheduler", "tcp://a:1"],
        ["push", "--trials", "4", "--out", "{out}", "--workers", "0"],
        ["push", "--trials", "4", "--out", "{out}", "--steps", "3"],
        ["push", "--trials", "4", "--out", "{out}", "--seed", "-1"],
        ["push", "--trials", "4"],
    ],
    ids=["kind", "trials0", "both", "workers0", "steps", "seed", "no-out"],
)
def test_cli_errors_exit_2_with_one_line(argv, tmp_path, capsys):
    argv = [a.format(out=tmp_path / "o") for a in argv]
    rc, err = _status(argv, capsys)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), err
    assert not (tmp_path / "o").exists()


def test_cli_runs_a_study(built, tmp_path, capsys):
    out = tmp_path / "cli"
    argv = ["push", "--trials", "3", "--out", str(out), "--workers", "1", "--steps", "7"]
    assert main([*argv, "--no-figures", "--quiet"]) == 0
    text = capsys.readouterr().out
    assert "push study: 3 of 3 trials" in text and "results in" in text
    assert len(read_trials_csv(out / "trials.csv")) == 3
    first = (out / "trials.csv").read_text()
    assert main([*argv, "--no-figures", "--quiet"]) == 0  # replaces its earlier result
    assert (out / "trials.csv").read_text() == first


# --- the mismatch kind --------------------------------------------------------------------

MISMATCH = dict(trials=4, seed=5, steps=8, progress=False, figures=False)
"""A small mismatch study: 2 pairs (classes 0 and 5 %), model and measured feedback."""


def test_mismatch_trial_is_pure_and_pairs_share_their_robot(built):
    """A row depends on (params, index, seed) alone; trials 2k and 2k + 1 walk the same
    perturbed plant with feedback model and measured; class 0 is the controller's model."""
    from rabbit.study import mismatch
    from rabbit_codegen.params import plant_param_vector

    p = dataclasses.replace(mismatch.MismatchParams(), steps=8)
    mod = "rabbit.study.mismatch"
    a = kinds.run_trial(mod, p, 6, 3)
    assert json.dumps(a) == json.dumps(kinds.run_trial(mod, p, 6, 3))
    b = kinds.run_trial(mod, p, 7, 3)
    assert (a["feedback"], b["feedback"]) == ("model", "measured")
    assert a["pair"] == b["pair"] == 3 and a["seed"] == b["seed"] == trial_seed(3, 3)
    assert a["class"] == b["class"] == p.magnitudes[3]
    cols = mismatch.PARAM_COLUMNS
    assert [a[c] for c in cols] == [b[c] for c in cols]
    base = plant_param_vector(closed_loop.gait(p.gait).library.params)
    rel = np.array([a[c] for c in cols]) / np.array(base) - 1
    m = p.magnitudes[3] / 100
    assert np.all(np.abs(rel) <= m * np.array([mismatch.SCALES[k] for k in mismatch.KEYS] * 3))
    assert np.any(rel != 0)
    zero = kinds.run_trial(mod, p, 0, 3)
    assert zero["class"] == 0 and [zero[c] for c in cols] == base
    assert zero["survived"] == 1 and zero["speed_error"] < 1e-3
    assert list(a) == list(mismatch.COLUMNS)


def test_mismatch_pool_and_dask_give_the_same_rows(built, tmp_path):
    pytest.importorskip("distributed")
    pool = runner.run_study("mismatch", out=tmp_path / "pool", workers=2, **MISMATCH)
    with local_cluster() as cluster:
        dask = runner.run_study(
            "mismatch", out=tmp_path / "dask", scheduler=cluster.scheduler_address, **MISMATCH
        )
    a = (tmp_path / "pool" / "trials.csv").read_text()
    assert a == (tmp_path / "dask" / "trials.csv").read_text()
    rows = read_trials_csv(tmp_path / "pool" / "trials.csv")
    assert [int(r["trial"]) for r in rows] == list(range(4))
    assert [r["feedback"] for r in rows] == ["model", "measured"] * 2
    assert set(pool["series"]) == {"model", "measured"}
    assert pool["series"] == dask["series"]
    assert pool["speed_error"] == dask["speed_error"]
    assert pool["strict_contact"] == dask["strict_contact"]


@pytest.mark.parametrize("kind", ["push", "mismatch"])
def test_a_trial_the_core_fails_is_an_error_row_with_every_column(monkeypatch, kind):
    """A WalkError in a trial's run is recorded, not fatal: one row with every column of the
    kind, fall_cause "error", nan measurements and the error's text."""
    from rabbit.study import mismatch
    from rabbit.walk import WalkError

    module = {"push": push, "mismatch": mismatch}[kind]

    def fails(*args, **kwargs):
        raise WalkError("the core refused it")

    monkeypatch.setattr(closed_loop, "run", fails)
    params = {"push": push.PushParams, "mismatch": mismatch.MismatchParams}[kind]()
    row = module.trial(params, 1, 7)
    assert list(row) == list(module.COLUMNS)
    assert (row["survived"], row["fall_cause"], row["fall_step"]) == (0, "error", -1)
    assert row["steps_completed"] == 0 and row["fall_detail"] == "the core refused it"
    assert math.isnan(row["speed_error"]) and math.isnan(row["final_speed"])
    assert row["trial"] == 1 and row["seed"] == trial_seed(7, 0)
