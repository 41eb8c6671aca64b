"""generated/ as an embeddable C library (docs/embedding.md): strict build from a copy of
generated/ and examples/ alone; the C example (examples/walker.c, the C core alone) against
`python -m rabbit.simulate` per step; two walkers in one process.

The library is built once per module with `make` (-O2 plus -Werror). The C example runs the
configuration Python exports (`--export-c`) in the same C core that rabbit.simulate drives,
so the per-step results must agree to the last bit (the test allows 1e-12 relative).
"""

from __future__ import annotations

import csv
import ctypes
import json
import re
import shutil
import subprocess
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from conftest import GENERATED_DIR, REPO_ROOT, requires_gcc

from rabbit import walk_config
from rabbit._library import load_library
from rabbit.sim.options import PAPER_GAINS, HybridOptions
from rabbit.simulate import simulate
from rabbit.walk import Config, Core, Walker

pytestmark = [
    requires_gcc,
    pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed"),
]

STRICT_CFLAGS = "-O2 -std=c99 -Wall -Wextra -pedantic -Werror"
SCENARIOS = ("paper-step", "paper-disturbance")
PROGRAMS = ("walker", "two_walkers", "timing", "live_demand")
COLUMNS = (
    "step",
    "t_impact",
    "v_actual",
    "v_desired",
    "v_recommended",
    "pace",
    "torso",
    "step_length_c",
    "saturated",
)


@dataclass
class Build:
    root: Path
    generated: Path
    examples: Path
    log: str

    def program(self, name: str) -> Path:
        return self.examples / "build" / name

    def run_file(self, name: str) -> Path:
        return self.root / f"{name}.run"

    def steps_csv(self, name: str) -> Path:
        return self.root / name / "steps.csv"


def _run(cmd, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, **kw)


@pytest.fixture(scope="module")
def build(tmp_path_factory) -> Build:
    """Copies of generated/, core/ and examples/ (nothing else), built with make, warnings =
    errors."""
    root = tmp_path_factory.mktemp("embedding")
    gen, ex = root / "generated", root / "examples"
    ignore = shutil.ignore_patterns("build")
    shutil.copytree(GENERATED_DIR, gen, ignore=ignore)
    shutil.copytree(REPO_ROOT / "core", root / "core", ignore=ignore)
    shutil.copytree(REPO_ROOT / "examples", ex, ignore=ignore)
    log = []
    for cmd in (
        ["make", "-C", str(gen), "-j2", f"CFLAGS={STRICT_CFLAGS}"],
        ["make", "-C", str(ex), "-j2", f"CFLAGS={STRICT_CFLAGS}"],
    ):
        proc = _run(cmd)
        assert proc.returncode == 0, f"{' '.join(cmd)}\n{proc.stdout}{proc.stderr}"
        log.append(proc.stdout + proc.stderr)
    for name in SCENARIOS:
        simulate(
            name,
            out=root / name,
            progress=False,
            figures=False,
            export_c=root / f"{name}.run",
        )
    return Build(root, gen, ex, "\n".join(log))


def test_library_and_examples_build_warning_free(build):
    assert "warning" not in build.log.lower(), build.log
    for path in (
        build.generated / "build" / "librabbit.a",
        build.generated / "build" / "librabbit.so",
        *(build.program(p) for p in PROGRAMS),
    ):
        assert path.is_file(), path
    assert "-Wl,-Bsymbolic" in build.log and "-fPIC" in build.log


@pytest.mark.skipif(shutil.which("nm") is None, reason="nm (binutils) is not installed")
def test_library_has_no_globals_and_only_prefixed_exports(build):
    objects = sorted((build.generated / "build").glob("*.o"))
    core_units = sorted((REPO_ROOT / "core").glob("rabbit_*.c"))
    assert len(objects) == 4 + len(core_units)  # model, gait, control, plant kernels + the core
    proc = _run(["nm", *map(str, objects)], check=True)
    mutable = [line for line in proc.stdout.splitlines() if re.search(r" [bBdDcC] ", line)]
    assert not mutable, f"writable data in the generated objects: {mutable}"
    proc = _run(["nm", "-D", "--defined-only", str(build.generated / "build" / "librabbit.so")])
    exported = [line.split()[-1] for line in proc.stdout.splitlines() if line.strip()]
    assert exported and all(name.startswith("rabbit_") for name in exported), [
        n for n in exported if not n.startswith("rabbit_")
    ][:10]


