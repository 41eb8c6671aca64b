"""The runtime: compiled C against CasADi, the no-compiler fallback, refusal of stale
generated code, input validation, the build cache."""

from __future__ import annotations

import json
import shutil
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import GENERATED_DIR, MODELS_DIR, random_configuration

import rabbit
from rabbit import _library, _native
from rabbit._library import NoCompilerWarning, StaleGeneratedCodeError
from rabbit_codegen.params import load_model

N_SAMPLES = 10


def _native_or_skip(model):
    if model.backend != "native":
        pytest.skip("no C compiler: the native backend is not available")


# Rows q2..q5 of a standing-like posture: plausible values for VHC (Bezier) coefficients.
_POSTURE = np.array([1.95, 1.6, 1.35, 1.2])


def _random_input(rng, port: dict) -> np.ndarray:
    """Random values of the right shape, in a physically plausible range for known ports."""
    name, rows, cols = port["name"], port["rows"], port["cols"]
    shape = (rows,) if cols == 1 else (rows, cols)
    if name in ("u", "tau_dist"):
        return rng.uniform(-50, 50, shape)
    if name in ("q", "q_minus") and rows == 5:
        return random_configuration(rng).reshape(shape)
    if name in ("beta", "beta_nom", "interior") and rows == 4:
        return (_POSTURE[:, None] + rng.uniform(-0.1, 0.1, (rows, cols))).reshape(shape)
    if name == "beta_c":
        return rng.uniform(-0.05, 0.05, shape)
    if name == "limits":
        return rng.uniform(100, 200, shape)
    return rng.uniform(-2, 2, shape)


def _assert_outputs_agree(name, ports, got, expected):
    """Same shapes, same NaN/inf pattern, finite values to 1e-12 of the output's magnitude."""
    assert len(got) == len(expected) == len(ports), name
    for port, a, b in zip(ports, got, expected, strict=True):
        where = f"{name} output {port['name']}"
        assert a.shape == b.shape and a.size == port["rows"] * port["cols"], where
        np.testing.assert_array_equal(np.isfinite(a), np.isfinite(b), err_msg=where)
        finite = np.isfinite(b)
        scale = max(1.0, float(np.max(np.abs(b[finite]), initial=0.0)))
        np.testing.assert_allclose(a[finite], b[finite], rtol=0, atol=1e-12 * scale, err_msg=where)


# ---------------------------------------------------------------- native == CasADi


def test_library_binds_every_manifest_function(model):
    manifest = json.loads((GENERATED_DIR / "manifest.json").read_text())
    assert model.library.generated_dir.resolve() == GENERATED_DIR.resolve()
    assert model.library.manifest == manifest
    assert sorted(model.library.functions) == sorted(manifest["functions"])
    assert manifest["model"]["sha256"] == model.params.sha256


def test_compiled_c_matches_casadi_for_every_manifest_function(model, casadi_model):
    _native_or_skip(model)
    assert casadi_model.backend == "casadi"
    manifest = model.library.manifest
    rng = np.random.default_rng(0)
    for name, entry in sorted(manifest["functions"].items()):
        native, symbolic = model.library[name], casadi_model.library[name]
        for _ in range(N_SAMPLES):
            args = [_random_input(rng, port) for port in entry["inputs"]]
            _assert_outputs_agree(name, entry["outputs"], native(*args), symbolic(*args))


def test_model_methods_agree_between_backends(model, casadi_model):
    _native_or_skip(model)
    rng = np.random.default_rng(1)
    q, dq, u = rng.uniform(-2, 2, 5), rng.uniform(-2, 2, 5), rng.uniform(-50, 50, 4)
    ddq = model.forward_dynamics(q, dq, u)
    pairs = [
        (model.forward_dynamics(q, dq, u), casadi_model.forward_dynamics(q, dq, u)),
        (model.stance_force(q, dq, ddq), casadi_model.stance_force(q, dq, ddq)),
        (model.energy(q, dq), casadi_model.energy(q, dq)),
        (model.angular_momentum(q, dq), casadi_model.angular_momentum(q, dq)),
        (model.swing_foot(q, dq), casadi_model.swing_foot(q, dq)),
    ]
    for a, b in pairs:
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12)
    ka, kb = model.kinematics(q), casadi_model.kinematics(q)
    assert ka.keys() == kb.keys()
    for key in ka:
        np.testing.assert_allclose(ka[key], kb[key], rtol=0, atol=1e-14)
    ia, ib = model.impact_map(q, dq), casadi_model.impact_map(q, dq)
    for field in ("q_plus", "dq_plus", "impulse", "liftoff_velocity"):
        np.testing.assert_allclose(getattr(ia, field), getattr(ib, field), rtol=1e-12, atol=1e-12)


# ---------------------------------------------------------------- without a compiler


