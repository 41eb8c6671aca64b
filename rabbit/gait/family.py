"""rabbit.GaitFamily: a library of optimized gaits deformed along a speed knob ("pace").

A family is a list of members, impact-invariant gaits optimized at a ladder of speeds
(rabbit.gait.family_optimize). Each member is written in the family chart of the generated
`rabbit_gait_m<M>_chart`:

    c = (step length, hip share of the step, hip height, torso angle at impact,
         interior columns beta_2..beta_{M-1})

which keeps the pre-impact pose on the guard for any value. The chart is interpolated
through the members by a natural cubic spline (C^2, rabbit.gait.spline: solved without
LAPACK, so its coefficients are the same on every machine) with the member speeds as knots, so the
knob `pace` is in m/s and F(pace) = pace at every member. (A shape-preserving PCHIP was
tried first: it flattens the chart at every local extremum of a component, which put a dip
dF/dpace = 0.11 at the 1.75 m/s member; the pseudo-inverse of eq. 30 then moved the pace ten
times faster there. The natural spline keeps dF/dpace in 0.86-1.08 over the whole range.)

The generated `rabbit_gait_m<M>_family` rebuilds beta from
c(pace), deformed by (torso, step length) offsets as the characterization map deforms a
single gait, with beta_0 and beta_1 from the invariance map: every knob value is exactly
impact invariant. The knob vector is k = (pace [m/s], torso offset [rad], step offset [m]);
F(k) and dF/dk = dF/dbeta . dbeta/dk come from the generated speed map and family map (AD).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.interpolate import PPoly

from .._library import Library, load_library
from .model_record import check_gait_model
from .single import Gait, Limits
from .spline import natural_cubic_spline

FAMILY_KNOBS = ("pace", "torso", "step_length")


@dataclass(frozen=True)
class FamilyPoint:
    """The family at one knob vector: F, dF/dk (3,), beta and its chart quantities."""

    knobs: np.ndarray
    speed: float
    jac: np.ndarray
    beta: np.ndarray


class GaitFamily:
    """A gait family of degree M; `GaitFamily.load("family")` loads the committed one."""

    def __init__(
        self,
        members: list,
        *,
        model: str | Path = "rabbit",
        name: str = "family",
        library: Library | None = None,
        meta: dict | None = None,
        nominal_speed: float = 1.0,
    ):
        if len(members) < 2:
            raise ValueError(f"a gait family needs at least 2 members, got {len(members)}")
        betas = [np.array(m["beta"], dtype=float) for m in members]
        Ms = {b.shape[1] - 1 for b in betas}
        if len(Ms) != 1:
            raise ValueError(f"family members have different Bezier degrees: {sorted(Ms)}")
        self.M = Ms.pop()
        self.name = name
        self.meta = meta or {}
        self._lib = library or load_library(model)
        check_gait_model(self.meta, self._lib.params, f"gait family '{name}'")
        pre = f"rabbit_gait_m{self.M}"
        if f"{pre}_family" not in self._lib:
            raise ValueError(f"no generated family functions for M = {self.M}")
        self._family = self._lib[f"{pre}_family"]
        self._speed = self._lib[f"{pre}_speed"]
        self.members = [
            Gait(b, library=self._lib, name=f"{name}[{i}]") for i, b in enumerate(betas)
        ]
        self.speeds = np.array([float(m["speed"]) for m in members])
        if np.any(np.diff(self.speeds) <= 0):
            raise ValueError(f"family member speeds must increase strictly: {self.speeds}")
        charts, knees = [], []
        for b in betas:
            c, k = self._lib[f"{pre}_chart"](b)
            charts.append(c.ravel())
            knees.append(k.ravel())
        knees = np.array(knees)
        if np.any(knees != knees[0]):
            raise ValueError("family members bend their knees in different directions")
        self.knees = knees[0]
        self.charts = np.array(charts)
        self._interp = natural_cubic_spline(self.speeds, self.charts)
        self._slope = self._interp.derivative()
        self.nominal_speed = float(np.clip(nominal_speed, self.speeds[0], self.speeds[-1]))

    @classmethod
    def from_file(cls, path: Path, *, model: str | Path = "rabbit", **kw) -> GaitFamily:
        data = json.loads(path.read_text())
        return cls(
            data["members"],
            model=model,
            name=data.get("name", path.stem),
            meta=data,
            nominal_speed=data.get("nominal_speed", 1.0),
            **kw,
        )

    @property
    def library(self) -> Library:
        return self._lib

    @property
    def pace_range(self) -> tuple[float, float]:
        return float(self.speeds[0]), float(self.speeds[-1])

    def nominal_knobs(self) -> np.ndarray:
        """(pace, torso offset, step offset) of the start gait: the nominal speed, no offsets."""
        return np.array([self.nominal_speed, 0.0, 0.0])

    def chart(self, pace: float) -> tuple[np.ndarray, np.ndarray]:
        """c(pace) and dc/dpace of the interpolant (pace clipped to the members' range)."""
        p = float(np.clip(pace, *self.pace_range))
        return self._interp(p), self._slope(p)

    def chart_bounds(self, index: int) -> tuple[float, float]:
        """The least and greatest value of chart component `index` (0: step length [m], 3:
        torso angle at impact [rad]) over the pace range: the spline's values at the knots
        and at the interior extrema of its cubic pieces."""
        piece = PPoly(self._interp.c[:, :, index], self._interp.x)
        turns = piece.derivative().roots(extrapolate=False)
        paces = np.concatenate([self.speeds, turns[np.isfinite(turns)]])
        values = piece(paces)
        return float(values.min()), float(values.max())

    def chart_array(self, paces) -> np.ndarray:
        """c(pace) for an array of paces (n x chart size), paces clipped to the range."""
        return self._interp(np.clip(np.asarray(paces, dtype=float), *self.pace_range))

    def beta(self, knobs) -> tuple[np.ndarray, np.ndarray]:
        """(beta, dbeta/dk) at k = (pace, torso offset, step offset)."""
        k = np.asarray(knobs, dtype=float)
        c, dc = self.chart(k[0])
        beta, jac = self._family(c, dc, k[1:3], self.knees)
        return beta, jac

    def point(self, knobs) -> FamilyPoint:
        """F(k), dF/dk and beta (eq. 30's Jacobian through the family map)."""
        k = np.asarray(knobs, dtype=float)
        beta, jac = self.beta(k)
        F, dF = self._speed(beta)
        return FamilyPoint(k.copy(), float(np.ravel(F)[0]), (np.ravel(dF) @ jac).ravel(), beta)

    def gait(self, knobs, name: str | None = None) -> Gait:
        k = np.asarray(knobs, dtype=float)
        return Gait(
            self.beta(k)[0],
            library=self._lib,
            name=name or f"{self.name}@{np.round(k, 4).tolist()}",
        )

    def physical(self, knobs) -> dict[str, float]:
        """pace [m/s], torso angle at impact [rad] and step length [m] at k."""
        k = np.asarray(knobs, dtype=float)
        c, _ = self.chart(k[0])
        return {"pace": float(k[0]), "torso": float(c[3] + k[1]), "step_length": float(c[0] + k[2])}

    def report(self, n_per_segment: int = 16) -> dict:
        """Members (speed, step, step time, torso, delta^2, peak torque, friction, F_n) and the
        dense scan along the pace knob (validity, monotonicity, invariance, contact)."""
        members = []
        for speed, g in zip(self.speeds, self.members):
            m = g.margins().values
            members.append(
                {
                    "speed": float(speed),
                    "step_length": m["step_length"],
                    "step_time": m["step_time"],
                    "torso": float(g.beta[1, -1]),
                    "delta2": m["delta2"],
                    "peak_torque": m["peak_torque"],
                    "max_friction_ratio": m["max_friction_ratio"],
                    "min_normal_force": m["min_normal_force"],
                }
            )
        sc = self.scan(n_per_segment)
        return {
            "name": self.name,
            "kind": "family",
            "M": self.M,
            "pace_range": list(self.pace_range),
            "nominal_speed": self.nominal_speed,
            "members": members,
            "scan": {
                "points": int(len(sc["pace"])),
                "all_valid": bool(np.all(sc["valid"])),
                "invalid_paces": sc["pace"][~sc["valid"]].tolist(),
                "monotone": bool(np.all(np.diff(sc["speed"]) > 0)),
                "max_speed_minus_pace": float(np.max(np.abs(sc["speed"] - sc["pace"]))),
                "max_invariance_error": float(np.max(sc["inv"])),
                "max_friction_ratio": float(np.max(sc["friction"])),
                "min_normal_force": float(np.min(sc["normal_force"])),
                "max_peak_torque": float(np.max(sc["torque"])),
            },
        }

    def table_text(self) -> str:
        """The interpolated chart as text for C: a gait family without Python.

        Lines ('#' comments): M, chart size n, segment count S; the knee signs; the S + 1
        breakpoints (member speeds, m/s); then per segment 4 lines of n numbers, the
        coefficients a3, a2, a1, a0 of c(pace) = ((a3 s + a2) s + a1) s + a0 with
        s = pace - breakpoint[i] on [breakpoint[i], breakpoint[i + 1]]. dc/dpace follows
        by differentiating the same cubic. Feed c, dc/dpace to rabbit_gait_m<M>_family.
        """
        pp = self._interp
        coeffs = pp.c  # (4, S, n): highest power first
        lines = [
            "# rabbit gait family: M, chart size, segments; knees; breakpoints; coefficients",
            f"{self.M} {coeffs.shape[2]} {coeffs.shape[1]}",
            " ".join(repr(float(k)) for k in self.knees),
            " ".join(repr(float(x)) for x in pp.x),
        ]
        for i in range(coeffs.shape[1]):
            lines.append(f"# segment {i}: pace {float(pp.x[i])!r} .. {float(pp.x[i + 1])!r}")
            lines += [" ".join(repr(float(v)) for v in coeffs[j, i]) for j in range(4)]
        return "\n".join(lines) + "\n"

    def scan(self, n_per_segment: int = 12, limits: Limits | None = None) -> dict:
        """Validity, F, friction, normal force and peak torque on a dense grid of the pace
        knob (offsets zero): n_per_segment points per segment between members, members
        included."""
        paces = np.unique(
            np.concatenate(
                [
                    np.linspace(a, b, n_per_segment + 1)
                    for a, b in zip(self.speeds[:-1], self.speeds[1:])
                ]
            )
        )
        rows = {k: [] for k in ("speed", "valid", "friction", "normal_force", "torque", "inv")}
        for p in paces:
            g = self.gait([p, 0.0, 0.0])
            m = g.margins(limits or Limits())
            rows["speed"].append(g.speed(check=False))
            rows["valid"].append(m.valid)
            rows["friction"].append(m.values["max_friction_ratio"])
            rows["normal_force"].append(m.values["min_normal_force"])
            rows["torque"].append(m.values["peak_torque"])
            rows["inv"].append(m.values["invariance_error"])
        return {"pace": paces, **{k: np.array(v) for k, v in rows.items()}}
