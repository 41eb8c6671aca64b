"""Model files: the built-in parameter sets, and refusal of bad files with a precise message."""

from __future__ import annotations

import hashlib
import re
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import MODELS_DIR, REPO_ROOT

import rabbit
from rabbit_codegen.params import ModelFileError, load_model

RABBIT_TOML = (MODELS_DIR / "rabbit.toml").read_text(encoding="utf-8")


# ---------------------------------------------------------------- the built-in models


def test_rabbit_parameters_are_the_spec_table():
    """SPEC section 2 (Chevallereau et al. 2003)."""
    p = load_model("rabbit")
    assert p.name == "rabbit"
    assert p.gravity == 9.81
    assert (p.torso.length, p.torso.mass, p.torso.inertia, p.torso.com) == (0.625, 12.0, 1.33, 0.24)
    assert (p.femur.length, p.femur.mass, p.femur.inertia, p.femur.com) == (0.40, 6.8, 0.47, 0.11)
    assert (p.tibia.length, p.tibia.mass, p.tibia.inertia, p.tibia.com) == (0.40, 3.2, 0.20, 0.24)
    assert p.total_mass == pytest.approx(32.0)
    assert (p.rotor_inertia, p.gear_ratio, p.include_rotor_inertia) == (3.32e-4, 50.0, False)
    assert p.reflected_inertia == 0.0


def test_uniform_model_has_uniform_links():
    """Same lengths and masses as RABBIT, COM at mid-link, I = m l^2 / 12."""
    p, ref = load_model("rabbit-uniform"), load_model("rabbit")
    assert p.name == "rabbit-uniform" and p.gravity == ref.gravity
    for name in ("torso", "femur", "tibia"):
        link, ref_link = getattr(p, name), getattr(ref, name)
        assert (link.length, link.mass) == (ref_link.length, ref_link.mass)
        assert link.com == pytest.approx(link.length / 2, rel=1e-15)
        assert link.inertia == pytest.approx(link.mass * link.length**2 / 12, rel=1e-14)


def test_model_records_file_and_hash():
    p = load_model("rabbit")
    path = MODELS_DIR / "rabbit.toml"
    assert Path(p.source) == path.resolve()
    assert p.sha256 == hashlib.sha256(path.read_bytes()).hexdigest()
    assert load_model(path) == p  # by path or by name


def test_model_error_is_a_value_error_exported_by_rabbit():
    assert issubclass(ModelFileError, ValueError)
    assert rabbit.ModelFileError is ModelFileError


# ---------------------------------------------------------------- bad files


def _replace(text: str, old: str, new: str, count: int = 1) -> str:
    assert text.count(old) >= count, f"{old!r} not in the model file"
    return text.replace(old, new, count)


def _in_table(text: str, table: str, old: str, new: str) -> str:
    """Replace the first `old` after the header [table]."""
    header = f"[{table}]"
    start = text.index(header)
    rest = text[start:]
    assert old in rest, f"{old!r} not in [{table}]"
    return text[:start] + rest.replace(old, new, 1)


