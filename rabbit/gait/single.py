"""A single gait: its file, its limits and margins, and the Gait object over the generated
HZD functions (the gait family builds on it: rabbit.gait.family)."""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rabbit_codegen.constants import DEFAULT_LIMITS, MARGIN_NAMES, REASONS, decode_violations

from .._library import Library, load_library
from .errors import InvalidGaitError, UnknownGaitError
from .file_checks import checked_gait
from .model_record import check_gait_model

GAITS_DIR = Path(__file__).resolve().parent.parent / "gaits"
REASON_TEXT = dict(REASONS)
HZD_KEYS = ("speed", "step_time", "step_length", "delta2", "zeta_minus", "W_minus")


@dataclass(frozen=True)
class Limits:
    """Contact and actuator limits of the validity verdict."""

    mu: float = DEFAULT_LIMITS[0]  # friction coefficient [-]
    min_normal_force: float = DEFAULT_LIMITS[1]  # [N]
    min_clearance_mid: float = DEFAULT_LIMITS[2]  # swing foot, sigma in [0.25, 0.75] [m]
    torque_limit: float = DEFAULT_LIMITS[3]  # reference limit, a warning only [N m]

    def as_array(self) -> np.ndarray:
        return np.array([self.mu, self.min_normal_force, self.min_clearance_mid, self.torque_limit])


@dataclass(frozen=True)
class Margins:
    """Margins along the orbit (rabbit_codegen.constants.MARGIN_DOCS) and the verdict."""

    values: dict
    valid: bool
    reasons: list = field(default_factory=list)
    warnings: list = field(default_factory=list)

    def explain(self) -> str:
        if self.valid and not self.warnings:
            return "valid"
        parts = [f"{r}: {REASON_TEXT[r]}" for r in self.reasons + self.warnings]
        return ("valid with warnings; " if self.valid else "invalid; ") + "; ".join(parts)


def gait_path(name: str | Path) -> Path:
    """rabbit/gaits/NAME.json for a committed name, else the path itself (must exist)."""
    path = Path(name)
    looks_like_path = path.suffix == ".json" or len(path.parts) > 1
    if looks_like_path:
        if path.is_dir():
            raise UnknownGaitError(f"gait file {path}: is a folder; give a .json gait file")
        if not path.is_file():
            raise UnknownGaitError(
                f"gait file {path}: no such file; give an existing .json file or a committed "
                f"gait name ({_known()})"
            )
        return path
    path = GAITS_DIR / f"{name}.json"
    if not path.is_file():
        raise UnknownGaitError(f"unknown gait {str(name)!r}: committed gaits are {_known()}")
    return path


def _known() -> str:
    return ", ".join(sorted(p.stem for p in GAITS_DIR.glob("*.json"))) or "none"


def _check_beta(path: Path, key: str, beta) -> None:
    try:
        arr = np.array(beta, dtype=float)
    except (TypeError, ValueError):
        raise UnknownGaitError(
            f"{path}: key '{key}': must be 4 rows of M+1 numbers; fix or regenerate the file"
        ) from None
    if arr.ndim != 2 or arr.shape[0] != 4 or arr.shape[1] < 4:
        raise UnknownGaitError(
            f"{path}: key '{key}': must be 4 x (M+1) numbers with M >= 3, got shape "
            f"{arr.shape}; fix or regenerate the file"
        )
    if not np.isfinite(arr).all():
        raise UnknownGaitError(
            f"{path}: key '{key}': contains NaN or inf; fix or regenerate the file"
        )


