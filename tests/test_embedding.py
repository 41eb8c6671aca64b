"""generated/ as an embeddable C library (docs/embedding.md): strict build from a copy of
generated/ and examples/ alone, the C walking loop against its Python reference, and two
controllers in one process.

The library is built once per module with `make` (the flags of the runtime, -O2, plus
-Werror); the Python reference binds that very librabbit.so, so C and Python run the same
machine code.
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from conftest import GENERATED_DIR, REPO_ROOT, requires_gcc

from rabbit import embedded_reference as ref
from rabbit.hybrid import PAPER_GAINS, HybridOptions, HybridSimulator, post_impact_orbit_state

pytestmark = [
    requires_gcc,
    pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed"),
]

STRICT_CFLAGS = "-O2 -std=c99 -Wall -Wextra -pedantic -Werror"
N_STEPS = 8
TARGETS = {"paper": 1.05, "low-torque": 1.08}  # M = 3 and M = 5; both != nominal 1.0 m/s


@dataclass
class Build:
    root: Path
    generated: Path
    examples: Path
    log: str

    def program(self, name: str) -> Path:
        return self.examples / "build" / name

    def gait_file(self, name: str) -> Path:
        return self.root / f"{name}.txt"


def _run(cmd, **kw) -> subprocess.CompletedProcess:
    return subprocess.run(cmd, capture_output=True, text=True, **kw)


@pytest.fixture(scope="module")
def build(tmp_path_factory) -> Build:
    """Copies of generated/ and examples/ (nothing else), built with make, warnings = errors."""
    root = tmp_path_factory.mktemp("embedding")
    gen, ex = root / "generated", root / "examples"
    ignore = shutil.ignore_patterns("build")
    shutil.copytree(GENERATED_DIR, gen, ignore=ignore)
    shutil.copytree(REPO_ROOT / "examples", ex, ignore=ignore)
    log = []
    for cmd in (
        ["make", "-C", str(gen), "-j2", f"CFLAGS={STRICT_CFLAGS}"],
        ["make", "-C", str(ex), "-j2", f"CFLAGS={STRICT_CFLAGS}"],
    ):
        proc = _run(cmd)
        assert proc.returncode == 0, f"{' '.join(cmd)}\n{proc.stdout}{proc.stderr}"
        log.append(proc.stdout + proc.stderr)
    for name in TARGETS:
        proc = _run(
            [sys.executable, "-m", "rabbit.gait", "export", "--gait", name],
            cwd=REPO_ROOT,
            check=True,
        )
        (root / f"{name}.txt").write_text(proc.stdout)
    return Build(root, gen, ex, "\n".join(log))


@pytest.fixture(scope="module")
def library(build):
    """The librabbit.so of the build, bound like the runtime's own library."""
    return ref.library_from_build(build.generated / "build" / "librabbit.so", build.generated)


def test_library_and_examples_build_warning_free(build):
    assert "warning" not in build.log.lower(), build.log
    for path in (
        build.generated / "build" / "librabbit.a",
        build.generated / "build" / "librabbit.so",
        *(build.program(p) for p in ("embedded_loop", "two_walkers", "timing")),
    ):
        assert path.is_file(), path
    assert "-Wl,-Bsymbolic" in build.log and "-fPIC" in build.log


@pytest.mark.skipif(shutil.which("nm") is None, reason="nm (binutils) is not installed")
def test_library_has_no_globals_and_only_prefixed_exports(build):
    objects = sorted((build.generated / "build").glob("*.o"))
    assert len(objects) == 3
    proc = _run(["nm", *map(str, objects)], check=True)
    mutable = [line for line in proc.stdout.splitlines() if re.search(r" [bBdDcC] ", line)]
    assert not mutable, f"writable data in the generated objects: {mutable}"
    proc = _run(["nm", "-D", "--defined-only", str(build.generated / "build" / "librabbit.so")])
    exported = [line.split()[-1] for line in proc.stdout.splitlines() if line.strip()]
    assert exported and all(name.startswith("rabbit_") for name in exported), [
        n for n in exported if not n.startswith("rabbit_")
    ][:10]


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


def test_gait_text_export_is_exact(build):
    for name in TARGETS:
        gait = json.loads((REPO_ROOT / "rabbit" / "gaits" / f"{name}.json").read_text())
        beta = np.array(gait["beta"])
        text = build.gait_file(name).read_text()
        assert text.splitlines()[0] == str(beta.shape[1] - 1)
        np.testing.assert_array_equal(ref.gait_from_text(text), beta)