BAD_FILES = {
    # case: (edit of rabbit.toml, regex the message must match besides the file name)
    "missing link key": (
        lambda t: _in_table(t, "femur", "mass = 6.8\n", ""),
        r"missing key.*'femur\.mass'",
    ),
    "missing top-level key": (lambda t: _replace(t, "gravity = 9.81\n", ""), r"missing.*'gravity'"),
    "missing table": (
        lambda t: t[: t.index("[actuators]")],
        r"missing.*'actuators'",
    ),
    "missing actuator key": (
        lambda t: _replace(t, "gear_ratio = 50.0\n", ""),
        r"missing.*'actuators\.gear_ratio'",
    ),
    "unknown link key": (
        lambda t: _in_table(t, "torso", "mass = 12.0\n", "mass = 12.0\ncolour = 3\n"),
        r"unknown key.*'torso\.colour'",
    ),
    "unknown top-level key": (
        lambda t: _replace(t, "gravity = 9.81\n", "gravity = 9.81\nfriction = 0.8\n"),
        r"unknown key.*'friction'",
    ),
    "negative mass": (
        lambda t: _in_table(t, "tibia", "mass = 3.2", "mass = -3.2"),
        r"'tibia\.mass'.*-3\.2",
    ),
    "zero length": (
        lambda t: _in_table(t, "femur", "length = 0.40", "length = 0"),
        r"'femur\.length'.*> 0",
    ),
    "negative inertia": (
        lambda t: _in_table(t, "torso", "inertia = 1.33", "inertia = -1.33"),
        r"'torso\.inertia'",
    ),
    "negative gravity": (
        lambda t: _replace(t, "gravity = 9.81", "gravity = -9.81"),
        r"'gravity'",
    ),
    "com beyond the link": (
        lambda t: _in_table(t, "femur", "com = 0.11", "com = 0.45"),
        r"'femur\.com'.*beyond the link",
    ),
    "negative com": (
        lambda t: _in_table(t, "tibia", "com = 0.24", "com = -0.01"),
        r"'tibia\.com'",
    ),
    "non-numeric value": (
        lambda t: _in_table(t, "tibia", "mass = 3.2", 'mass = "heavy"'),
        r"'tibia\.mass' must be a number.*heavy",
    ),
    "boolean as a number": (
        lambda t: _replace(t, "gravity = 9.81", "gravity = true"),
        r"'gravity' must be a number",
    ),
    "nan": (
        lambda t: _in_table(t, "torso", "inertia = 1.33", "inertia = nan"),
        r"'torso\.inertia' must be finite",
    ),
    "non-boolean switch": (
        lambda t: _replace(t, "include_rotor_inertia = false", "include_rotor_inertia = 1"),
        r"'actuators\.include_rotor_inertia' must be true or false",
    ),
    "empty name": (lambda t: _replace(t, 'name = "rabbit"', 'name = ""'), r"'name'"),
    "malformed TOML": (
        lambda t: _in_table(t, "femur", "mass = 6.8", "mass = = 6.8"),
        r"not valid TOML",
    ),
    "not UTF-8": (lambda t: t.replace("name = ", "# \udcff\nname = ", 1), r"not valid TOML"),
}


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_bad_model_file_is_refused_with_file_and_key(case, tmp_path):
    edit, pattern = BAD_FILES[case]
    path = tmp_path / "bad.toml"
    path.write_bytes(edit(RABBIT_TOML).encode("utf-8", errors="surrogateescape"))
    with pytest.raises(ModelFileError) as info:
        load_model(path)
    message = str(info.value)
    assert str(path) in message, f"{case}: the message does not name the file: {message}"
    assert re.search(pattern, message), f"{case}: {message!r} does not match {pattern!r}"


def test_com_at_the_joint_is_accepted(tmp_path):
    path = tmp_path / "com0.toml"
    path.write_text(_in_table(RABBIT_TOML, "tibia", "com = 0.24", "com = 0"), encoding="utf-8")
    assert load_model(path).tibia.com == 0.0


def test_com_at_the_far_end_is_accepted(tmp_path):
    path = tmp_path / "com-end.toml"
    path.write_text(_in_table(RABBIT_TOML, "femur", "com = 0.11", "com = 0.40"), encoding="utf-8")
    p = load_model(path)
    assert p.femur.com == p.femur.length


def test_table_link_must_be_a_table(tmp_path):
    text = RABBIT_TOML[: RABBIT_TOML.index("[torso]")]
    text = text.replace("gravity = 9.81\n", "gravity = 9.81\ntorso = 3\n")
    text += RABBIT_TOML[RABBIT_TOML.index("[femur]") :]
    path = tmp_path / "bad.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ModelFileError, match=r"'torso' must be a table") as info:
        load_model(path)
    assert str(path) in str(info.value)


def test_unknown_model_name_lists_the_built_in_models():
    with pytest.raises(ModelFileError) as info:
        load_model("no-such-robot")
    message = str(info.value)
    assert "'no-such-robot'" in message
    for builtin in ("rabbit", "rabbit-uniform"):
        assert builtin in message


def test_missing_model_path_is_named(tmp_path):
    path = tmp_path / "absent.toml"
    with pytest.raises(ModelFileError, match="no such file") as info:
        load_model(path)
    assert str(path) in str(info.value)


def test_runtime_refuses_bad_model_file_before_building(tmp_path, monkeypatch, fresh_library_cache):
    cache = tmp_path / "cache"
    monkeypatch.setenv("RABBIT_CACHE_DIR", str(cache))
    path = tmp_path / "bad.toml"
    path.write_text(_in_table(RABBIT_TOML, "tibia", "mass = 3.2", "mass = -3.2"), encoding="utf-8")
    with pytest.raises(rabbit.ModelFileError, match=r"tibia\.mass"):
        rabbit.Model.load(path)
    with pytest.raises(rabbit.ModelFileError, match="no-such-robot"):
        rabbit.Model.load("no-such-robot")
    assert not cache.exists()  # nothing generated or built


def test_codegen_cli_reports_bad_model_file(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(_in_table(RABBIT_TOML, "femur", "com = 0.11", "com = 0.45"), encoding="utf-8")
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "rabbit_codegen", "--model", str(path), "--out", str(out)],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2, proc.stdout + proc.stderr
    assert "femur.com" in proc.stderr and str(path) in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1, proc.stderr
    assert not out.exists()
