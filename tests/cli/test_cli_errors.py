"""Issue 12: one error path for every CLI, atomic result folders, Ctrl-C, strict JSON.

The catalogue: each bad input to `python -m rabbit.simulate`, `python -m rabbit.gait
report|atlas|optimize|export` or `python -m rabbit_codegen` ends with exit status 2 and one line
on stderr that names the problem (no traceback), and an earlier result folder is byte for
byte as it was.
"""

from __future__ import annotations

import hashlib
import json
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from cli_support import run_module

from rabbit._cli import InputError, one_line
from rabbit._cli import run as run_cli

SCENARIO = """name = "t"
gait = "family"
steps = 5
knobs = ["pace"]
{extra}
"""

FILES = {
    "trunc.json": '{"name": "t", "M": 3, "beta": [[0.1, 0.2',
    "shape.json": '{"beta": [[1, 2], [3, 4]]}',
    "nan.json": '{"beta": [[NaN, 1, 2, 3], [1, 2, 3, 4], [1, 2, 3, 4], [1, 2, 3, 4]]}',
    "text.json": '{"beta": [["a", 1, 2, 3], [1, 2, 3, 4], [1, 2, 3, 4], [1, 2, 3, 4]]}',
    "notgait.json": '{"speed": 1.0}',
    "family-bad.json": '{"kind": "family", "members": [{"beta": [[1]]}, {"beta": [[1]]}]}',
    "bad.toml": 'name = "x"\n[demand\n',
    "unsorted.toml": SCENARIO.format(
        extra="[demand]\nkind = 'steps'\ninitial = 1.0\nchanges = [[50, 1.2], [15, 1.8]]"
    ),
    "torso.toml": SCENARIO.format(extra="[high_level]\ntorso_bounds = [2.2, 1.1]"),
    "stepb.toml": SCENARIO.format(extra="[high_level]\nstep_bounds = [0.9, 0.3]"),
    "alpha1.toml": SCENARIO.format(extra="[high_level]\nalpha1 = 1e6"),
    "alpha2.toml": SCENARIO.format(extra="[high_level]\nalpha2 = 20.0"),
    "unknown-key.toml": SCENARIO.format(extra="colour = 'red'"),
    "afile": "not a folder\n",
}

S, G, C = "rabbit.simulate", "rabbit.gait", "rabbit_codegen"
OUT = ["--out", "earlier", "--no-figures"]

