"""A built wheel works on its own: it ships generated/ (sources, headers, manifest) as the data
package rabbit_generated and the C core's sources (core/) as rabbit_core, runs a scenario
without regenerating anything, and installs the `rabbit` command."""

from __future__ import annotations

import csv
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import REPO_ROOT, requires_gcc

pytestmark = requires_gcc

LOCAL_ONLY = (".git", ".venv", ".cache", "build", "out", "*.egg-info", "__pycache__", ".*_cache")
"""What a checkout holds beside its sources (ignored by git), left out of the wheel's source."""


@pytest.fixture(scope="module")
def installed(tmp_path_factory) -> Path:
    root = tmp_path_factory.mktemp("wheel")
    # From a copy without the checkout's build leftovers: setuptools reuses build/lib, so a
    # file removed from the sources but still there would be packed as if it were shipped.
    source = root / "source"
    shutil.copytree(REPO_ROOT, source, ignore=shutil.ignore_patterns(*LOCAL_ONLY))
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check"]
    proc = subprocess.run(
        [*pip, "wheel", "--no-deps", "-q", str(source), "-w", str(root / "dist")],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    (wheel,) = (root / "dist").glob("*.whl")
    target = root / "site"
    proc = subprocess.run(
        [*pip, "install", "--no-deps", "-q", "--target", str(target), str(wheel)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return target


def _run(target: Path, args: list[str], cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(target)}
    env.pop("RABBIT_GENERATED_DIR", None)
    return subprocess.run(args, capture_output=True, text=True, cwd=cwd, env=env)


def test_the_wheel_ships_generated_code_and_runs_without_regenerating(installed, tmp_path):
    gen = installed / "rabbit_generated"
    for name in ("manifest.json", "rabbit.h", "rabbit_gait.c", "Makefile", "CMakeLists.txt"):
        assert (gen / name).is_file(), name
    core = installed / "rabbit_core"  # the closed-loop core: one copy, beside the kernels
    repo_core = sorted(p.name for p in (REPO_ROOT / "core").glob("rabbit_*.[ch]"))
    assert repo_core and sorted(p.name for p in core.glob("rabbit_*.[ch]")) == repo_core
    assert not list(gen.glob("rabbit_walk*"))
    assert not (installed / "rabbit_codegen" / "core").exists()
    assert (installed / "rabbit" / "_fastcall.c").is_file()  # the forward-dynamics extension
    mj_loop = sorted(p.name for p in (REPO_ROOT / "rabbit" / "mujoco" / "c").glob("rabbit_mj_*"))
    shipped = sorted(p.name for p in (installed / "rabbit" / "mujoco" / "c").glob("rabbit_mj_*"))
    assert mj_loop and shipped == mj_loop  # the MuJoCo plant's C loop, built on first use
    code = (
        "import rabbit, rabbit._paths as p; print(rabbit.__file__); print(p.generated_dir()); "
        "print(p.core_dir())"
    )
    where = _run(installed, [sys.executable, "-c", code], tmp_path)
    assert where.returncode == 0, where.stderr
    module, gen_dir, core_dir = where.stdout.split()
    assert Path(module).is_relative_to(installed) and Path(gen_dir) == gen
    assert Path(core_dir) == core
    out = tmp_path / "run"
    cmd = [sys.executable, "-m", "rabbit.simulate", "--scenario", "paper-step", "--steps", "3"]
    proc = _run(installed, [*cmd, "--out", str(out), "--no-figures"], tmp_path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "generating" not in proc.stdout + proc.stderr
    with (out / "steps.csv").open() as fh:
        assert len(list(csv.DictReader(fh))) == 3


def test_the_rabbit_command_is_installed(installed, tmp_path):
    script = installed / "bin" / "rabbit"
    assert script.is_file()
    proc = _run(installed, [sys.executable, str(script), "--help"], tmp_path)
    assert proc.returncode == 0 and "simulate" in proc.stdout and "study" in proc.stdout
    proc = _run(installed, [sys.executable, str(script), "fly"], tmp_path)
    assert proc.returncode == 2 and "unknown command 'fly'" in proc.stderr


def test_the_wheel_runs_without_casadi(installed, tmp_path):
    """CasADi is the symbolic layer's (the `codegen` extra): with it unimportable, the wheel
    still walks a scenario on the shipped C, and what needs it says which extra to install."""
    block = tmp_path / "block"
    (block / "casadi").mkdir(parents=True)
    (block / "casadi" / "__init__.py").write_text("raise ImportError('casadi blocked')\n")
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(block), str(installed)])}
    env.pop("RABBIT_GENERATED_DIR", None)

    def run(*args: str) -> subprocess.CompletedProcess:
        return subprocess.run(
            [sys.executable, "-m", *args], capture_output=True, text=True, cwd=tmp_path, env=env
        )

    out = tmp_path / "run"
    proc = run("rabbit.simulate", "--scenario", "paper-step", "--steps", "2", "--out", str(out))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert (out / "speed.png").is_file()
    proc = run("rabbit.gait", "optimize", "--gait", "paper", "--out", str(tmp_path / "g"))
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "pip install 'rabbit-biped[codegen]'" in proc.stderr
