"""Model parameters: one typed dataclass, loaded and validated from a TOML model file.

Pure Python (no CasADi): the runtime imports this module too.
"""

from __future__ import annotations

import hashlib
import math
import sys
from dataclasses import dataclass
from pathlib import Path

from .sources import codegen_sources_hash as codegen_sources_hash

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

CODEGEN_DIR = Path(__file__).resolve().parent
MODELS_DIR = CODEGEN_DIR.parent / "rabbit" / "models"

LINK_KEYS = ("length", "mass", "inertia", "com")
PLANT_LINKS = ("torso", "femur", "tibia")
PLANT_PARAM_NAMES = tuple(f"{link}.{key}" for link in PLANT_LINKS for key in LINK_KEYS)
"""The 12 link parameters a plant takes at run time (rabbit_plant_<f>(..., params)), in order."""
N_PLANT_PARAMS = len(PLANT_PARAM_NAMES)
ACTUATOR_KEYS = ("rotor_inertia", "gear_ratio", "include_rotor_inertia")
TOP_KEYS = ("name", "gravity", "torso", "femur", "tibia", "actuators")


class ModelFileError(ValueError):
    """A model file is malformed, incomplete or physically invalid."""


@dataclass(frozen=True)
class Link:
    """One rigid link.

    length [m] > 0; mass [kg] > 0; inertia [kg m^2] > 0 about its own COM;
    com [m] in [0, length]: distance of the COM from the joint nearer the hip
    (torso: above the hip; femur: below the hip; tibia: below the knee).
    """

    length: float
    mass: float
    inertia: float
    com: float


@dataclass(frozen=True)
class ModelParams:
    """The five-link biped: torso, two femurs, two tibias (legs identical), point feet.

    gravity [m/s^2] > 0. rotor_inertia [kg m^2] and gear_ratio [-] give the reflected
    inertia J_r N^2 added on each relative joint angle when include_rotor_inertia is true.
    """

    name: str
    gravity: float
    torso: Link
    femur: Link
    tibia: Link
    rotor_inertia: float = 0.0
    gear_ratio: float = 1.0
    include_rotor_inertia: bool = False
    source: str = ""
    sha256: str = ""

    @property
    def total_mass(self) -> float:
        return self.torso.mass + 2.0 * (self.femur.mass + self.tibia.mass)

    @property
    def reflected_inertia(self) -> float:
        """J_r N^2 on each relative joint, or 0 when the option is off."""
        if not self.include_rotor_inertia:
            return 0.0
        return self.rotor_inertia * self.gear_ratio**2


def resolve_model_path(name_or_path: str | Path) -> Path:
    """A built-in model name (e.g. "rabbit") or a path to a TOML file."""
    candidate = Path(name_or_path)
    if candidate.suffix == ".toml" or len(candidate.parts) > 1:
        if not candidate.is_file():
            raise ModelFileError(f"model file {candidate}: no such file")
        return candidate.resolve()
    builtin = MODELS_DIR / f"{name_or_path}.toml"
    if not builtin.is_file():
        known = ", ".join(sorted(p.stem for p in MODELS_DIR.glob("*.toml")))
        raise ModelFileError(
            f"unknown model {str(name_or_path)!r}: built-in models are {known}, "
            "or pass a path to a .toml file"
        )
    return builtin


def _number(
    path: Path, key: str, value: object, *, positive: bool, allow_zero: bool = False
) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ModelFileError(f"{path}: key '{key}' must be a number, got {value!r}")
    value = float(value)
    if not math.isfinite(value):
        raise ModelFileError(f"{path}: key '{key}' must be finite, got {value}")
    if positive and (value < 0 or (value == 0 and not allow_zero)):
        bound = ">= 0" if allow_zero else "> 0"
        raise ModelFileError(f"{path}: key '{key}' must be {bound} (physically), got {value}")
    return value


def _check_keys(path: Path, where: str, table: dict, expected: tuple[str, ...]) -> None:
    unknown = sorted(set(table) - set(expected))
    if unknown:
        raise ModelFileError(
            f"{path}: unknown key(s) {', '.join(repr(where + k) for k in unknown)}; "
            f"expected {', '.join(expected)}"
        )
    missing = [k for k in expected if k not in table]
    if missing:
        raise ModelFileError(
            f"{path}: missing key(s) {', '.join(repr(where + k) for k in missing)}"
        )


def _link(path: Path, name: str, table: object) -> Link:
    if not isinstance(table, dict):
        raise ModelFileError(f"{path}: '{name}' must be a table [{name}]")
    _check_keys(path, f"{name}.", table, LINK_KEYS)
    values = {
        k: _number(path, f"{name}.{k}", table[k], positive=True, allow_zero=(k == "com"))
        for k in LINK_KEYS
    }
    if values["com"] > values["length"]:
        raise ModelFileError(
            f"{path}: key '{name}.com' = {values['com']} lies beyond the link "
            f"(length {values['length']}); it must be in [0, length]"
        )
    return Link(**values)


def load_model(name_or_path: str | Path) -> ModelParams:
    """Load and validate a model file; errors name the file, the key and the problem."""
    path = resolve_model_path(name_or_path)
    raw = path.read_bytes()
    try:
        data = tomllib.loads(raw.decode("utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise ModelFileError(f"{path}: not valid TOML: {exc}") from None
    _check_keys(path, "", data, TOP_KEYS)
    if not isinstance(data["name"], str) or not data["name"]:
        raise ModelFileError(f"{path}: key 'name' must be a non-empty string")
    actuators = data["actuators"]
    if not isinstance(actuators, dict):
        raise ModelFileError(f"{path}: 'actuators' must be a table [actuators]")
    _check_keys(path, "actuators.", actuators, ACTUATOR_KEYS)
    include = actuators["include_rotor_inertia"]
    if not isinstance(include, bool):
        raise ModelFileError(
            f"{path}: key 'actuators.include_rotor_inertia' must be true or false, got {include!r}"
        )
    return ModelParams(
        name=data["name"],
        gravity=_number(path, "gravity", data["gravity"], positive=True),
        torso=_link(path, "torso", data["torso"]),
        femur=_link(path, "femur", data["femur"]),
        tibia=_link(path, "tibia", data["tibia"]),
        rotor_inertia=_number(
            path,
            "actuators.rotor_inertia",
            actuators["rotor_inertia"],
            positive=True,
            allow_zero=True,
        ),
        gear_ratio=_number(path, "actuators.gear_ratio", actuators["gear_ratio"], positive=True),
        include_rotor_inertia=include,
        source=str(path),
        sha256=hashlib.sha256(raw).hexdigest(),
    )


def plant_param_vector(p: ModelParams) -> list[float]:
    """The 12 plant parameters of a model (PLANT_PARAM_NAMES order)."""
    return [float(getattr(getattr(p, link), key)) for link in PLANT_LINKS for key in LINK_KEYS]
