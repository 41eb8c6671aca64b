"""Shared helpers for C sources: the top-level functions of a source and their lengths
(tests/toolchain/test_core_source.py, tests/closed_loop/test_mujoco_cloop.py), and one
self-contained core unit compiled alone (tests/unit/test_torque_filter.py, test_torque_box.py)."""

from __future__ import annotations

import ctypes
import re
import shutil
import subprocess
from pathlib import Path


def functions(text: str) -> list[tuple[str, int]]:
    """(signature's first line, length in lines) of each top-level function definition: a
    line at column 0 that is not a declaration, a type or a table, through the line `}`."""
    lines = text.splitlines()
    found, head, start = [], None, None
    for i, line in enumerate(lines):
        if start is None:
            if line[:1].isalpha() and not re.match(r"(typedef|struct|enum|static const)\b", line):
                head = i
            if head is not None and line.rstrip().endswith("{"):
                start, head = head, None
            elif line.rstrip().endswith(";"):
                head = None
        elif line == "}":
            found.append((lines[start], i - start + 1))
            start = None
    return found


STRICT = ["-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-O2", "-fPIC", "-shared"]
"""The flags a self-contained core unit builds warning-free with."""


def compile_unit(source: Path, out_dir: Path) -> ctypes.CDLL:
    """One self-contained C unit (e.g. core/rabbit_torque_filter.c) built alone with the
    strict flags into a shared library in out_dir, loaded; skips without gcc."""
    import pytest

    if shutil.which("gcc") is None:
        pytest.skip("gcc is not installed")
    out = out_dir / f"lib{source.stem}.so"
    proc = subprocess.run(
        ["gcc", *STRICT, str(source), "-o", str(out), "-lm"], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr  # warning-free under -Werror
    return ctypes.CDLL(str(out))