def test_introspection_functions_are_exported_as_documented(build):
    """rabbit.h documents CasADi's undeclared n_in, name_in and sparsity_in of each function:
    they exist in librabbit.so, name the manifest's ports and give dense patterns."""
    lib = ctypes.CDLL(str(build.generated / "build" / "librabbit.so"))
    manifest = json.loads((GENERATED_DIR / "manifest.json").read_text())
    ll = ctypes.c_longlong
    for name in ("rabbit_mass_matrix", "rabbit_impact_map", "rabbit_gait_m5_speed"):
        n_in = getattr(lib, f"{name}_n_in")
        n_in.restype = ll
        name_in = getattr(lib, f"{name}_name_in")
        name_in.restype, name_in.argtypes = ctypes.c_char_p, [ll]
        sparsity = getattr(lib, f"{name}_sparsity_in")
        sparsity.restype, sparsity.argtypes = ctypes.POINTER(ll), [ll]
        ports = manifest["functions"][name]["inputs"]
        assert n_in() == len(ports)
        for i, port in enumerate(ports):
            assert name_in(i).decode() == port["name"]
            pattern = sparsity(i)
            assert (pattern[0], pattern[1], pattern[2]) == (port["rows"], port["cols"], 1)


def test_umbrella_header_documents_and_sizes_the_api():
    header = (GENERATED_DIR / "rabbit.h").read_text()
    manifest = json.loads((GENERATED_DIR / "manifest.json").read_text())
    for module in ("rabbit_model.h", "rabbit_gait.h", "rabbit_control.h"):
        assert f'#include "{module}"' in header
    for topic in ("CONVENTIONS", "CALLING CONVENTION", "DATA LAYOUTS", "HOW TO WALK"):
        assert topic in header
    assert manifest["codegen_sha256"][:16] in header.splitlines()[2]
    assert f'RABBIT_CODEGEN_SHA256 "{manifest["codegen_sha256"]}"' in header

    def macro(name: str) -> str:
        match = re.search(rf"#define {name} ((?:[^\n]*\\\n)*[^\n]*)", header)
        assert match, name
        return match.group(1).replace("\\\n", " ")

    entries = manifest["functions"].values()
    for key in ("arg", "res", "iw", "w"):
        assert int(macro(f"RABBIT_SZ_{key.upper()}_MAX")) == max(e[f"sz_{key}"] for e in entries)
    gains = [float(v) for v in re.findall(r"[\d.]+", macro("RABBIT_PAPER_GAINS"))]
    np.testing.assert_array_equal(gains, PAPER_GAINS.as_vector())
    assert float(macro("RABBIT_DEFAULT_EPS")) == HybridOptions().eps


def test_minimal_docs_example_runs(build, tmp_path):
    """The first C block of docs/embedding.md, against the Python binding."""
    docs = (REPO_ROOT / "docs" / "embedding.md").read_text()
    source = re.search(r"```c\n(.*?)```", docs, re.S).group(1)
    (tmp_path / "mass.c").write_text(source)
    exe = tmp_path / "mass"
    cmd = ["gcc", *STRICT_CFLAGS.split(), f"-I{build.generated}", "mass.c"]
    cmd += [str(build.generated / "build" / "librabbit.a"), "-lm", "-o", str(exe)]
    proc = _run(cmd, cwd=tmp_path)
    assert proc.returncode == 0 and not proc.stderr, proc.stdout + proc.stderr
    D = np.loadtxt(_run([str(exe)], check=True).stdout.splitlines())
    q = np.array([1.85, 1.95, 1.65, 1.25, 1.05])
    np.testing.assert_array_equal(D, load_library()["rabbit_mass_matrix"](q)[0])


def _c_steps(build, name: str) -> tuple[np.ndarray, str]:
    proc = _run([str(build.program("walker")), str(build.run_file(name))])
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = [line.split() for line in proc.stdout.splitlines() if not line.startswith("#")]
    return np.array(rows, dtype=float), proc.stdout


