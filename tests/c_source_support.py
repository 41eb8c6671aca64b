"""Shared helper of tests/toolchain/test_core_source.py and
tests/closed_loop/test_mujoco_cloop.py: the top-level functions of a C source and their
lengths."""

from __future__ import annotations

import re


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
