"""Model files by name or path, TOML or URDF: one entry point for every layer.

A built-in name (rabbit/models/NAME.toml) or a .toml path is read by rabbit_codegen.params.
A .urdf path is read by rabbit_codegen.urdf and written once, as the model file it
describes, to CACHE/models/NAME-HASH.toml; that file is the model from then on (its
`source`, and its sha256 keys the generated C). So the generated C, the compiled library and
a gait family's model hash are the same for a URDF and for the TOML it translates to.

`model_hash(p)`: a hash of the physical parameters alone (not of the file's text or
comments), recorded by gait families to refuse their use with another robot.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

from .params import ModelFileError, ModelParams, load_model, resolve_model_path
from .urdf import GRAVITY, UrdfWalker, read_urdf

MODEL_SUFFIXES = (".toml", ".urdf")


def default_cache_dir() -> Path:
    """RABBIT_CACHE_DIR, else ~/.cache/rabbit (XDG_CACHE_HOME respected)."""
    if "RABBIT_CACHE_DIR" in os.environ:
        return Path(os.environ["RABBIT_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "rabbit"


def is_urdf(name_or_path: str | Path) -> bool:
    return Path(name_or_path).suffix.lower() == ".urdf"


def model_toml(w: UrdfWalker, source: str = "") -> str:
    """The model file (TOML) of a URDF walker; every number exact (repr)."""
    lines = [
        f"# Translated from the URDF {source or 'file'} by rabbit_codegen.urdf.",
        "# Point feet; gravity 9.81 m/s^2 by convention (URDF has none); the transmissions'",
        "# rotor inertia is recorded but not included (as rabbit.toml and Pinocchio do).",
        f"name = {_quote(w.name)}",
        f"gravity = {GRAVITY!r}",
    ]
    for part in ("torso", "femur", "tibia"):
        link = getattr(w, part)
        lines += ["", f"[{part}]"]
        lines += [f"{k} = {getattr(link, k)!r}" for k in ("length", "mass", "inertia", "com")]
    lines += [
        "",
        "[actuators]",
        f"rotor_inertia = {w.rotor_inertia!r}",
        f"gear_ratio = {w.gear_ratio!r}",
        "include_rotor_inertia = false",
    ]
    return "\n".join(lines) + "\n"


def _quote(text: str) -> str:
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def urdf_model_file(path: str | Path, cache_dir: Path | None = None) -> Path:
    """The cached model file (TOML) a URDF translates to, written once (atomically)."""
    path = Path(path)
    if not path.is_file():
        raise ModelFileError(f"model file {path}: no such file")
    text = model_toml(read_urdf(path), path.name)
    digest = hashlib.sha256(text.encode()).hexdigest()[:12]
    target = (cache_dir or default_cache_dir()) / "models" / f"{path.stem}-{digest}.toml"
    if not target.is_file():
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_suffix(f".tmp{os.getpid()}")
        tmp.write_text(text)
        os.replace(tmp, target)
    return target


def resolve_model_file(name_or_path: str | Path, cache_dir: Path | None = None) -> Path:
    """The model file (TOML) of a built-in name, a .toml path or a .urdf path."""
    if is_urdf(name_or_path):
        return urdf_model_file(name_or_path, cache_dir)
    try:
        return resolve_model_path(name_or_path)
    except ModelFileError as exc:
        text = str(exc)
        if text.endswith("or pass a path to a .toml file"):
            text = text.removesuffix(".toml file") + ".toml or .urdf file"
        raise ModelFileError(text) from None


def load_model_file(name_or_path: str | Path, cache_dir: Path | None = None) -> ModelParams:
    """ModelParams of a built-in name, a .toml or a .urdf path (errors: ModelFileError)."""
    if isinstance(name_or_path, ModelParams):
        return name_or_path
    return load_model(resolve_model_file(name_or_path, cache_dir))


def model_hash(p: ModelParams) -> str:
    """sha256 of the physical parameters (gravity, links, actuators), not of the file text."""
    values = [p.gravity, p.rotor_inertia, p.gear_ratio, float(p.include_rotor_inertia)]
    for part in ("torso", "femur", "tibia"):
        link = getattr(p, part)
        values += [link.length, link.mass, link.inertia, link.com]
    return hashlib.sha256(" ".join(repr(float(v)) for v in values).encode()).hexdigest()