CATALOGUE = [
    # (id, module, args, fragments the one line must hold)
    ("out-is-file", S, ["--out", "afile", "--steps", "2"], ["--out afile", "is a file"]),
    ("out-under-file", S, ["--out", "afile/sub", "--steps", "2"], ["afile", "not a folder"]),
    ("out-cwd", S, ["--out", ".", "--steps", "2"], ["--out .", "holds the current folder"]),
    ("out-foreign", S, ["--out", "mine", "--steps", "2"], ["--out mine", "not a result folder"]),
    ("out-unwritable", S, ["--out", "/proc/nosuch/x", "--steps", "2"], ["cannot write"]),
    ("gait-truncated", S, ["--gait", "trunc.json", *OUT], ["trunc.json", "not a valid gait"]),
    ("gait-shape", S, ["--gait", "shape.json", *OUT], ["shape.json", "'beta'", "shape (2, 2)"]),
    ("gait-nan", S, ["--gait", "nan.json", *OUT], ["nan.json", "'beta'", "NaN"]),
    ("gait-text", S, ["--gait", "text.json", *OUT], ["text.json", "'beta'", "numbers"]),
    ("gait-missing", S, ["--gait", "nope.json", *OUT], ["nope.json", "no such file"]),
    ("gait-unknown", S, ["--gait", "nope", *OUT], ["unknown gait 'nope'", "paper"]),
    ("gait-folder", S, ["--gait", "adir.json", *OUT], ["adir.json", "is a folder"]),
    ("gait-not-gait", S, ["--gait", "notgait.json", *OUT], ["notgait.json", "not a gait"]),
    ("family-bad", S, ["--gait", "family-bad.json", *OUT], ["members[0].beta", "shape"]),
    ("gait-single-pace", S, ["--gait", "paper", *OUT], ["'pace' needs a gait family"]),
    ("scenario-folder", S, ["--scenario", "adir", *OUT], ["adir", "is a folder"]),
    ("scenario-missing", S, ["--scenario", "no.toml", *OUT], ["no.toml", "no such file"]),
    ("scenario-unknown", S, ["--scenario", "paper-walk", *OUT], ["unknown scenario"]),
    ("scenario-toml", S, ["--scenario", "bad.toml", *OUT], ["bad.toml", "not valid TOML"]),
    ("scenario-key", S, ["--scenario", "unknown-key.toml", *OUT], ["'colour'", "unknown key"]),
    ("changes-unsorted", S, ["--scenario", "unsorted.toml", *OUT], ["demand.changes", "order"]),
    ("torso-reversed", S, ["--scenario", "torso.toml", *OUT], ["torso_bounds", "low < high"]),
    ("step-reversed", S, ["--scenario", "stepb.toml", *OUT], ["step_bounds", "swap"]),
    ("alpha1-huge", S, ["--scenario", "alpha1.toml", *OUT], ["high_level.alpha1", "(0, 10]"]),
    ("alpha2-large", S, ["--scenario", "alpha2.toml", *OUT], ["high_level.alpha2", "(0, 10]"]),
    (
        "animate-out-of-range",
        S,
        ["--steps", "5", "--animate-steps", "50", "60", "--out", "earlier"],
        ["--animate-steps 50 60", "0..4"],
    ),
    (
        "animate-reversed",
        S,
        ["--steps", "5", "--animate-steps", "4", "1", "--out", "earlier"],
        ["--animate-steps 4 1", "FIRST <= LAST"],
    ),
    (
        "animate-negative",
        S,
        ["--steps", "5", "--animate-steps", "-1", "2", "--out", "earlier"],
        ["--animate-steps -1 2", "0..4"],
    ),
    ("steps-zero", S, ["--steps", "0", *OUT], ["--steps must be >= 1"]),
    ("steps-negative", S, ["--steps", "-3", *OUT], ["--steps must be >= 1"]),
    ("steps-not-int", S, ["--steps", "abc", *OUT], ["--steps", "invalid int"]),
    ("simulate-no-out", S, ["--steps", "2"], ["--out", "required"]),
    ("atlas-n0", G, ["atlas", "--n", "0", "--out", "atl"], ["--n 0", "at least 2"]),
    ("atlas-n1", G, ["atlas", "--n", "1", "--out", "atl"], ["--n 1", "at least 2"]),
    ("atlas-n-3", G, ["atlas", "--n", "-3", "--out", "atl"], ["--n -3", "at least 2"]),
    ("atlas-model", G, ["atlas", "--model", "nosuch", "--out", "atl"], ["unknown model"]),
    ("atlas-out-file", G, ["atlas", "--n", "3", "--out", "afile"], ["--out afile", "is a file"]),
    ("atlas-gait", G, ["atlas", "--gait", "nan.json", "--out", "atl"], ["nan.json", "NaN"]),
    ("export-out-dir", G, ["export", "--out", "adir"], ["--out adir", "is a folder"]),
    ("export-out-proc", G, ["export", "--out", "/proc/x/g.txt"], ["/proc/x", "does not exist"]),
    ("export-truncated", G, ["export", "--gait", "trunc.json"], ["trunc.json", "JSON"]),
    ("export-missing", G, ["export", "--gait", "gone.json"], ["gone.json", "no such file"]),
    ("export-unknown", G, ["export", "--gait", "nope"], ["unknown gait 'nope'"]),
    ("report-nan", G, ["report", "--gait", "nan.json"], ["nan.json", "NaN"]),
    ("report-shape", G, ["report", "--gait", "shape.json"], ["shape.json", "shape"]),
    ("report-model", G, ["report", "--model", "nosuch"], ["unknown model 'nosuch'"]),
    ("report-figure-dir", G, ["report", "--gait", "family", "--figure", "adir"], ["is a folder"]),
    (
        "report-figure-proc",
        G,
        ["report", "--gait", "family", "--figure", "/proc/x/f.png"],
        ["/proc/x", "does not exist"],
    ),
    ("optimize-target", G, ["optimize", "--gait", "nosuch"], ["unknown gait target"]),
    ("optimize-out-file", G, ["optimize", "--gait", "paper", "--out", "afile"], ["is a file"]),
    ("gait-subcommand", G, ["frobnicate"], ["invalid choice: 'frobnicate'"]),
    ("codegen-model", C, ["--model", "nosuch", "--out", "cg"], ["unknown model 'nosuch'"]),
    ("codegen-missing", C, ["--model", "gone.toml", "--out", "cg"], ["gone.toml", "no such"]),
    ("codegen-toml", C, ["--model", "bad.toml", "--out", "cg"], ["bad.toml", "not valid TOML"]),
    ("codegen-out-file", C, ["--out", "afile"], ["--out afile", "is a file"]),
    (
        "codegen-out-proc",
        C,
        ["--out", "/proc/nosuch/cg"],
        ["--out /proc/nosuch/cg", "cannot write"],
    ),
]


