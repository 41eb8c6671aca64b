"""The codegen modules whose text determines the generated C (hashed into the manifest).

A module that build_modules() imports must be listed here (tests/test_codegen_reproducible
checks it); files not listed (e.g. work in progress) do not invalidate generated/. The
hand-written closed-loop core (core/ of the repository) is a source of its own, not an
input of the generator: editing it needs no regeneration (rabbit._native hashes it into the
build of the library instead).
"""

from __future__ import annotations

import hashlib
from pathlib import Path

CODEGEN_DIR = Path(__file__).resolve().parent

GENERATOR_MODULES = (
    "bezier",
    "characterization",
    "constants",
    "contact",
    "controller",
    "dynamics",
    "emit",
    "gait_functions",
    "generate",
    "impact",
    "kinematics",
    "linalg",
    "model_calls",
    "model_functions",
    "params",
    "plant_functions",
    "quadrature",
    "robust_functions",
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
    return h.hexdigest()