def test_minimal_docs_example_runs(build, library, tmp_path):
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
    np.testing.assert_array_equal(D, library["rabbit_mass_matrix"](q)[0])


def _c_steps(build, name: str, target: float) -> np.ndarray:
    proc = _run(
        [
            str(build.program("embedded_loop")),
            str(build.gait_file(name)),
            "--steps",
            str(N_STEPS),
            "--target",
            repr(target),
        ]
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    rows = [line.split() for line in proc.stdout.splitlines() if not line.startswith("#")]
    return np.array(rows, dtype=float)  # step, t_impact, step_length, speed, F, torso


@pytest.mark.parametrize("name", list(TARGETS))
def test_c_loop_matches_python_reference(build, library, name):
    target = TARGETS[name]
    c = _c_steps(build, name, target)
    beta = ref.gait_from_text(build.gait_file(name).read_text())
    steps = ref.walk(beta, N_STEPS, ref.SpeedUpdate(target), library=library)
    py = np.array([[s.index, s.t_impact, s.step_length, s.speed, s.F, s.torso] for s in steps])
    assert c.shape == py.shape == (N_STEPS, 6)
    np.testing.assert_array_equal(c[:, 0], np.arange(N_STEPS))
    np.testing.assert_allclose(c[:, 3], py[:, 3], rtol=1e-9, atol=0)  # walked speeds
    np.testing.assert_allclose(c[:, 1:], py[:, 1:], rtol=1e-9, atol=0)
    # the update acts: clipped first moves, F approaches the target, the walk follows
    torso = py[:, 5]
    np.testing.assert_allclose(np.diff(torso)[:2], 0.02, rtol=1e-12)
    assert abs(py[-1, 4] - target) < 0.2 * abs(py[0, 4] - target)
    assert abs(py[-1, 3] - target) < 0.3 * abs(py[0, 3] - target)


@pytest.mark.parametrize("name", list(TARGETS))
def test_reference_without_update_is_the_hybrid_simulator(library, name, build):
    """damping = 0: the reference loop is HybridSimulator.run on the characterized gait."""
    beta_nom = ref.gait_from_text(build.gait_file(name).read_text())
    M = beta_nom.shape[1] - 1
    steps = ref.walk(beta_nom, 4, ref.SpeedUpdate(damping=0.0), library=library)
    beta_c = library[f"rabbit_gait_m{M}_characterize"](np.zeros(2), beta_nom)[1]
    beta = library[f"rabbit_gait_m{M}_speed_char"](beta_c, beta_nom)[2]
    sim = HybridSimulator(M, HybridOptions(record_trajectory=False), library=library)
    q, dq = post_impact_orbit_state(library, beta)
    result = sim.run(sim.initial_state(q, dq, beta), beta, n_steps=4)
    assert result.fall is None
    np.testing.assert_allclose(
        [s.speed for s in steps], result.average_speeds(), rtol=1e-12, atol=0
    )
    np.testing.assert_allclose(
        [s.t_impact for s in steps], [s.t_impact for s in result.steps], rtol=1e-12, atol=0
    )


@pytest.mark.parametrize(
    "a, b",
    [(("paper", 1.05), ("paper", 0.95)), (("paper", 1.05), ("low-torque", 0.95))],
    ids=["same-gait", "M3-and-M5"],
)
def test_two_controllers_interleaved_equal_each_alone(build, a, b):
    cmd = [str(build.program("two_walkers"))]
    for name, target in (a, b):
        cmd += [str(build.gait_file(name)), repr(target)]
    proc = _run([*cmd, str(N_STEPS)])
    assert proc.returncode == 0 and proc.stdout.rstrip().endswith("identical"), (
        proc.stdout + proc.stderr
    )
    lines = [line.split() for line in proc.stdout.splitlines()[:-1]]
    speeds = {w: [float(r[4]) for r in lines if r[0] == w] for w in "AB"}
    assert len(speeds["A"]) == len(speeds["B"]) == N_STEPS
    assert speeds["A"] != speeds["B"]  # the two walkers really differ


def test_c_reports_bad_input(build, tmp_path):
    bad = tmp_path / "bad.txt"
    bad.write_text("4\n1 2 3\n")
    proc = _run([str(build.program("embedded_loop")), str(bad)])
    assert proc.returncode == 2 and "not a gait file" in proc.stderr
    proc = _run([str(build.program("embedded_loop"))])
    assert proc.returncode == 2 and "usage" in proc.stderr