def _digest(folder: Path) -> dict:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


def _cli(module: str, args: list[str], cwd: Path, timeout: float = 180):
    return run_module(module, *args, cwd=cwd, timeout=timeout)


@pytest.fixture(scope="module")
def earlier(tmp_path_factory) -> Path:
    """A complete 3-step run (the 'earlier result folder')."""
    root = tmp_path_factory.mktemp("earlier")
    res = _cli(S, ["--steps", "3", "--out", "earlier", "--no-figures", "--quiet"], root)
    assert res.returncode == 0, res.stderr
    return root / "earlier"


@pytest.fixture
def workdir(tmp_path, earlier) -> Path:
    for name, text in FILES.items():
        (tmp_path / name).write_text(text)
    (tmp_path / "adir").mkdir()
    (tmp_path / "adir.json").mkdir()
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "thesis.tex").write_text("keep me")
    shutil.copytree(earlier, tmp_path / "earlier")
    return tmp_path


@pytest.mark.parametrize(
    ("module", "args", "fragments"),
    [c[1:] for c in CATALOGUE],
    ids=[c[0] for c in CATALOGUE],
)
def test_bad_input_gives_one_line_and_status_2(workdir, module, args, fragments):
    before = _digest(workdir / "earlier")
    res = _cli(module, args, workdir)
    assert res.returncode == 2, (res.returncode, res.stderr)
    assert "Traceback" not in res.stderr
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    errors = [line for line in lines if line.startswith("error:")]
    assert len(errors) == 1, res.stderr
    assert all(line.startswith(("error:", "rabbit: warning:")) for line in lines), res.stderr
    for fragment in fragments:
        assert fragment in errors[0], (fragment, errors[0])
    assert _digest(workdir / "earlier") == before
    assert (workdir / "mine" / "thesis.tex").read_text() == "keep me"
    assert not (workdir / "earlier.partial").exists()
    assert sorted(p.name for p in workdir.glob(".earlier*")) == []


def test_catalogue_covers_every_bad_file_and_every_subcommand(capsys):
    """Each bad file of FILES is given to some CLI, each case has its own id, and every
    subcommand of `python -m rabbit.gait` (read from its parser) has a case."""
    from rabbit.gait.__main__ import main as gait_main

    ids = [c[0] for c in CATALOGUE]
    assert len(set(ids)) == len(ids)
    given = {a.split("/")[0] for _, _, args, _ in CATALOGUE for a in args}
    assert set(FILES) <= given, set(FILES) - given
    with pytest.raises(SystemExit):
        gait_main(["--help"])
    usage = capsys.readouterr().out
    subcommands = set(usage[usage.index("{") + 1 : usage.index("}")].split(","))
    covered = {args[0] for _, module, args, _ in CATALOGUE if module == G}
    assert subcommands and subcommands <= covered, subcommands - covered
    assert {module for _, module, _, _ in CATALOGUE} == {S, G, C}


