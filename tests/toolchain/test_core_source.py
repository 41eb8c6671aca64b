"""The closed-loop core (core/) is a source of its own, not a generated file: it is stored
once, no manifest or generated stamp depends on it, and an edit of it rebuilds the library
without CasADi and without regenerating anything."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys

from c_source_support import functions as _functions
from conftest import GENERATED_DIR, REPO_ROOT, requires_gcc

CORE = REPO_ROOT / "core"


def _digest(folder) -> dict[str, str]:
    return {
        p.name: hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.iterdir())
        if p.is_file()
    }


def test_the_core_is_stored_once_and_not_in_the_manifest():
    units = sorted(p.name for p in CORE.glob("rabbit_*.c"))
    assert units, "no core units in core/"
    manifest = json.loads((GENERATED_DIR / "manifest.json").read_text())
    assert not [n for n in manifest["files"] if n.startswith("rabbit_walk")]
    assert not list(GENERATED_DIR.glob("rabbit_walk*"))
    assert not (REPO_ROOT / "codegen" / "core").exists()
    codegen_sources = (REPO_ROOT / "codegen" / "sources.py").read_text()
    assert "rabbit_walk" not in codegen_sources


@requires_gcc
def test_a_core_edit_rebuilds_without_casadi_or_regeneration(tmp_path):
    """Edit a copy of the core (a message string), block CasADi, and walk: the library is
    rebuilt from the edited core (the edit shows), generated/ is accepted as it is and is
    left byte for byte unchanged."""
    core = tmp_path / "core"
    shutil.copytree(CORE, core)
    edited = 0
    for path in core.glob("rabbit_walk*.c"):
        text = path.read_text()
        if '"the robot fell"' in text:
            path.write_text(text.replace('"the robot fell"', '"the robot fell (edited core)"'))
            edited += 1
    assert edited == 1
    block = tmp_path / "block"
    (block / "casadi").mkdir(parents=True)
    (block / "casadi" / "__init__.py").write_text("raise ImportError('casadi blocked')\n")
    before = _digest(GENERATED_DIR)
    env = {
        **os.environ,
        "PYTHONPATH": os.pathsep.join([str(block), str(REPO_ROOT)]),
        "RABBIT_CORE_DIR": str(core),
        "RABBIT_CACHE_DIR": str(tmp_path / "cache"),
    }
    env.pop("RABBIT_GENERATED_DIR", None)
    code = (
        "import sys, rabbit; from rabbit._library import load_library; from rabbit.walk import "
        "Core, FELL; core = Core.of(load_library('rabbit')); "
        "print(core.lib.rabbit_walk_strerror(FELL).decode()); print('casadi' in sys.modules)"
    )
    proc = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, env=env
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert proc.stdout.splitlines() == ["the robot fell (edited core)", "False"]
    assert _digest(GENERATED_DIR) == before


def test_units_are_small_and_functions_fit_a_screen():
    """No unit of the closed loop (rabbit_walk_*) is over 500 lines; no function over 60. The
    torque filter (rabbit_torque_filter.c) is a self-contained QP solver, built and tested
    alone (tests/unit/test_torque_filter.py), and is held to neither."""
    for path in sorted(CORE.glob("rabbit_walk*.[ch]")):
        text = path.read_text()
        assert text.count("\n") <= 500, path.name
        long = [(head, n) for head, n in _functions(text) if n > 60]
        assert not long, (path.name, long)
    assert len(_functions((CORE / "rabbit_walk_loop.c").read_text())) >= 10  # the parser works


def test_a_stale_core_copy_beside_the_kernels_is_not_compiled(tmp_path):
    """A build folder may keep a stale generated/rabbit_walk.c of an older layout: the runtime
    compiles the kernels its manifest lists and the core from core/ only."""
    from rabbit import _native

    gen = tmp_path / "generated"
    shutil.copytree(GENERATED_DIR, gen, ignore=shutil.ignore_patterns("build"))
    (gen / "rabbit_walk.c").write_text("#error stale copy\n")
    names = [p.name for p in _native.sources(gen, CORE)]
    manifest = json.loads((gen / "manifest.json").read_text())
    kernels = sorted(n for n in manifest["files"] if n.endswith(".c"))
    assert names[: len(kernels)] == kernels and "rabbit_walk.c" not in names
    assert names[len(kernels) :] == [p.name for p in sorted(CORE.glob("rabbit_*.c"))]