def test_no_compiler_falls_back_to_casadi_with_one_line_warning(
    monkeypatch, tmp_path, fresh_library_cache, model, casadi_model
):
    monkeypatch.setenv("RABBIT_CC", str(tmp_path / "no-such-compiler"))
    assert _native.find_compiler() is None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        fallback = rabbit.Model.load("rabbit")
        again = rabbit.Model.load("rabbit")  # cached: no second warning
    ours = [w for w in caught if issubclass(w.category, NoCompilerWarning)]
    assert len(ours) == 1, [str(w.message) for w in caught]
    message = str(ours[0].message)
    assert "\n" not in message and "RABBIT_CC" in message
    assert fallback.backend == again.backend == "casadi"
    rng = np.random.default_rng(2)
    for name, entry in sorted(fallback.library.manifest["functions"].items()):
        args = [_random_input(rng, port) for port in entry["inputs"]]
        got = fallback.library[name](*args)
        for a, b in zip(got, casadi_model.library[name](*args), strict=True):
            np.testing.assert_array_equal(a, b, err_msg=name)  # the same CasADi functions
        if model.backend == "native":
            _assert_outputs_agree(name, entry["outputs"], got, model.library[name](*args))


def test_native_backend_without_compiler_is_an_error(monkeypatch, tmp_path, fresh_library_cache):
    monkeypatch.setenv("RABBIT_CC", str(tmp_path / "no-such-compiler"))
    with pytest.raises(RuntimeError, match="RABBIT_CC"):
        rabbit.Model.load("rabbit", backend="native")


def test_unknown_backend_is_refused():
    with pytest.raises(ValueError, match="backend"):
        rabbit.Model.load("rabbit", backend="fortran")


def test_failing_compiler_raises_build_error_and_leaves_no_library(tmp_path):
    false = shutil.which("false")
    if false is None:
        pytest.skip("no `false` program")
    with pytest.raises(rabbit.BuildError, match="compiling the generated C failed"):
        _native.build_library(GENERATED_DIR, tmp_path, false, verbose=False)
    assert not list(tmp_path.rglob("librabbit*")), "a half-built library was left behind"


def test_library_is_built_once_and_cached(model, isolated_environment):
    _native_or_skip(model)
    compiler = _native.find_compiler()
    path = _native.build_library(GENERATED_DIR, isolated_environment, compiler, verbose=False)
    assert path.is_file() and isolated_environment in path.parents
    mtime = path.stat().st_mtime_ns
    assert _native.build_library(GENERATED_DIR, isolated_environment, compiler) == path
    assert path.stat().st_mtime_ns == mtime


# ---------------------------------------------------------------- stale generated code


def _tamper_model_sha(gen: Path) -> None:
    manifest = json.loads((gen / "manifest.json").read_text())
    manifest["model"]["sha256"] = "0" * 64
    (gen / "manifest.json").write_text(json.dumps(manifest))


def _tamper_codegen_sha(gen: Path) -> None:
    manifest = json.loads((gen / "manifest.json").read_text())
    manifest["codegen_sha256"] = "0" * 64
    (gen / "manifest.json").write_text(json.dumps(manifest))


def _edit_c_file(gen: Path) -> None:
    path = gen / "rabbit_model.c"
    path.write_text(path.read_text() + "/* edited by hand */\n")


def _remove_c_file(gen: Path) -> None:
    (gen / "rabbit_model.c").unlink()


TAMPERING = {
    "model sha256": _tamper_model_sha,
    "codegen sha256": _tamper_codegen_sha,
    "edited .c": _edit_c_file,
    "missing .c": _remove_c_file,
}


@pytest.fixture
def generated_copy(tmp_path, monkeypatch, fresh_library_cache):
    gen = tmp_path / "generated"
    shutil.copytree(GENERATED_DIR, gen)
    monkeypatch.setenv("RABBIT_GENERATED_DIR", str(gen))
    return gen


def test_untouched_copy_of_generated_code_loads(generated_copy, model):
    copy = rabbit.Model.load("rabbit")
    assert copy.library.generated_dir == generated_copy
    q = np.linspace(1.0, 2.0, 5)
    np.testing.assert_array_equal(copy.mass_matrix(q), model.mass_matrix(q))


@pytest.mark.parametrize("case", list(TAMPERING))
@pytest.mark.parametrize("backend", ["auto", "casadi"])
def test_stale_generated_code_is_refused(case, backend, generated_copy):
    TAMPERING[case](generated_copy)
    with pytest.raises(StaleGeneratedCodeError, match="make generate") as info:
        rabbit.Model.load("rabbit", backend=backend)
    assert str(generated_copy) in str(info.value)


