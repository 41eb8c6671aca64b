"""Issue 21: nothing hangs, nothing crashes, nothing is lost.

A damaged cached library is rebuilt (never handed to dlopen), SIGTERM stops a simulation or
a study like Ctrl-C (exit 143, partial results) and leaves no pool worker behind, a
--scheduler that does not answer times out, and absurd configurations are refused before
any work starts (exit 2, one line).
"""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from cli_support import run_module

from rabbit import _native

TINY_C = "double rabbit_tiny(double x) { return 2.0 * x + 1.0; }\n"

LOAD_TINY = """
import ctypes, sys
from pathlib import Path
from rabbit._native import build_library, find_compiler
path = build_library(Path(sys.argv[1]), Path(sys.argv[2]), find_compiler(), verbose=False)
lib = ctypes.CDLL(str(path))
lib.rabbit_tiny.restype = ctypes.c_double
lib.rabbit_tiny.argtypes = [ctypes.c_double]
print(lib.rabbit_tiny(20.0), path)
"""


def _tiny(tmp_path: Path) -> tuple[Path, Path]:
    """A generated folder with one tiny kernel, and a stand-in core folder beside it (every
    library is its generated kernels plus the core: RABBIT_CORE_DIR points at the stand-in)."""
    gen, cache, core = tmp_path / "gen", tmp_path / "cache", tmp_path / "core"
    gen.mkdir()
    core.mkdir()
    (gen / "rabbit_tiny.c").write_text(TINY_C)
    (core / "rabbit_walk_stub.c").write_text("int rabbit_walk_stub(void) { return 0; }\n")
    return gen, cache


def _load_in_subprocess(gen: Path, cache: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "RABBIT_CORE_DIR": str(gen.parent / "core")}
    return subprocess.run(
        [sys.executable, "-c", LOAD_TINY, str(gen), str(cache)],
        capture_output=True,
        text=True,
        timeout=120,
        env=env,
    )


needs_cc = pytest.mark.skipif(_native.find_compiler() is None, reason="needs a C compiler")