@pytest.mark.parametrize("name", SCENARIOS)
def test_c_example_equals_python_per_step(build, name):
    """The C example on the exported run == steps.csv of the same Python run, per step,
    critic and saturation included."""
    c, text = _c_steps(build, name)
    with build.steps_csv(name).open() as fh:
        rows = list(csv.DictReader(fh))
    py = np.array([[float(r[k]) for k in COLUMNS] for r in rows])
    assert c.shape == py.shape and len(py) > 50
    assert text.splitlines()[-len(py) - 1].startswith("# step t_impact v_actual")
    np.testing.assert_allclose(c, py, rtol=1e-12, atol=0)
    if name == "paper-step":  # the top demand (2.0 m/s) is beyond the range: saturation
        assert py[:, -1].sum() >= 20
    # the critic moved alpha in the disturbance run, and the C steps show the same
    alphas = np.array([float(r["alpha1"]) for r in rows])
    assert name != "paper-disturbance" or alphas.min() < 0.3


DEMAND_TABLE = (  # t [s], v [m/s], dv [m/s^2]: steps, a ramp with its rate, a drop
    (0.0, 1.0, 0.0),
    (2.5, 1.2, 0.1),
    (3.0, 1.25, 0.1),
    (3.5, 1.3, 0.0),
    (6.0, 0.9, 0.0),
)
LIVE_STEPS = 24


def _config_from_run_file(core, path: Path) -> Config:
    """The run file's configuration alone (its scenario schedule is not used)."""
    cfg = Config(core)
    for line in path.read_text().splitlines():
        name, *values = line.split()
        if not line.startswith("#") and name in cfg.layout.fields:
            cfg[name] = [float(v) for v in values]
    return cfg


def _python_live_run(path: Path) -> np.ndarray:
    """The same demand table through rabbit.walk: set_demand between every two ticks."""
    library = load_library()
    cfg = _config_from_run_file(Core.of(library), path)
    cfg["record"] = 0
    walker = Walker(library, cfg)
    times = [row[0] for row in DEMAND_TABLE]

    def set_demand(w: Walker) -> None:
        row = max(i for i, t in enumerate(times) if t <= w.state()["t"])
        w.set_demand(DEMAND_TABLE[row][1], DEMAND_TABLE[row][2])

    set_demand(walker)
    out = walker.run(LIVE_STEPS, on_tick=set_demand)
    assert out.fall is None
    names = ("index", "t_impact", "average_speed", "v_desired", "v_recommended", "pace")
    names += ("torso", "step_length_c", "saturated")
    return np.array([[float(r[n]) for n in names] for r in out.steps])


def test_live_demand_in_c_equals_python(build):
    """examples/live_demand.c sets a demand table between ticks from outside the controller
    (rabbit_walk_set_demand); a Python run of the same table through rabbit.walk gives the
    same steps (the test allows 1e-12 relative; they agree to the last bit), and the walk
    follows the demand."""
    path = build.root / "live.run"
    text = build.run_file("paper-step").read_text().splitlines()
    text = [f"steps {LIVE_STEPS}" if t.startswith("steps ") else t for t in text[:-1]]
    path.write_text(walk_config.seal("\n".join(text)))  # an edit on purpose: resealed
    table = "".join(f"{t!r} {v!r} {dv!r}\n" for t, v, dv in DEMAND_TABLE)
    proc = _run([str(build.program("live_demand")), str(path)], input=table)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    c = np.array([r.split() for r in proc.stdout.splitlines() if not r.startswith("#")], float)
    py = _python_live_run(path)
    assert c.shape == py.shape == (LIVE_STEPS, 9)
    rel = np.abs(c - py) / np.maximum(np.abs(py), 1e-300)
    assert rel.max() <= 1e-12, rel.max()
    # the live demand reached the controller: every row of the table labels some step, and
    # the walked speed rose above 1.25 m/s after the ramp and came back below the start
    # speed (1.0 m/s) toward the last demand (0.9 m/s)
    assert {v for _, v, _ in DEMAND_TABLE} <= set(c[:, 3])
    assert c[:, 2].max() > 1.25 and c[-1, 2] < 0.95