def test_edited_copy_of_a_builtin_model_is_not_taken_for_it(tmp_path):
    """A file named like a built-in model but with other content is another model: it is
    generated into the cache, not refused as a stale generated/ (and the unchanged built-in
    file, or an identical copy, keeps using generated/)."""
    manifest = json.loads((GENERATED_DIR / "manifest.json").read_text())
    builtin = load_model("rabbit")
    text = (MODELS_DIR / "rabbit.toml").read_text()
    identical = tmp_path / "same.toml"
    identical.write_text(text)
    edited = tmp_path / "heavier.toml"
    edited.write_text(text.replace("mass = 12.0", "mass = 14.0"))
    assert load_model(edited).name == builtin.name
    assert _library._uses_default_generated_dir(manifest, builtin)
    assert _library._uses_default_generated_dir(manifest, load_model(identical))
    assert not _library._uses_default_generated_dir(manifest, load_model(edited))
    assert not _library._uses_default_generated_dir(manifest, load_model("rabbit-uniform"))
    # and the built-in file, edited in place, is stale (the manifest points at its path)
    changed = dict(manifest, model=dict(manifest["model"], sha256="0" * 64))
    assert _library._uses_default_generated_dir(changed, builtin)


def test_clear_cache_forgets_loaded_libraries(fresh_library_cache):
    first = rabbit.Model.load("rabbit").library
    assert rabbit.Model.load("rabbit").library is first
    _library.clear_cache()
    assert not _library._CACHE
    assert rabbit.Model.load("rabbit").library is not first


# ---------------------------------------------------------------- input validation


@pytest.fixture(params=["native", "casadi"])
def backend_model(request, model, casadi_model):
    if request.param == "native":
        _native_or_skip(model)
        return model
    return casadi_model


def test_wrong_input_size_is_a_clear_value_error(backend_model):
    m = backend_model
    q = np.full(5, 1.5)
    for bad in (np.zeros(4), np.zeros(6), np.zeros((5, 2)), [], 1.0):
        with pytest.raises(ValueError, match=r"rabbit_mass_matrix: input 'q' needs 5 values"):
            m.mass_matrix(bad)
    with pytest.raises(ValueError, match=r"rabbit_forward_dynamics: input 'u' needs 4 values"):
        m.forward_dynamics(q, q, np.zeros(5))
    with pytest.raises(ValueError, match=r"rabbit_impact_map: input 'dq' needs 5 values"):
        m.impact_map(q, np.zeros(3))


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_input_is_a_clear_value_error(backend_model, bad):
    m = backend_model
    q = np.full(5, 1.5)
    dq = np.zeros(5)
    dq[2] = bad
    with pytest.raises(ValueError, match=r"rabbit_bias: input 'dq' contains NaN or inf"):
        m.bias(q, dq)
    with pytest.raises(ValueError, match=r"rabbit_forward_dynamics: input 'tau_dist'"):
        m.forward_dynamics(q, np.zeros(5), np.zeros(4), np.array([0, bad, 0, 0]))


def test_accepted_input_forms(backend_model):
    """Lists and column vectors of the right size are fine; outputs have manifest shapes."""
    m = backend_model
    q = [1.7, 1.9, 1.6, 1.3, 1.2]
    D = m.mass_matrix(q)
    assert D.shape == (5, 5)
    np.testing.assert_array_equal(m.mass_matrix(np.array(q).reshape(5, 1)), D)
    assert m.gravity_vector(q).shape == (5,)
    with pytest.raises(TypeError, match="takes 1 inputs"):
        m.library["rabbit_mass_matrix"](q, q)
    with pytest.raises(KeyError, match="available"):
        m.library["rabbit_no_such_function"]


def test_forward_dynamics_extension_equals_the_ctypes_binding():
    """Model.forward_dynamics through the compiled extension (rabbit._fastcall) gives the
    checked ctypes binding's ddq bit for bit, takes None for u and tau_dist, and leaves
    what it cannot do exactly (lists, other dtypes, strides, NaN) to the checked path."""
    from rabbit._fastcall import extension

    model = rabbit.Model.load()
    if model.backend != "native" or extension() is None:
        pytest.skip("no native backend or no Python headers for the extension")
    assert model.forward_dynamics.__name__ == "forward_dynamics" and hasattr(
        model.forward_dynamics, "spec"
    )
    rng = np.random.default_rng(5)
    for _ in range(50):
        q, dq = random_configuration(rng), rng.normal(size=5)
        u, tau = rng.normal(size=4) * 50, rng.normal(size=4)
        checked = model._fd(q, dq, u, tau)[0]
        assert np.array_equal(model.forward_dynamics(q, dq, u, tau), checked)
        zero = model._fd(q, dq, np.zeros(4), np.zeros(4))[0]
        assert np.array_equal(model.forward_dynamics(q, dq), zero)
        assert np.array_equal(model.forward_dynamics(list(q), dq, u, tau), checked)
        assert np.array_equal(model.forward_dynamics(np.repeat(q, 2)[::2], dq, u, tau), checked)
    with pytest.raises(ValueError, match="'dq' contains NaN"):
        model.forward_dynamics(q, np.full(5, np.nan), u, tau)
    with pytest.raises(ValueError, match="'u' needs 4 values"):
        model.forward_dynamics(q, dq, np.ones(5), tau)