def test_debug_gives_the_traceback(workdir):
    res = _cli(S, ["--gait", "nan.json", *OUT, "--debug"], workdir)
    assert res.returncode == 1 and "Traceback" in res.stderr and "NaN" in res.stderr
    res = _cli(G, ["report", "--gait", "nan.json", "--debug"], workdir)
    assert res.returncode == 1 and "Traceback" in res.stderr


# ---------------------------------------------------------------- Python API


def test_api_accepts_a_str_out_and_refuses_a_file(tmp_path):
    from rabbit.simulate import simulate

    summary = simulate("paper-step", steps=2, out=str(tmp_path / "run"), progress=False,
                       figures=False)  # fmt: skip
    assert summary["steps_completed"] == 2 and (tmp_path / "run" / "columns.json").is_file()
    (tmp_path / "f").write_text("x")
    with pytest.raises(InputError, match="is a file"):
        simulate("paper-step", steps=2, out=str(tmp_path / "f"), progress=False)
    with pytest.raises(InputError, match="FIRST is after LAST"):
        simulate("paper-step", steps=5, out=tmp_path / "a", animation_steps=(4, 1))


def test_api_gait_and_scenario_messages(tmp_path):
    from rabbit.gait import UnknownGaitError, load_gait
    from rabbit.scenario import ScenarioError, load_scenario

    with pytest.raises(UnknownGaitError, match="no such file"):
        load_gait(str(tmp_path / "nope.json"))
    with pytest.raises(ScenarioError, match="is a folder"):
        load_scenario(tmp_path)


def test_build_and_stale_errors_are_one_line_with_the_fix(capsys):
    from rabbit._library import StaleGeneratedCodeError
    from rabbit._native import BuildError

    def build():
        raise BuildError("cc failed:\nfoo.c:1: error: x\nfoo.c:2: error: y")

    assert run_cli(build, debug=False) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "cc failed" in err and "2 more lines" in err and "--debug" in err
    assert "make generate" in one_line(StaleGeneratedCodeError("generated/ is stale"))

    def stale():
        raise StaleGeneratedCodeError("generated/ was generated from another model")

    assert run_cli(stale, debug=False) == 2
    assert capsys.readouterr().err.count("\n") == 1


# ---------------------------------------------------------------- results


def test_disturbance_cut_off_by_steps_is_a_warning(tmp_path):
    res = _cli(
        S,
        ["--scenario", "paper-disturbance", "--steps", "3", "--out", "d", "--no-figures"],
        tmp_path,
    )
    assert res.returncode == 0, res.stderr
    assert "warning:" in res.stderr and "no disturbance is applied" in res.stderr
    summary = json.loads((tmp_path / "d" / "summary.json").read_text())
    assert any("disturbance" in n for n in summary["notes"])
    quiet = _cli(
        S,
        ["--scenario", "paper-disturbance", "--steps", "3", "--out", "d", "--no-figures",
         "--quiet"],
        tmp_path,
    )  # fmt: skip
    assert "no disturbance is applied" in quiet.stderr and "rabbit: step" not in quiet.stderr


