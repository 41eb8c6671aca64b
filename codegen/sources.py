"""The codegen modules whose text determines the generated C (hashed into the manifest).

A module that build_modules() imports must be listed here (tests/test_codegen_reproducible
checks it); files not listed (e.g. work in progress) do not invalidate generated/.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

CODEGEN_DIR = Path(__file__).resolve().parent
CORE_DIR = CODEGEN_DIR / "core"
CORE_FILES = ("rabbit_walk.c", "rabbit_walk.h")
"""The hand-written C core (the closed loop), copied verbatim into generated/ beside the
generated kernels and hashed here like a generator module."""

GENERATOR_MODULES = (
    "bezier",
    "characterization",
    "constants",
    "controller",
    "dynamics",
    "emit",
    "gait_functions",
    "generate",
    "impact",
    "kinematics",
    "model_calls",
    "model_functions",
    "params",
    "plant_functions",
    "quadrature",
    "sources",
    "vhc",
    "write",
    "zero_dynamics",
)


def codegen_sources_hash() -> str:
    """sha256 over the generator modules' sources, in name order."""
    h = hashlib.sha256()
    for name in sorted(GENERATOR_MODULES):
        path = CODEGEN_DIR / f"{name}.py"
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    for name in CORE_FILES:
        h.update(b"core/" + name.encode() + b"\0" + (CORE_DIR / name).read_bytes() + b"\0")
    return h.hexdigest()
