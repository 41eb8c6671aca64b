"""Shared helper of the tests that run a command: `python -m MODULE ARGS` in a folder."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent


def run_module(module: str, *args: str, cwd: Path, timeout: float = 180.0):
    """`python -m module args` in cwd, its output captured as text, with the checkout first on
    PYTHONPATH (the code under test, wherever cwd is)."""
    path = os.pathsep.join(p for p in (str(REPO_ROOT), os.environ.get("PYTHONPATH", "")) if p)
    return subprocess.run(
        [sys.executable, "-m", module, *args],
        cwd=cwd,
        capture_output=True,
        text=True,
        timeout=timeout,
        env={**os.environ, "PYTHONPATH": path},
    )