def test_a_new_run_replaces_the_folder_whole(tmp_path):
    """Atomic folder: an old folder's figures do not survive a --no-figures run, no
    temporary folder is left beside it, and a failing run leaves it as it was."""
    out = tmp_path / "run"
    out.mkdir()
    (out / "animation.gif").write_bytes(b"GIF89a old")
    (out / "speed.png").write_bytes(b"old")
    (out / "summary.json").write_text("{}")  # an earlier result folder
    res = _cli(S, ["--steps", "2", "--out", "run", "--no-figures", "--quiet"], tmp_path)
    assert res.returncode == 0, res.stderr
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["steps.csv", "trajectory.npz", "summary.json", "columns.json"]
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    before = _digest(out)
    (tmp_path / "nan.json").write_text(FILES["nan.json"])
    res = _cli(S, ["--gait", "nan.json", "--out", "run", "--quiet"], tmp_path)
    assert res.returncode == 2 and _digest(out) == before


def test_files_carry_units_precision_and_provenance(tmp_path):
    import csv

    import numpy as np

    res = _cli(S, ["--steps", "2", "--out", "run", "--no-figures", "--quiet"], tmp_path)
    assert res.returncode == 0, res.stderr
    out = tmp_path / "run"
    columns = json.loads((out / "columns.json").read_text())
    rows = list(csv.DictReader((out / "steps.csv").open()))
    assert set(rows[0]) <= set(columns["steps.csv"])
    assert columns["steps.csv"]["v_actual"]["unit"] == "m/s"
    assert len(rows[0]["t_impact"].replace(".", "")) > 12  # repr, not 10 digits
    with np.load(out / "trajectory.npz") as data:
        names, units = list(data["names"]), list(data["units"])
    assert names[:2] == ["t", "q"] and units[:2] == ["s", "rad"]
    summary = json.loads((out / "summary.json").read_text())
    prov = summary["provenance"]
    assert prov["version"] and prov["command"][:3] == ["python", "-m", "rabbit.simulate"]
    for key in ("model", "gait", "scenario"):
        assert len(prov[key]["sha256"]) == 64, key
    assert "speed_error_rms" in summary and "max_output_error" in summary


def test_summary_of_a_run_that_falls_at_once_is_strict_json(tmp_path):
    (tmp_path / "fall.toml").write_text(
        SCENARIO.format(
            extra="[disturbance]\namplitude = 2000.0\nshare = 1.0\nfirst_step = 0\nn_steps = 5"
        )
    )
    res = _cli(S, ["--scenario", "fall.toml", "--out", "fall", "--no-figures"], tmp_path)
    assert res.returncode == 1, res.stderr
    path = tmp_path / "fall" / "summary.json"
    tool = subprocess.run([sys.executable, "-m", "json.tool", str(path)], capture_output=True)
    assert tool.returncode == 0, tool.stderr
    assert "NaN" not in path.read_text()
    summary = json.loads(path.read_text())
    assert summary["steps_completed"] == 0 and summary["min_normal_force"] is None
    assert "min_normal_force" in summary["null_values"]


