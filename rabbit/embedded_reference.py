"""Python reference of the C walking loop of examples/walker.c (docs/embedding.md).

The same scenario, step for step, on the same generated functions, so that a test can
compare the C program with Python: start on the periodic orbit of the characterized
nominal gait (`rabbit.hybrid.post_impact_orbit_state`), walk with the FLBS step of
`rabbit.hybrid.HybridSimulator` (dt = 1 ms, 1 RK4 substep, eps = 0.1, paper Table 1 gains,
u re-initialized at every impact, impacts located by Brent's method to ~1e-12 s), and once
per step, at the impact, move the torso angle of beta_c = (torso angle at impact, step
length) by one damped, clipped Newton step on the speed map toward a target speed:

    dtorso = clip(damping (target - F) / (dF/dbeta_c)[0], +-max_torso_step)
    (F, dF/dbeta_c, beta) = rabbit_gait_m<M>_speed_char(beta_c + (dtorso, 0), beta_nom)

The new gait (dbeta = 0) starts at the impact: u+ = u_io(q+, dq+, new beta) and the rest of
the tick is integrated with it. F is the speed of the gait's periodic orbit, not the walked
speed. The tick loop is `HybridSimulator.run`'s (`_tick`), with that update at the impact;
with damping = 0 it is exactly `HybridSimulator.run(n_steps=...)` on the nominal gait.

Also here: the plain-text gait format the C reads (`python -m rabbit.gait export`): the
degree M, then the 4 x (M+1) coefficients row by row (rows q2..q5), full precision.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ._library import Library, load_library, read_manifest, verify_manifest
from .hybrid import HybridOptions, HybridSimulator, post_impact_orbit_state


@dataclass(frozen=True)
class SpeedUpdate:
    """The once-per-step update; target None: the speed of the nominal gait."""

    target: float | None = None  # [m/s]
    damping: float = 0.5  # [-], 0 keeps the gait
    max_torso_step: float = 0.02  # [rad] per step


@dataclass(frozen=True)
class EmbeddedStep:
    """One step, the fields of walker_record in examples/walker.h."""

    index: int
    t_start: float  # [s]
    t_impact: float  # [s]
    step_length: float  # [m]
    step_time: float  # [s]
    speed: float  # step_length / step_time [m/s]
    F: float  # speed map of the gait walked in this step [m/s]
    torso: float  # its beta_c[0] [rad]
    F_next: float  # F of the gait chosen at this impact [m/s]
    torso_next: float  # [rad]


class WalkFallError(RuntimeError):
    """The reference walk fell (the C returns a WALKER_ERR_* code instead)."""


def walk(
    beta_nom,
    n_steps: int,
    update: SpeedUpdate = SpeedUpdate(),
    *,
    library: Library | None = None,
    options: HybridOptions | None = None,
) -> list[EmbeddedStep]:
    """Walk n_steps steps from the orbit of beta_nom (4 x (M+1)) with the speed update."""
    lib = library if library is not None else load_library("rabbit")
    beta_nom = np.array(beta_nom, dtype=float)
    M = beta_nom.shape[1] - 1
    o = options or HybridOptions(dt=1e-3, substeps=1, eps=0.1, record_trajectory=False)
    sim = HybridSimulator(M, o, library=lib)
    speed_char = lib[f"rabbit_gait_m{M}_speed_char"]
    impact_map = lib["rabbit_impact_map"]
    zeros_b, tau = np.zeros_like(beta_nom), np.zeros(4)

    guess = np.array([beta_nom[1, M], 0.5])  # not used by the function, see Gait
    beta_c = lib[f"rabbit_gait_m{M}_characterize"](guess, beta_nom)[1].copy()
    F, jac, beta = speed_char(beta_c, beta_nom)
    F, jac = float(F[0]), jac.ravel()
    target = F if update.target is None else float(update.target)
    q, dq = post_impact_orbit_state(lib, beta)
    x = sim.initial_state(q, dq, beta)
    mon = sim.monitor(x, beta, zeros_b, tau)
    t0 = t = t_step_start = 0.0
    k, step, steps = 0, 0, []
    _check(o, x, mon, t, t_step_start)
    while len(steps) < n_steps:
        k += 1
        t_next = t0 + k * o.dt
        dt = t_next - t
        x1, _, mon1 = sim.integrate(x, beta, zeros_b, tau, dt)
        g0, g1 = float(mon.foot_p[1]), float(mon1.foot_p[1])
        if g0 > 0.0 and g1 <= 0.0 and np.isfinite(x1).all():
            s = sim.locate_impact(x, beta, zeros_b, tau, dt, g0)
            xm, _, mon_m = sim.integrate(x, beta, zeros_b, tau, s)
            length = float(mon_m.foot_p[0])
            if length > 0.0:
                q_plus, dq_plus, _, _ = impact_map(xm[0:5], xm[5:10])
                t_imp = t + s
                duration = t_imp - t_step_start
                d = update.damping * (target - F) / jac[0] if jac[0] != 0.0 else 0.0
                d = min(max(d, -update.max_torso_step), update.max_torso_step)
                torso = float(beta_c[0])
                beta_c[0] += d
                F_new, jac, beta = speed_char(beta_c, beta_nom)
                jac = jac.ravel()
                steps.append(
                    EmbeddedStep(
                        step,
                        t_step_start,
                        t_imp,
                        length,
                        duration,
                        length / duration if duration > 0 else math.nan,
                        F,
                        torso,
                        float(F_new[0]),
                        float(beta_c[0]),
                    )
                )
                F = float(F_new[0])
                if len(steps) >= n_steps:
                    break
                x_plus = np.concatenate([q_plus, dq_plus, sim.u_io(q_plus, dq_plus, beta)])
                step, t_step_start = step + 1, t_imp
                if dt - s > 0.0:
                    x1, _, mon1 = sim.integrate(x_plus, beta, zeros_b, tau, dt - s)
                else:
                    x1, mon1 = x_plus, sim.monitor(x_plus, beta, zeros_b, tau)
        x, mon, t = x1, mon1, t_next
        _check(o, x, mon, t, t_step_start)
    return steps


def _check(o: HybridOptions, x, mon, t: float, t_step_start: float) -> None:
    """The fall criteria of HybridSimulator._check (and of walker.c)."""
    problems = (
        (not np.isfinite(x).all(), "the closed-loop state is not finite"),
        (float(mon.hip[1]) < o.hip_min, "the hip is too low"),
        (float(x[5]) <= o.theta_dot_min, "dtheta/dt <= 0"),
        (float(mon.grf[1]) < o.normal_force_min, "negative stance normal force"),
        (float(mon.foot_p[1]) < -o.scuff_depth, "the swing foot is below the ground"),
        (t - t_step_start > o.max_step_time, "no impact"),
    )
    for failed, why in problems:
        if failed:
            raise WalkFallError(f"fall at t = {t:.6f} s: {why}")


# ---------------------------------------------------------------------- gait text files


def gait_to_text(beta) -> str:
    """The C example's gait file: M, then beta's 4 rows (q2..q5), shortest exact repr."""
    beta = np.asarray(beta, dtype=float)
    if beta.ndim != 2 or beta.shape[0] != 4:
        raise ValueError(f"beta must be 4 x (M+1), got shape {beta.shape}")
    rows = [" ".join(repr(float(v)) for v in row) for row in beta]
    return "\n".join([str(beta.shape[1] - 1), *rows]) + "\n"


def gait_from_text(text: str) -> np.ndarray:
    """Inverse of gait_to_text ('#' starts a comment)."""
    tokens = re.sub(r"#[^\n]*", " ", text).split()
    if not tokens:
        raise ValueError("empty gait file")
    M = int(tokens[0])
    values = [float(v) for v in tokens[1:]]
    if len(values) != 4 * (M + 1):
        raise ValueError(f"a gait of degree {M} needs {4 * (M + 1)} numbers, got {len(values)}")
    return np.array(values).reshape(4, M + 1)


# ---------------------------------------------------------------------- prebuilt library


def library_from_build(shared_object: str | Path, generated_dir: str | Path) -> Library:
    """Bind a librabbit.so built by `make -C generated_dir` (checked against its manifest).

    The runtime normally compiles generated/ itself (rabbit._native); this binds the
    library an embedded build produced, so Python and C run the very same machine code.
    """
    import ctypes

    from codegen.params import load_model

    from ._binding import NativeFunction
    from ._paths import REPO_ROOT

    gen = Path(generated_dir)
    manifest = read_manifest(gen)
    model_file = Path(manifest["model"]["file"])
    p = load_model(model_file if model_file.is_absolute() else REPO_ROOT / model_file)
    verify_manifest(manifest, p, gen)
    cdll = ctypes.CDLL(str(Path(shared_object).resolve()))
    functions = {
        name: NativeFunction(cdll, name, entry) for name, entry in manifest["functions"].items()
    }
    return Library(p, "native", gen, manifest, functions)
