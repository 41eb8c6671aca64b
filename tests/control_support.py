"""Shared helpers of test_flbs.py and test_hybrid.py: a library with the controller, and gaits.

`control_library()` returns the compiled library with the rabbit_control_* functions: the
repository's generated/ when it has them, otherwise model, gait and control modules generated
into a temporary directory (RABBIT_GENERATED_DIR pointed there only while loading), so the
tests run before rabbit_control is wired into codegen.generate.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from rabbit import _library, _paths

REPO_ROOT = Path(__file__).resolve().parent.parent
GAITS_DIR = REPO_ROOT / "rabbit" / "gaits"

# A contact-valid M = 3 reference gait (violation mask 0 with the default limits): 0.55 m/s,
# step 0.42 m, step time 0.764 s, delta^2 = 0.60, peak |u| = 12.9 N m on the orbit, torso
# 1.70 rad at impact. Found with IPOPT on the free data (minimum torque): the pre-impact
# pose on the guard and the interior column beta_2; beta_0, beta_1 follow by invariance.
REFERENCE_Q_MINUS = (
    1.8924482746545561,
    1.842448282299891,
    1.700000016681566,
    1.1525659239279262,
    1.5113627803569136,
)
REFERENCE_INTERIOR = (1.22510561477735, 1.9358237876119653, -0.03584395319920278, 3.541696097130432)


def _generated_has_control() -> bool:
    manifest = _paths.generated_dir() / "manifest.json"
    if not manifest.is_file():
        return False
    return "rabbit_control_m3_step" in json.loads(manifest.read_text()).get("functions", {})


def control_library(tmp_dir: Path):
    """The library with rabbit_model, rabbit_gait and rabbit_control functions."""
    saved = dict(_library._CACHE)
    if _generated_has_control():
        try:
            return _library.load_library("rabbit")
        except _library.StaleGeneratedCodeError:
            pass
        finally:
            _library._CACHE.clear()
            _library._CACHE.update(saved)

    from codegen.controller import build_control_module
    from codegen.gait_functions import build_gait_module
    from codegen.model_functions import build_model_module
    from codegen.params import load_model
    from codegen.write import render, write

    p = load_model("rabbit")
    modules = [build_model_module(p), build_gait_module(p), build_control_module(p)]
    write(render(modules, p), tmp_dir)
    old = os.environ.get("RABBIT_GENERATED_DIR")
    os.environ["RABBIT_GENERATED_DIR"] = str(tmp_dir)
    _library._CACHE.clear()
    try:
        return _library.load_library("rabbit")
    finally:
        if old is None:
            os.environ.pop("RABBIT_GENERATED_DIR", None)
        else:
            os.environ["RABBIT_GENERATED_DIR"] = old
        _library._CACHE.clear()
        _library._CACHE.update(saved)


def reference_beta(lib) -> np.ndarray:
    """beta (4x4) of the M = 3 reference gait, rebuilt by rabbit_gait_m3_invariant."""
    q_minus = np.array(REFERENCE_Q_MINUS)
    interior = np.array(REFERENCE_INTERIOR).reshape(4, 1)
    return lib["rabbit_gait_m3_invariant"](q_minus, interior)[0]


def gait_file(name: str) -> tuple[int, np.ndarray] | None:
    """(M, beta) of rabbit/gaits/<name>.json, or None while the file does not exist."""
    path = GAITS_DIR / f"{name}.json"
    if not path.is_file():
        return None
    data = json.loads(path.read_text())
    beta = np.array(data["beta"], dtype=float)
    M = int(data["M"])
    assert beta.shape == (4, M + 1), f"{path}: beta must be 4x{M + 1}"
    return M, beta