def test_sigint_writes_partial_results_and_exits_130(tmp_path, earlier):
    shutil.copytree(earlier, tmp_path / "earlier")
    before = _digest(tmp_path / "earlier")
    proc = subprocess.Popen(
        [sys.executable, "-u", "-m", S, "--steps", "300", "--out", "earlier", "--no-figures"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    seen = []
    for line in proc.stderr:
        seen.append(line)
        if "/300" in line:  # the first progress line
            proc.send_signal(signal.SIGINT)
            break
    _, rest = proc.communicate(timeout=120)
    err = "".join(seen) + rest
    assert proc.returncode == 130, err
    assert "Traceback" not in err and "interrupted after" in err and "earlier.partial" in err
    assert _digest(tmp_path / "earlier") == before
    partial = tmp_path / "earlier.partial"
    summary = json.loads((partial / "summary.json").read_text())
    assert summary["partial"].startswith("interrupted (Ctrl-C)")
    assert 10 <= summary["steps_completed"] < 300
    assert (partial / "steps.csv").is_file() and (partial / "trajectory.npz").is_file()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["earlier", "earlier.partial"]
    # a later complete run removes the stale partial folder
    res = _cli(S, ["--steps", "2", "--out", "earlier", "--no-figures", "--quiet"], tmp_path)
    assert res.returncode == 0 and not partial.exists()


def test_failed_figures_leave_the_earlier_folder_and_write_partial(tmp_path, earlier, monkeypatch):
    from rabbit import viz
    from rabbit.simulate import simulate

    out = tmp_path / "earlier"
    shutil.copytree(earlier, out)
    before = _digest(out)

    def broken(folder):
        raise RuntimeError("no display")

    monkeypatch.setattr(viz, "plot_all", broken)
    with pytest.raises(RuntimeError, match="no display"):
        simulate("paper-step", steps=2, out=out, progress=False)
    assert _digest(out) == before
    summary = json.loads((tmp_path / "earlier.partial" / "summary.json").read_text())
    assert "figures failed" in summary["partial"] and summary["steps_completed"] == 2
    assert sorted(p.name for p in tmp_path.iterdir()) == ["earlier", "earlier.partial"]


def test_write_all_replaces_the_folder_only_when_complete(tmp_path, monkeypatch):
    from rabbit import results
    from rabbit.simulate import simulate

    out = tmp_path / "run"
    simulate("paper-step", steps=2, out=out, progress=False, figures=False)
    (out / "stale.png").write_bytes(b"old")
    before = _digest(out)

    def broken(rows, path):
        raise OSError(28, "No space left on device", str(path))

    monkeypatch.setattr(results.files, "write_steps_csv", broken)
    res = results.RunResults(
        scenario="x",
        gait="g",
        knobs=("pace",),
        steps=[],
        trajectory={"u": [], "y_norm": []},
        reachable={},
        fall=None,
        wall_time=0.0,
        simulated_time=0.0,
        demand_kind="steps",
    )
    with pytest.raises(OSError, match="No space"):
        results.write_all(res, str(out))
    assert _digest(out) == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]
    monkeypatch.undo()
    results.write_all(res, out)
    assert not (out / "stale.png").exists() and (out / "summary.json").is_file()


def test_a_long_run_says_its_length_at_the_start(tmp_path):
    proc = subprocess.Popen(
        [sys.executable, "-u", "-m", S, "--steps", "600", "--out", "long", "--no-figures"],
        cwd=tmp_path,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    seen = []
    for line in proc.stderr:
        seen.append(line)
        if "long run" in line:
            proc.send_signal(signal.SIGINT)
            break
    proc.communicate(timeout=120)
    text = "".join(seen)
    assert "600 steps, about" in text and "s of simulated time" in text
    assert proc.returncode == 130


def test_notes_name_saturation_and_the_start_gap(tmp_path, capsys):
    from rabbit.scenario import Demand, Scenario
    from rabbit.simulate import simulate

    sc = Scenario(
        name="far",
        gait="family",
        knobs=("pace",),
        steps=4,
        demand=Demand(kind="steps", initial=1.3, changes=((1, 10.0),)),
    )
    summary = simulate(sc, out=tmp_path / "far", progress=False, figures=False)
    notes = " | ".join(summary["notes"])
    assert "steps saturated" in notes and "demand starts at 1.300 m/s" in notes
    assert "warning:" in capsys.readouterr().err  # progress=False keeps the warnings
    saved = json.loads((tmp_path / "far" / "summary.json").read_text())
    assert saved["notes"] == summary["notes"]


def test_run_warnings_for_a_disturbance_cut_off_by_steps():
    from rabbit.scenario import load_scenario, run_notes, run_warnings

    sc = load_scenario("paper-disturbance")  # disturbance in steps 30-49
    assert run_warnings(sc, 90) == []
    (cut,) = run_warnings(sc, 40)
    assert "cut off by --steps 40" in cut and "10 of its 20 steps" in cut and "--steps 50" in cut
    (none,) = run_warnings(sc, 20)
    assert "no disturbance is applied" in none
    assert run_notes(load_scenario("paper-step"), 110) == []
    assert "[80]" in run_notes(load_scenario("paper-step"), 60)[0]
