"""The parametric plant (link parameters as a runtime input) and its use in the C core.

rabbit_plant_<f>(..., params) is rabbit_<f>(...) of the model with those 12 link values:
equal to the plain functions at the model file's values, and to a model generated from a
perturbed model file elsewhere. The closed loop on the parametric plant:
tests/closed_loop/test_plant_params_walk.py.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import requires_gcc

from rabbit._library import load_library
from rabbit_codegen.model_functions import build_model_module
from rabbit_codegen.params import (
    N_PLANT_PARAMS,
    PLANT_PARAM_NAMES,
    load_model,
    plant_param_vector,
)
from rabbit_codegen.plant_functions import build_plant_module

FUNCTIONS = (
    "forward_dynamics",
    "stance_force",
    "swing_foot",
    "kinematics",
    "impact_map",
    "sliding_dynamics",
    "sliding_impact_map",
    "flight_dynamics",
    "foot_inverse_inertia",
)
OWN_TOL = {"impact_map": 1e-11, "sliding_impact_map": 1e-11}
"""Relative agreement with the plain functions at the model's own params: 1e-12, but the
impact map's 9x9 symbolic QR solve, whose constants the plain function folds at codegen
time and the parametric one computes at run time, differs by up to about 2.5e-12 (the
rounding of that solve; the other four agree to the last bit)."""
RNG_SEED = 11


def _inputs(name: str, rng) -> list[np.ndarray]:
    q = np.array([0.35, 2.75, 0.1, 3.6, 3.3]) + 0.05 * rng.standard_normal(5)
    dq = rng.standard_normal(5)
    return {
        "forward_dynamics": [q, dq, 20 * rng.standard_normal(4), 5 * rng.standard_normal(4)],
        "stance_force": [q, dq, 10 * rng.standard_normal(5)],
        "swing_foot": [q, dq],
        "kinematics": [q],
        "impact_map": [q, dq],
        "sliding_dynamics": [
            q,
            dq,
            20 * rng.standard_normal(4),
            5 * rng.standard_normal(4),
            rng.uniform(-1.0, 1.0, 1),
        ],
        "sliding_impact_map": [q, dq, rng.uniform(-0.5, 0.5, 2)],
        "flight_dynamics": [q, dq, 20 * rng.standard_normal(4), 5 * rng.standard_normal(4)],
        "foot_inverse_inertia": [q],
    }[name]


def _perturbed_toml(tmp_path, rng, scale=0.2):
    """A model file with every link value perturbed (the tibia's com kept inside it)."""
    base = load_model("rabbit")
    text = (base.source and open(base.source).read()).replace('name = "rabbit"', 'name = "pert"')
    values = {}
    for link in ("torso", "femur", "tibia"):
        lk = getattr(base, link)
        new = {k: getattr(lk, k) * (1 + scale * rng.uniform(-1, 1)) for k in ("mass", "inertia")}
        new["length"] = lk.length * (1 + 0.5 * scale * rng.uniform(-1, 1))
        new["com"] = min(lk.com * (1 + 0.5 * scale * rng.uniform(-1, 1)), new["length"])
        values[link] = new
    lines = []
    section = None
    for line in text.splitlines():
        s = line.strip()
        if s.startswith("["):
            section = s.strip("[]")
        key = s.split("=")[0].strip() if "=" in s else None
        if section in values and key in values[section]:
            line = f"{key} = {values[section][key]!r}"
        lines.append(line)
    path = tmp_path / "pert.toml"
    path.write_text("\n".join(lines) + "\n")
    return path


def _casadi(mod):
    return {e.name: e.function for e in mod.functions}


def _eval(f, args):
    return [np.asarray(o).ravel() for o in f.call([np.asarray(a, float) for a in args])]


def test_param_names_and_vector():
    assert len(PLANT_PARAM_NAMES) == N_PLANT_PARAMS == 12
    assert PLANT_PARAM_NAMES[:4] == ("torso.length", "torso.mass", "torso.inertia", "torso.com")
    p = load_model("rabbit")
    assert plant_param_vector(p)[1] == p.torso.mass and plant_param_vector(p)[-1] == p.tibia.com


@requires_gcc
@pytest.mark.parametrize("name", FUNCTIONS)
def test_plant_functions_at_the_model_values_are_the_plain_ones(name):
    """The generated C of rabbit_plant_<f> at the model's own params == rabbit_<f>."""
    lib = load_library("rabbit", backend="native")
    params = plant_param_vector(lib.params)
    rng = np.random.default_rng(RNG_SEED)
    for _ in range(20):
        args = _inputs(name, rng)
        plain = lib[f"rabbit_{name}"](*args)
        par = lib[f"rabbit_plant_{name}"](*args, params)
        assert len(plain) == len(par)
        for a, b in zip(plain, par, strict=True):
            scale = max(1.0, float(np.abs(a).max()))
            err = np.abs(np.asarray(a) - np.asarray(b)).max()
            assert err <= OWN_TOL.get(name, 1e-12) * scale, (name, a, b)


@requires_gcc
@pytest.mark.parametrize("name", FUNCTIONS)
def test_plant_functions_at_perturbed_values_are_a_perturbed_model(name, tmp_path):
    """rabbit_plant_<f>(params of a perturbed model file) == rabbit_<f> generated from that
    file (its CasADi expressions), to 1e-10 relative."""
    rng = np.random.default_rng(RNG_SEED + 1)
    pert = load_model(_perturbed_toml(tmp_path, rng))
    assert plant_param_vector(pert) != plant_param_vector(load_model("rabbit"))
    other = _casadi(build_model_module(pert))
    lib = load_library("rabbit", backend="native")
    params = plant_param_vector(pert)
    for _ in range(20):
        args = _inputs(name, rng)
        want = _eval(other[f"rabbit_{name}"], args)
        got = lib[f"rabbit_plant_{name}"](*args, params)
        for a, b in zip(want, got, strict=True):
            scale = max(1.0, float(np.abs(a).max()))
            assert np.abs(a - np.asarray(b).ravel()).max() <= 1e-10 * scale, (name, a, b)


def test_symbolic_plant_expressions_match_at_the_model_values():
    """The CasADi plant functions (the codegen's own) at the model's params: the plain ones."""
    p = load_model("rabbit")
    plain, par = _casadi(build_model_module(p)), _casadi(build_plant_module(p))
    rng = np.random.default_rng(RNG_SEED + 2)
    for name in FUNCTIONS:
        args = _inputs(name, rng)
        for a, b in zip(
            _eval(plain[f"rabbit_{name}"], args),
            _eval(par[f"rabbit_plant_{name}"], [*args, plant_param_vector(p)]),
            strict=True,
        ):
            tol = OWN_TOL.get(name, 1e-12)
            assert np.abs(a - b).max() <= tol * max(1.0, np.abs(a).max())