def test_two_walkers_interleaved_equal_each_alone(build):
    proc = _run([str(build.program("two_walkers"))] + [str(build.run_file(n)) for n in SCENARIOS])
    assert proc.returncode == 0 and proc.stdout.rstrip().endswith("identical"), (
        proc.stdout + proc.stderr
    )


def test_timing_reports_a_real_time_factor(build):
    proc = _run([str(build.program("timing")), str(build.run_file("paper-step")), "1"])
    assert proc.returncode == 0, proc.stderr
    factor = float(re.search(r"real-time factor (\d+)", proc.stdout).group(1))
    assert factor > 1.0


def test_c_reports_bad_input(build, tmp_path):
    """Bad input: exit 2 and one line that names the problem (examples/run_file.c)."""
    bad = tmp_path / "bad.run"
    cases = {
        "steps 3\nno_such_field 1\n": "unknown field 'no_such_field'",
        "steps 3\ndt 0.001 0.002\n": "field 'dt': too many values (1 at most)",
        "steps 3\ndt abc\n": "field 'dt': 'abc' is not a number",
        "steps 3\nrecord 1e300\n": "field 'record': '1e300' is not an int",
        "steps 3\nsubsteps nan\n": "field 'substeps': 'nan' is not an int",
        "steps 3\ndt -1\n": "dt must be in [1e-6, 0.1] s",
        "dt 0.001\n": "no 'steps N' line",
    }
    for value in ("1e300", "nan", "-5", "2.5", "0", "inf"):
        cases[f"steps {value}\n"] = (
            f"steps must be a whole number from 1 to 1000000000, not '{value}'"
        )
    for text, message in cases.items():
        bad.write_text(walk_config.seal(text))
        proc = _run([str(build.program("walker")), str(bad)])
        assert proc.returncode == 2 and message in proc.stderr, (text, proc.stderr)
        assert len(proc.stderr.splitlines()) == 1 and not proc.stdout, text
    folder = tmp_path / "folder.run"  # once malloc(0x8000000000000000) from ftell
    folder.mkdir()
    proc = _run([str(build.program("walker")), str(folder)])
    assert proc.returncode == 2 and proc.stderr.strip().endswith("cannot read it (Is a directory)")
    proc = _run([str(build.program("walker"))])
    assert proc.returncode == 2 and "usage" in proc.stderr


def test_c_refuses_a_damaged_or_unsealed_run_file(build, tmp_path):
    """The end line (`end LINES CRC32`, rabbit.walk_config.seal): a run file cut short (it
    once walked a different run with exit 0), with a line deleted, duplicated or edited, with
    text appended, or from before run files were sealed, is refused with exit 2 and one line
    that says to re-export it."""
    text = build.run_file("paper-step").read_text()
    lines = text.splitlines(keepends=True)
    assert lines[-1] == f"end {len(lines) - 1} {zlib.crc32(''.join(lines[:-1]).encode()):08x}\n"
    cut = "no 'end' line at the end: the file is cut short"
    cases = {
        "".join(lines[:40]): cut,
        text[: len(text) // 2]: cut,
        "".join(lines[:-1]): cut,  # as written before the seal
        text + "dt 0.5\n": cut,
        "".join(lines[:30] + lines[31:]): f"{len(lines) - 2} lines before its 'end' line",
        "".join(lines[:30] + lines[29:]): f"{len(lines)} lines before its 'end' line",
        text.replace("\ndt 0.001\n", "\ndt 0.002\n"): "the file was edited or damaged",
        "".join(lines[:-1]) + lines[-1].replace(" ", "  "): "a bad 'end' line",
        "".join(lines[:-1]) + lines[-1][:-2] + "\n": "a bad 'end' line",
    }
    bad = tmp_path / "bad.run"
    for content, message in cases.items():
        assert content != text
        bad.write_text(content)
        proc = _run([str(build.program("walker")), str(bad)])
        assert proc.returncode == 2 and message in proc.stderr, (message, proc.stderr)
        assert len(proc.stderr.splitlines()) == 1 and "re-export it" in proc.stderr
        assert not proc.stdout
