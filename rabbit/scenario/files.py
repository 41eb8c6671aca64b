"""Reading a scenario TOML file (a built-in name or a path) into a validated Scenario."""

from __future__ import annotations

import sys
from dataclasses import fields, replace
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

from .checks import _NONNEGATIVE, _check_table, _err, _finite, _integer, _torque_limit
from .ranges import out_of_range
from .tables import (
    KNOBS,
    SCENARIOS_DIR,
    Critic,
    Demand,
    Disturbance,
    HighLevel,
    LowLevel,
    Plant,
    Scenario,
    ScenarioError,
)

_TABLES = {
    "demand": Demand,
    "high_level": HighLevel,
    "critic": Critic,
    "low_level": LowLevel,
    "disturbance": Disturbance,
    "plant": Plant,
}
_TOP = ("name", "description", "gait", "model", "steps", "knobs", "torque_limit", *_TABLES)


def _table(path, name, cls, raw):
    if not isinstance(raw, dict):
        raise _err(path, name, "must be a table")
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(raw) - set(known))
    if unknown:
        raise _err(path, f"{name}.{unknown[0]}", f"unknown key; {name} takes {', '.join(known)}")
    out = {}
    for k, v in raw.items():
        key = f"{name}.{k}"
        default = getattr(cls(), k)
        if isinstance(default, bool):
            if not isinstance(v, bool):
                raise _err(path, key, f"must be true or false, got {v!r}")
            out[k] = v
        elif isinstance(default, str):
            if not isinstance(v, str):
                raise _err(path, key, f"must be a string, got {v!r}")
            out[k] = v
        elif k == "changes":
            if not isinstance(v, list):
                raise _err(path, key, "must be a list of [after_step, speed] pairs")
            pairs = []
            for item in v:
                if not (isinstance(item, list) and len(item) == 2):
                    raise _err(path, key, f"each change must be [after_step, speed], got {item!r}")
                pairs.append(
                    (_integer(path, key, item[0]), _finite(path, key, item[1], positive=True))
                )
            out[k] = tuple(pairs)
        elif isinstance(default, tuple):
            if not (isinstance(v, list) and len(v) == len(default)):
                raise _err(path, key, f"must be a list of {len(default)} numbers, got {v!r}")
            nonneg = name == "disturbance"
            out[k] = tuple(_finite(path, key, x, positive=not nonneg) for x in v)
        elif isinstance(default, int):
            out[k] = _integer(path, key, v, minimum=1 if k == "substeps" else 0)
        elif cls is Plant and k == "torque_limit":
            out[k] = _torque_limit(path, key, v)
        else:
            signed = k in ("amplitude",)
            out[k] = _finite(
                path,
                key,
                v,
                positive=not signed and k not in _NONNEGATIVE,
                nonneg=k in _NONNEGATIVE,
            )
    obj = cls(**out)
    _check_table(path, name, obj)
    return obj


def resolve_scenario_path(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.is_dir():
        raise ScenarioError(f"scenario file {p}: is a folder; give a .toml file or a built-in name")
    if p.suffix == ".toml" or len(p.parts) > 1:
        if not p.is_file():
            raise ScenarioError(f"scenario file {p}: no such file; check the path")
        return p
    builtin = SCENARIOS_DIR / f"{name_or_path}.toml"
    if not builtin.is_file():
        known = ", ".join(sorted(q.stem for q in SCENARIOS_DIR.glob("*.toml")))
        raise ScenarioError(
            f"unknown scenario {str(name_or_path)!r}: built-in scenarios are "
            f"{known}, or pass a path to a .toml file"
        )
    return builtin


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Load and validate a scenario (built-in name or TOML path)."""
    path = resolve_scenario_path(name_or_path)
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    unknown = sorted(set(raw) - set(_TOP))
    if unknown:
        raise _err(path, unknown[0], f"unknown key; a scenario takes {', '.join(_TOP)}")
    if "name" not in raw or not isinstance(raw["name"], str) or not raw["name"]:
        raise _err(path, "name", "missing or not a non-empty string")
    kw: dict = {"name": raw["name"], "source": str(path)}
    for key in ("description", "gait", "model"):
        if key in raw:
            if not isinstance(raw[key], str):
                raise _err(path, key, f"must be a string, got {raw[key]!r}")
            kw[key] = raw[key]
    if "model" in kw:
        from rabbit_codegen.model_files import load_model_file
        from rabbit_codegen.params import ModelFileError

        try:
            load_model_file(kw["model"])
        except (ModelFileError, OSError) as exc:
            raise _err(path, "model", f"{exc} (the controller's robot)") from None
    if "steps" in raw:
        kw["steps"] = _integer(path, "steps", raw["steps"], minimum=1)
        if (problem := out_of_range("steps", kw["steps"])) is not None:
            raise _err(path, "steps", problem)
    if "knobs" in raw:
        knobs = raw["knobs"]
        if not (
            isinstance(knobs, list)
            and 1 <= len(knobs) <= len(KNOBS)
            and all(k in KNOBS for k in knobs)
            and len(set(knobs)) == len(knobs)
        ):
            raise _err(path, "knobs", f"must be 1 to 3 distinct of {KNOBS}, got {knobs!r}")
        kw["knobs"] = tuple(knobs)
    for name, cls in _TABLES.items():
        if name in raw:
            kw[name] = _table(path, name, cls, raw[name])
    if "torque_limit" in raw:  # the older top-level key: the plant's torque limit
        legacy = _torque_limit(path, "torque_limit", raw["torque_limit"])
        plant = kw.get("plant", Plant())
        if "torque_limit" in raw.get("plant", {}) and plant.torque_limit != legacy:
            raise _err(
                path,
                "torque_limit",
                f"{legacy:g} disagrees with plant.torque_limit = {plant.torque_limit:g}; "
                "give only plant.torque_limit",
            )
        kw["plant"] = replace(plant, torque_limit=legacy)
    return Scenario(**kw)