@needs_cc
@pytest.mark.parametrize("damage", ["truncate", "garbage", "foreign", "no-sidecar", "sidecar"])
def test_damaged_cached_library_is_rebuilt_not_loaded(tmp_path, damage):
    gen, cache = _tiny(tmp_path)
    first = _load_in_subprocess(gen, cache)
    assert first.returncode == 0, first.stderr
    value, where = first.stdout.split()
    assert float(value) == 41.0
    lib = Path(where)
    record = _native.sidecar(lib)
    built = json.loads(record.read_text())
    assert built["size"] == lib.stat().st_size
    if damage == "truncate":  # a cut file: dlopen of it used to end in SIGBUS
        with open(lib, "r+b") as f:
            f.truncate(built["size"] // 3)
    elif damage == "garbage":  # same size, other bytes
        data = bytearray(lib.read_bytes())
        data[len(data) // 2 : len(data) // 2 + 64] = b"\xff" * 64
        lib.write_bytes(bytes(data))
    elif damage == "foreign":  # another file put in its place
        lib.write_bytes(b"\x7fELF not really a library")
    elif damage == "no-sidecar":
        record.unlink()
    else:
        record.write_text("{not json")
    again = _load_in_subprocess(gen, cache)
    assert again.returncode == 0, (again.returncode, again.stderr)  # no signal exit
    assert float(again.stdout.split()[0]) == 41.0
    assert "rebuilding it" in again.stderr
    assert json.loads(record.read_text())["size"] == lib.stat().st_size
    assert _native.verify(lib) is None
    assert not [p for p in lib.parent.iterdir() if p.name.startswith("tmp")]  # no leftovers


@needs_cc
def test_intact_cached_library_is_not_rebuilt(tmp_path):
    gen, cache = _tiny(tmp_path)
    assert _load_in_subprocess(gen, cache).returncode == 0
    lib = next((cache / "lib").glob("*/librabbit.*[!6]"))
    stamp = lib.stat().st_mtime_ns, lib.stat().st_ino
    again = _load_in_subprocess(gen, cache)
    assert again.returncode == 0 and "rebuilding" not in again.stderr
    assert (lib.stat().st_mtime_ns, lib.stat().st_ino) == stamp


def test_verify_names_the_problem(tmp_path):
    lib = tmp_path / "librabbit.so"
    assert _native.verify(lib) == "is missing"
    lib.write_bytes(b"abc")
    assert "no size/sha256 record" in _native.verify(lib)
    _native.sidecar(lib).write_text(json.dumps({"size": 3, "sha256": "0" * 64}))
    assert "sha256 differs" in _native.verify(lib)
    _native.sidecar(lib).write_text(json.dumps({"size": 4, "sha256": "0" * 64}))
    assert "size 3 bytes, built 4" in _native.verify(lib)
    size, digest = _native.file_digest(lib)
    _native.sidecar(lib).write_text(json.dumps({"size": size, "sha256": digest}))
    assert _native.verify(lib) is None


# --- signals ---------------------------------------------------------------------------

psutil = pytest.importorskip("psutil")


def _start(args: list[str], tmp_path: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
    )


def _workers(proc: subprocess.Popen, n: int, timeout: float = 120.0) -> list:
    """The pool's worker processes of `proc`, once n of them run (spawned interpreters)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        kids = [
            c
            for c in psutil.Process(proc.pid).children(recursive=True)
            if "spawn_main" in " ".join(c.cmdline())
        ]
        if len(kids) >= n:
            return kids
        time.sleep(0.2)
    raise AssertionError("the pool workers did not start")


def _gone(procs, timeout: float = 10.0) -> list:
    _, alive = psutil.wait_procs(procs, timeout=timeout)
    return alive


STUDY = ["rabbit.study", "push", "--trials", "3000", "--workers", "2", "--no-figures"]


@pytest.mark.parametrize("sig, status", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_stops_a_study_keeps_partial_and_its_workers(tmp_path, sig, status):
    out = tmp_path / "st"
    proc = _start([*STUDY, "--out", str(out)], tmp_path)
    workers = _workers(proc, 2)
    line = ""
    while "/3000 trials," not in line:  # the first progress line: 300 trials are done
        line = proc.stderr.readline()
        assert line or proc.poll() is None, proc.communicate()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == status, err
    why = "terminated (SIGTERM)" if sig == signal.SIGTERM else "interrupted (Ctrl-C)"
    summary = json.loads((tmp_path / "st.partial" / "summary.json").read_text())
    assert why in summary["partial"]
    assert 300 <= summary["trials_completed"] < 3000
    lines = (tmp_path / "st.partial" / "trials.csv").read_text().splitlines()
    assert len(lines) == summary["trials_completed"] + 1
    assert not out.exists()
    assert not _gone(workers), "pool workers outlived the study"
    assert "Traceback" not in err


def test_pool_workers_die_with_a_killed_parent(tmp_path):
    """SIGKILL leaves the parent no chance to clean up: PR_SET_PDEATHSIG ends the workers."""
    if not sys.platform.startswith("linux"):
        pytest.skip("PR_SET_PDEATHSIG is Linux's")
    proc = _start([*STUDY, "--quiet", "--out", str(tmp_path / "st")], tmp_path)
    workers = _workers(proc, 2)
    proc.kill()
    proc.communicate(timeout=30)
    assert not _gone(workers), "pool workers outlived their killed parent"


def test_sigterm_stops_a_simulation_like_ctrl_c(tmp_path):
    out = tmp_path / "run"
    proc = _start(
        ["rabbit.simulate", "--steps", "20000", "--max-memory", "20", "--no-figures", "--quiet"]
        + ["--out", str(out)],
        tmp_path,
    )
    # the long-run line comes just before the loop starts (also with --quiet)
    line = ""
    while "a long run" not in line:
        line = proc.stderr.readline()
        assert line or proc.poll() is None, proc.communicate()
    time.sleep(1.5)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143, err
    summary = json.loads((tmp_path / "run.partial" / "summary.json").read_text())
    assert summary["partial"].startswith("terminated (SIGTERM) after ")
    assert not out.exists()
    assert "Traceback" not in err


# --- a --scheduler that is not a Dask scheduler -----------------------------------------


@pytest.fixture
def silent_port():
    """A TCP port on 127.0.0.1 that accepts connections and never says anything."""
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)
    server.settimeout(0.2)
    held: list[socket.socket] = []
    done = threading.Event()

    def accept():
        while not done.is_set():
            try:
                held.append(server.accept()[0])
            except TimeoutError:
                continue
            except OSError:
                return

    threading.Thread(target=accept, daemon=True).start()
    yield server.getsockname()[1]
    done.set()
    server.close()
    for c in held:
        c.close()


def test_silent_scheduler_times_out_with_one_line(tmp_path, silent_port):
    pytest.importorskip("distributed")
    from rabbit.study.executors import CONNECT_TIMEOUT

    start = time.monotonic()
    proc = subprocess.run(
        [sys.executable, "-m", "rabbit.study", "push", "--trials", "4", "--quiet"]
        + ["--scheduler", f"tcp://127.0.0.1:{silent_port}", "--out", str(tmp_path / "d")],
        capture_output=True,
        text=True,
        timeout=CONNECT_TIMEOUT + 50,
    )
    elapsed = time.monotonic() - start
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "no Dask scheduler answered within 10 s" in lines[0]
    assert CONNECT_TIMEOUT <= elapsed < CONNECT_TIMEOUT + 30
    assert not (tmp_path / "d").exists()


def test_refused_scheduler_is_one_line(silent_port):
    pytest.importorskip("distributed")
    from rabbit._cli import InputError
    from rabbit.study.executors import Dask

    probe = socket.socket()
    probe.bind(("127.0.0.1", 0))
    free = probe.getsockname()[1]
    probe.close()  # nothing listens on `free` now
    start = time.monotonic()
    with pytest.raises(InputError, match="cannot reach the Dask scheduler"):
        Dask(f"tcp://127.0.0.1:{free}", timeout=2.0)
    with pytest.raises(InputError, match="no Dask scheduler answered within 2 s"):
        Dask(f"tcp://127.0.0.1:{silent_port}", timeout=2.0)
    assert time.monotonic() - start < 15


# --- bounds checked before work starts --------------------------------------------------

SCENARIO = 'name = "t"\ngait = "family"\nsteps = {steps}\nknobs = ["pace"]\n{extra}\n'


def _cli(module: str, args: list[str], cwd: Path, timeout: float = 120):
    start = time.monotonic()
    proc = run_module(module, *args, cwd=cwd, timeout=timeout)
    return proc, time.monotonic() - start


@pytest.mark.parametrize(
    "steps, extra, words",
    [
        (5, "[low_level]\ndt = 1e-9", "'low_level.dt': must be in [1e-05, 0.01] s"),
        (1000000000, "", "'steps': must be in [1, 1e+06] steps, got 1e+09"),
        (5, "[low_level]\nsubsteps = 100", "'low_level.substeps': must be in [1, 16]"),
        (5, "[high_level]\nsaturation_bisections = 1000", "saturation_bisections': must be in"),
        (5, "[high_level]\nupdate_period = 50.0", "'high_level.update_period': must be in"),
        (5, "[plant]\ntorque_limit = 1e7", "'plant.torque_limit': must be in [0, 10000]"),
        (5, "[demand]\nperiod = 1e12\nkind = 'sine'", "'demand.period': must be in"),
        (900000, "", "needs about"),  # within the range, beyond the 8 GB budget
    ],
)
def test_absurd_configuration_is_refused_before_it_runs(tmp_path, steps, extra, words):
    (tmp_path / "s.toml").write_text(SCENARIO.format(steps=steps, extra=extra))
    proc, elapsed = _cli(
        "rabbit.simulate", ["--scenario", "s.toml", "--out", "o", "--no-figures"], tmp_path
    )
    assert proc.returncode == 2, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and words in errors[0], proc.stderr
    assert "Traceback" not in proc.stderr
    # refused up front (the first run of a session may build the library first)
    assert "a long run" not in proc.stderr and elapsed < 300
    assert not (tmp_path / "o").exists() and not (tmp_path / "o.partial").exists()


def test_memory_budget_is_the_option_or_the_environment(tmp_path):
    from rabbit._cli import InputError
    from rabbit.sim import budget

    est = budget.check_run(10_000, 0.3, 1e-3)  # the 10,000-step paper-step run fits
    assert est.ticks == pytest.approx(3e6) and est.memory < 8e9
    with pytest.raises(InputError, match="beyond the memory budget of 1 GB; give at most"):
        budget.check_run(10_000, 0.3, 1e-3, budget=1e9)
    with pytest.raises(InputError, match=r"--max-memory must be in \[0.1, 10000\] GB"):
        budget.max_memory(0.0)
    os.environ["RABBIT_MAX_MEMORY"] = "0.5"
    try:
        assert budget.max_memory() == 0.5e9
        with pytest.raises(InputError, match="beyond the memory budget of 0.5 GB"):
            budget.check_run(1000, 0.3, 1e-3)
    finally:
        del os.environ["RABBIT_MAX_MEMORY"]
    assert budget.max_memory() == budget.DEFAULT_MAX_MEMORY_GB * 1e9


@pytest.mark.parametrize(
    "args, words",
    [
        (["--trials", "2000000"], "--trials 2000000: more than 1000000 trials"),
        (["--trials", "900000", "--max-memory", "1"], "beyond the memory budget of 1 GB"),
        (["--trials", "10", "--steps", "5000000"], "--steps 5000000: more than 1000000 steps"),
        (["--trials", "10", "--max-memory", "-3"], "--max-memory must be in"),
    ],
)
def test_study_beyond_its_bounds_is_refused(tmp_path, args, words):
    proc, elapsed = _cli("rabbit.study", ["push", *args, "--out", "s", "--quiet"], tmp_path)
    assert proc.returncode == 2, proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and words in lines[0], proc.stderr
    assert elapsed < 60 and not (tmp_path / "s").exists()


def test_memory_limit_of_the_simulate_option(tmp_path):
    proc, _ = _cli(
        "rabbit.simulate",
        ["--steps", "10000", "--max-memory", "1", "--out", "o", "--no-figures"],
        tmp_path,
    )
    assert proc.returncode == 2, proc.stderr
    assert "beyond the memory budget of 1 GB" in proc.stderr


# --- a diverged MuJoCo state ------------------------------------------------------------


def test_diverged_mujoco_state_is_reported_as_diverged(monkeypatch, capfd):
    mujoco = pytest.importorskip("mujoco")
    from rabbit.simulate import simulate

    real_step = mujoco.mj_step
    calls = [0]

    def unstable_step(m, d):  # blows up 0.05 s in: MuJoCo warns and resets its state
        calls[0] += 1
        if calls[0] == 500:
            d.qvel[:] = 1e30
        real_step(m, d)

    monkeypatch.setattr(mujoco, "mj_step", unstable_step)
    # the Python loop: it is the one that steps through mujoco.mj_step (the C loop calls
    # MuJoCo's C library; tests/closed_loop/test_mujoco_cloop.py makes that one diverge)
    monkeypatch.setenv("RABBIT_MUJOCO_LOOP", "python")
    summary = simulate("paper-step", steps=3, plant="mujoco", progress=False, figures=False)
    assert summary["fell"] and summary["fall"]["cause"] == "diverged", summary["fall"]
    notes = " ".join(summary["notes"])
    assert "MuJoCo warned: Nan, Inf or huge value" in notes
    assert "WARNING" not in capfd.readouterr().err  # captured, not printed by MuJoCo


# --- errors: exit 2 and one line ---------------------------------------------------------


def _beta(m: int):
    import numpy as np

    return (np.tile(np.linspace(0.1, 0.5, m + 1), (4, 1)) + np.arange(4)[:, None]).tolist()


def _paper() -> dict:
    return json.loads((Path(__file__).resolve().parents[2] / "rabbit/gaits/paper.json").read_text())


def _gait_files() -> dict:
    paper = _paper()
    beta = paper["beta"]
    degenerate = [row[:] for row in beta]
    degenerate[3][-1] = degenerate[3][0]
    reversed_torso = [row[:] for row in beta]
    reversed_torso[3] = reversed_torso[3][::-1]
    flat = [[0.0] * len(beta[0]) for _ in range(3)] + [
        [i / (len(beta[0]) - 1) for i in range(len(beta[0]))]
    ]
    return {
        "m4": ({"beta": _beta(4)}, "no generated gait functions for M = 4"),
        "m40": ({"beta": _beta(40)}, "no generated gait functions for M = 40"),
        "degenerate": ({"beta": degenerate}, "theta- = beta[3, 0] equals theta+"),
        "no-orbit": ({"beta": reversed_torso}, "no periodic orbit (dtheta/dt reaches zero"),
        "flat": ({"beta": flat}, "no periodic orbit"),
        "m-key": ({"M": 7, "beta": beta}, "its key 'M' = 7 does not match its beta"),
        "family-m4": (
            {"kind": "family", "members": [{"beta": _beta(4)}, {"beta": _beta(4)}]},
            "no generated family functions for M = 4",
        ),
    }


TORSO = 'name = "t"\ngait = "paper"\nsteps = 3\nknobs = ["torso"]\n'


@pytest.mark.parametrize("name", list(_gait_files()))
def test_every_bad_gait_file_is_one_line_and_status_2(tmp_path, name):
    data, words = _gait_files()[name]
    (tmp_path / f"{name}.json").write_text(json.dumps({"name": name, **data}))
    (tmp_path / "torso.toml").write_text(TORSO)
    scenario = "paper-step" if name.startswith("family") else "torso.toml"
    for module, args in (
        ("rabbit.simulate", ["--scenario", scenario, "--out", "o", "--no-figures"]),
        ("rabbit.gait", ["report"]),
    ):
        proc, _ = _cli(module, [*args, "--gait", f"{name}.json"], tmp_path)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2, (module, proc.stderr)
        errors = [line for line in lines if line.startswith("error:")]
        assert len(errors) == 1 and words in errors[0] and f"{name}.json" in errors[0], lines
        assert "Traceback" not in proc.stderr and "internal error" not in proc.stderr
    assert not (tmp_path / "o").exists()


def test_the_rabbit_command_without_or_with_an_unknown_command(tmp_path):
    bare = subprocess.run(
        [sys.executable, "-m", "rabbit.cli"], capture_output=True, text=True, timeout=60
    )
    assert bare.returncode == 2 and bare.stderr.startswith("usage: rabbit COMMAND")
    assert bare.stdout == ""
    unknown = subprocess.run(
        [sys.executable, "-m", "rabbit.cli", "nosuch"], capture_output=True, text=True, timeout=60
    )
    assert unknown.returncode == 2
    assert unknown.stderr.strip().splitlines() == [
        "error: rabbit: unknown command 'nosuch'; the commands are simulate, gait, study, "
        "mjcf (see rabbit --help)"
    ]
    helped = subprocess.run(
        [sys.executable, "-m", "rabbit.cli", "--help"], capture_output=True, text=True, timeout=60
    )
    assert helped.returncode == 0 and helped.stdout.startswith("usage: rabbit COMMAND")


def test_out_file_under_a_file_names_the_file(tmp_path):
    from rabbit._cli import InputError, out_file

    (tmp_path / "afile").write_text("x")
    with pytest.raises(InputError, match=r"afile is a file, not a folder") as info:
        out_file(tmp_path / "afile" / "sub" / "x.json")
    assert "does not exist" not in str(info.value)
    with pytest.raises(InputError, match="does not exist; create it first"):
        out_file(tmp_path / "nofolder" / "x.json")


def test_export_inside_the_replaced_folder_is_refused(tmp_path):
    (tmp_path / "D").mkdir()
    (tmp_path / "D" / "summary.json").write_text("{}")  # an earlier result folder
    for export in ("D/x.run", "D.partial/x.run", "D/sub/x.run"):
        proc, _ = _cli(
            "rabbit.simulate",
            ["--out", "D", "--export-c", export, "--steps", "3", "--no-figures"],
            tmp_path,
        )
        assert proc.returncode == 2, proc.stderr
        assert "is inside the result folder" in proc.stderr and "write it elsewhere" in proc.stderr
        assert sorted(p.name for p in (tmp_path / "D").iterdir()) == ["summary.json"]
    ok, _ = _cli(
        "rabbit.simulate",
        ["--out", "D", "--export-c", "x.run", "--steps", "3", "--no-figures"],
        tmp_path,
    )
    assert ok.returncode == 0, ok.stderr
    assert (tmp_path / "x.run").read_text().startswith("steps 3\n")
    assert (tmp_path / "D" / "summary.json").stat().st_size > 2


def test_a_failed_atlas_leaves_no_folder(tmp_path, monkeypatch):
    from rabbit.gait import Gait, atlas

    def broken_plot(*a, **k):
        raise RuntimeError("the figure failed")

    monkeypatch.setattr(atlas, "plot", broken_plot)
    out = tmp_path / "atlas"
    with pytest.raises(RuntimeError, match="the figure failed"):
        atlas.run_atlas(Gait.load("paper"), out, n=2)
    assert not out.exists()
    assert [p.name for p in tmp_path.iterdir()] == []  # no staging folder left either


def test_library_warnings_are_one_line(capsys):
    import warnings

    import numpy as np

    from rabbit._cli import run

    def body():
        with warnings.catch_warnings():
            warnings.simplefilter("always")
            np.log(np.zeros(1))  # RuntimeWarning: divide by zero
        return 0

    assert run(body, debug=False) == 0
    err = [line for line in capsys.readouterr().err.splitlines() if line]
    assert len(err) == 1, err
    assert err[0].startswith("rabbit: warning: RuntimeWarning: divide by zero")