def read_gait_file(path: Path) -> dict:
    """The JSON of a gait or family file; a malformed file names itself in the error."""
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as exc:
        raise UnknownGaitError(
            f"{path}: not a valid gait file (JSON: {exc}); fix or regenerate the file"
        ) from None
    if not isinstance(data, dict) or not ("beta" in data or "members" in data):
        raise UnknownGaitError(f"{path}: not a gait file (needs 'beta' or 'members')")
    if "beta" in data and data.get("kind") != "family":
        _check_beta(path, "beta", data["beta"])
    if data.get("kind") == "family":
        members = data.get("members")
        if not isinstance(members, list) or len(members) < 2:
            raise UnknownGaitError(
                f"{path}: key 'members': must be a list of at least 2 gaits; fix or "
                "regenerate the file"
            )
        for i, m in enumerate(members):
            if not isinstance(m, dict) or "beta" not in m:
                raise UnknownGaitError(f"{path}: key 'members[{i}]': needs 'beta'")
            _check_beta(path, f"members[{i}].beta", m["beta"])
    return data


class Gait:
    """A gait of degree M on a model; `Gait.load("paper")` loads a committed nominal gait."""

    def __init__(
        self,
        beta,
        *,
        model: str | Path = "rabbit",
        name: str = "custom",
        library: Library | None = None,
        meta: dict | None = None,
    ):
        beta = np.array(beta, dtype=float)
        if beta.ndim != 2 or beta.shape[0] != 4 or beta.shape[1] < 4:
            raise ValueError(f"beta must be 4 x (M+1) with M >= 3, got shape {beta.shape}")
        if not np.isfinite(beta).all():
            raise ValueError("beta contains NaN or inf")
        if beta[3, 0] == beta[3, -1]:
            raise ValueError(
                f"theta- = beta[3, 0] equals theta+ = beta[3, M] = {beta[3, 0]}: the phase "
                "sigma = (theta - theta+) / (theta- - theta+) is undefined"
            )
        self.beta = beta
        self.M = beta.shape[1] - 1
        self.name = name
        self.meta = meta or {}
        self._lib = library or load_library(model)
        check_gait_model(self.meta, self._lib.params, f"gait '{name}'")
        prefix = f"rabbit_gait_m{self.M}"
        if f"{prefix}_speed" not in self._lib:
            degrees = sorted(
                {
                    int(k.split("_m")[1].split("_")[0])
                    for k in self._lib.functions
                    if k.startswith("rabbit_gait_m")
                }
            )
            raise ValueError(f"no generated gait functions for M = {self.M}; generated: {degrees}")
        f = self._lib.functions
        self._hzd = f[f"{prefix}_hzd"]
        self._speed = f[f"{prefix}_speed"]
        self._speed_char = f[f"{prefix}_speed_char"]
        self._char = f[f"{prefix}_characterize"]
        self._margins = f[f"{prefix}_margins"]
        self._orbit = f[f"{prefix}_orbit"]
        self._invariant = f[f"{prefix}_invariant"]

    @classmethod
    def load(cls, name: str = "paper", *, model: str | Path = "rabbit") -> Gait:
        """A committed nominal gait (rabbit/gaits/NAME.json) or a path to such a file."""
        path = gait_path(name)
        data = read_gait_file(path)
        if data.get("kind") == "family":
            raise UnknownGaitError(
                f"{path} is a gait family: give a single gait (e.g. paper), or load it with "
                "rabbit.gait.load_gait() or GaitFamily"
            )
        return checked_gait(
            path,
            data,
            lambda beta: cls(beta, model=model, name=data.get("name", path.stem), meta=data),
        )

    @classmethod
    def from_free_data(cls, q_minus, interior, **kw) -> Gait:
        """Impact-invariant gait from the pre-impact pose and interior columns (eq. 18-19)."""
        interior = np.atleast_2d(np.asarray(interior, dtype=float))
        q_minus = np.asarray(q_minus, dtype=float)
        if q_minus.shape != (5,):
            raise ValueError(f"q_minus must be the 5 pre-impact angles, got shape {q_minus.shape}")
        if q_minus[0] == q_minus[4]:
            raise ValueError(
                f"theta- = q_minus[0] equals theta+ = q_minus[4] = {q_minus[0]}: no step"
            )
        M = interior.shape[1] + 2
        lib = kw.pop("library", None) or load_library(kw.get("model", "rabbit"))
        beta = lib[f"rabbit_gait_m{M}_invariant"](q_minus, interior)[0]
        return cls(beta, library=lib, **kw)

    @property
    def library(self) -> Library:
        return self._lib

    @property
    def theta_plus(self) -> float:
        return float(self.beta[3, self.M])

    @property
    def theta_minus(self) -> float:
        return float(self.beta[3, 0])

    def hzd(self) -> dict[str, float]:
        """Fixed point of the HZD: speed, step_time, step_length, delta2, zeta_minus, W_minus."""
        return {k: float(v[0]) for k, v in zip(HZD_KEYS, self._hzd(self.beta))}

    def margins(self, limits: Limits = Limits()) -> Margins:
        values, mask = self._margins(self.beta, limits.as_array())
        failures, warnings = decode_violations(mask[0])
        return Margins(
            dict(zip(MARGIN_NAMES, map(float, values))), not failures, failures, warnings
        )

    def _require_valid(self) -> None:
        m = self.margins()
        if not m.valid:
            raise InvalidGaitError(f"gait '{self.name}' has no valid orbit: {m.explain()}")

    def speed(self, *, check: bool = True) -> float:
        """F(beta) [m/s]; raises InvalidGaitError (never NaN) when the orbit is invalid."""
        if check:
            self._require_valid()
        return float(self._speed(self.beta)[0][0])

    def speed_jacobian(self) -> np.ndarray:
        """dF/dbeta (4 x (M+1)) [m/s/rad] by AD."""
        return self._speed(self.beta)[1].reshape((4, self.M + 1), order="F")

    def nominal_characterization(self) -> np.ndarray:
        """beta_c = (torso angle at impact [rad], step length [m]) of this gait: q3- and the
        swing-foot x of the pre-impact pose (theta-, beta_M)."""
        q_minus = np.concatenate([[self.theta_minus], self.beta[:, self.M]])
        points, _ = self._lib["rabbit_kinematics"](q_minus)
        return np.array([self.beta[1, self.M], points[0, 4]])

    def characterize(self, beta_c) -> np.ndarray:
        """beta of the characterization map around this gait."""
        return self._char(beta_c, self.beta)[0]

    def from_characterization(self, beta_c, name: str | None = None) -> Gait:
        """The gait at beta_c = (torso angle at impact, step length), built around this one."""
        return Gait(
            self.characterize(beta_c),
            library=self._lib,
            name=name or f"{self.name}@{np.round(beta_c, 4).tolist()}",
        )

    def speed_characterization(self, beta_c) -> tuple[float, np.ndarray, np.ndarray]:
        """(F, dF/dbeta_c (2,), beta) at beta_c around this gait (eq. 30's Jacobian)."""
        F, jac, beta = self._speed_char(beta_c, self.beta)
        return float(F[0]), jac.ravel(), beta

    def orbit(self) -> dict[str, np.ndarray]:
        """Per-node arrays on the orbit: sigma, theta, theta_dot, foot_y, fx, fy, torque."""
        names = ("sigma", "theta", "theta_dot", "foot_y", "fx", "fy", "torque")
        out = dict(zip(names, self._orbit(self.beta)))
        return {k: (v if k == "torque" else v.ravel()) for k, v in out.items()}

    def report(self, limits: Limits = Limits()) -> dict:
        """The docs/control.md report: coefficients, fixed point, margins, verdict."""
        hzd = self.hzd()
        m = self.margins(limits)
        return {
            "name": self.name,
            "M": self.M,
            "beta": self.beta.tolist(),
            "alpha": self.beta.tolist(),  # the older name of beta, kept for compatibility
            "theta_plus": self.theta_plus,
            "theta_minus": self.theta_minus,
            "step_length": hzd["step_length"],
            "step_time": hzd["step_time"],
            "speed": hzd["speed"],
            "delta2": hzd["delta2"],
            "characterization": dict(
                zip(("torso", "step_length"), self.nominal_characterization().tolist())
            ),
            "margins": m.values,
            "valid": m.valid,
            "reasons": m.reasons,
            "warnings": m.warnings,
            "limits": limits.__dict__,
        }
