"""Section 2: the speed map F(beta) with its Jacobian, and the simulation it replaces.

F(beta) and dF/dbeta (1 x 16) by AD come in one generated call (rabbit_gait_m<M>_speed);
through the characterization map, F(beta(beta_c)) and dF/dbeta_c (1 x 2, the high level's
eq. 30 Jacobian) come from rabbit_gait_m<M>_speed_char.

Against the CasADi interpreter: the same Function (codegen's, evaluated by CasADi's virtual
machine from Python) is timed interleaved with the compiled call from Python, and the ratio
"interpreter / compiled, both from Python" of the same run is a row of its own (unit x), with
the largest difference of F and dF between the two in its extra fields.

The numerical alternative: simulate the closed loop (rabbit.sim.commanded, the FLBS low level
in C, no high level) on the gait from a start 5 % faster than the orbit, one step at a time, until
the per-step speed converges (|v_k - v_(k-1)| < 1e-6 m/s); the Jacobian by central
differences takes two more simulations per knob. The knobs are beta_c (torso angle,
step length): an arbitrary entry of beta cannot be perturbed alone without breaking impact
invariance, and then the walked orbit is no longer the one F describes.
"""

from __future__ import annotations

import time

import numpy as np

from .common import Row, set_ratios, stats_row, time_interleaved

SECTION = "speed map F(beta) + dF/dbeta"
SECTION_C = "speed map through beta_c: F + dF/dbeta_c, vs closed-loop simulation"
TOL = 1e-6  # per-step speed convergence [m/s]
PERTURB = 0.05  # relative speed-up of the start
FD_STEP = 1e-3  # [rad] torso, [m] step length
MAX_STEPS = 80


def simulated_speed(sim, library, beta, tol: float = TOL) -> tuple[float, int]:
    """Walked speed of the closed loop on beta after convergence, and the steps it took."""
    from rabbit.sim.commanded import run_commanded, start_state
    from rabbit.sim.orbit_start import post_impact_orbit_state

    q, dq = post_impact_orbit_state(library, beta)
    x0 = sim.initial_state(q, (1.0 + PERTURB) * dq, beta)
    res = run_commanded(library, sim.options, start_state(x0, beta), n_steps=1)
    speeds = [res.steps[-1].average_speed]
    while len(speeds) < MAX_STEPS:
        res = run_commanded(library, sim.options, res.final, n_steps=1)
        if res.fall is not None:
            raise RuntimeError(f"the closed loop fell while estimating the speed: {res.fall}")
        speeds.append(res.steps[-1].average_speed)
        if abs(speeds[-1] - speeds[-2]) < tol:
            break
    return speeds[-1], len(speeds)


def run(ctx) -> list[Row]:
    from rabbit.gait import Gait
    from rabbit.sim.low_level import LowLevel
    from rabbit.sim.options import HybridOptions

    lib = ctx.library
    gait = Gait(Gait.load("paper").beta, library=lib, name="paper")
    beta = gait.beta
    M = gait.M
    bc = gait.nominal_characterization()
    speed = lib[f"rabbit_gait_m{M}_speed"]
    speed_char = lib[f"rabbit_gait_m{M}_speed_char"]
    interp = ctx.casadi_functions[f"rabbit_gait_m{M}_speed"]
    interp_char = ctx.casadi_functions[f"rabbit_gait_m{M}_speed_char"]

    F, J = speed(beta)
    Fc, Jc, _ = speed_char(bc, beta)

    # --------------------------------------------------------- F(beta) + dF/dbeta (16)
    c_samples, c_n, c_out = ctx.harness.function(
        ctx.library_path, f"rabbit_gait_m{M}_speed", [beta], ctx.repeats, ctx.target
    )
    timed = time_interleaved(
        {
            f"raw rabbit_gait_m{M}_speed(beta) from Python (F and dF/dbeta)": lambda: speed(beta),
            "Gait.speed_jacobian() (dF/dbeta)": gait.speed_jacobian,
            "Gait.speed() (F after the validity check: margins + F)": gait.speed,
            f"CasADi interpreted rabbit_gait_m{M}_speed (F and dF/dbeta)": lambda: interp(beta),
        },
        ctx.repeats,
        ctx.target,
    )
    rows = [
        stats_row(
            SECTION,
            f"bare C, harness: rabbit_gait_m{M}_speed (F and dF/dbeta)",
            c_samples,
            number=c_n,
            note="reference",
        )
    ]
    rows += [stats_row(SECTION, k, s, number=n) for k, (s, n) in timed.items()]
    i_F, i_J = interp(beta)
    rows[0].extra = {
        "F": float(F[0]),
        "abs_diff_c_vs_python": float(abs(c_out[0] - F[0])),
        "abs_diff_casadi_vm": float(abs(float(i_F) - F[0])),
        "max_abs_diff_jac_casadi_vm": float(np.max(np.abs(np.asarray(i_J).ravel() - J.ravel()))),
    }
    set_ratios(rows, rows[0])
    raw_label = f"raw rabbit_gait_m{M}_speed(beta) from Python (F and dF/dbeta)"
    interp_label = f"CasADi interpreted rabbit_gait_m{M}_speed (F and dF/dbeta)"
    rows.append(
        interpreter_ratio_row(
            SECTION,
            f"F + dF/dbeta: CasADi interpreter / compiled rabbit_gait_m{M}_speed, both from Python",
            timed[interp_label][0],
            timed[raw_label][0],
            {
                "abs_diff_F": float(abs(float(i_F) - F[0])),
                "max_abs_diff_jac": float(np.max(np.abs(np.asarray(i_J).ravel() - J.ravel()))),
            },
        )
    )

    # ------------------------------------- through beta_c, and the simulation alternative
    cc_samples, cc_n, _ = ctx.harness.function(
        ctx.library_path, f"rabbit_gait_m{M}_speed_char", [bc, beta], ctx.repeats, ctx.target
    )
    timed = time_interleaved(
        {
            f"raw rabbit_gait_m{M}_speed_char(beta_c, beta) from Python": lambda: speed_char(
                bc, beta
            ),
            "Gait.speed_characterization(beta_c)": lambda: gait.speed_characterization(bc),
            f"CasADi interpreted rabbit_gait_m{M}_speed_char": lambda: interp_char(bc, beta),
        },
        ctx.repeats,
        ctx.target,
    )
    crow = stats_row(
        SECTION_C,
        f"bare C, harness: rabbit_gait_m{M}_speed_char (F and dF/dbeta_c)",
        cc_samples,
        number=cc_n,
        note="reference",
    )
    rows_c = [crow] + [stats_row(SECTION_C, k, s, number=n) for k, (s, n) in timed.items()]
    compiled_py = rows_c[1]
    ic_F, ic_J, _ = interp_char(bc, beta)
    ratio_c = interpreter_ratio_row(
        SECTION_C,
        f"F + dF/dbeta_c: CasADi interpreter / compiled rabbit_gait_m{M}_speed_char, "
        "both from Python",
        timed[f"CasADi interpreted rabbit_gait_m{M}_speed_char"][0],
        timed[f"raw rabbit_gait_m{M}_speed_char(beta_c, beta) from Python"][0],
        {
            "abs_diff_F": float(abs(float(ic_F) - Fc[0])),
            "max_abs_diff_jac": float(np.max(np.abs(np.asarray(ic_J).ravel() - Jc.ravel()))),
        },
    )

    sim = LowLevel(M, HybridOptions(record_trajectory=False), library=lib)
    sim_repeats = 1 if ctx.quick else 3
    t_F, t_FJ, steps_F = [], [], []
    v_sim, J_fd = None, None
    for _ in range(sim_repeats):
        t0 = time.perf_counter()
        v_sim, n = simulated_speed(sim, lib, gait.characterize(bc))
        t_F.append(time.perf_counter() - t0)
        steps_F.append(n)
        J_fd = np.zeros(2)
        for i in range(2):
            e = np.zeros(2)
            e[i] = FD_STEP
            vp, _ = simulated_speed(sim, lib, gait.characterize(bc + e))
            vm, _ = simulated_speed(sim, lib, gait.characterize(bc - e))
            J_fd[i] = (vp - vm) / (2 * FD_STEP)
        t_FJ.append(time.perf_counter() - t0)
    err_F = abs(v_sim - float(Fc[0]))
    err_J = float(np.linalg.norm(J_fd - Jc.ravel()) / np.linalg.norm(Jc.ravel()))
    row_F = stats_row(
        SECTION_C,
        "numerical: F by simulating the closed loop to convergence (1 simulation)",
        t_F,
        note=f"{steps_F[-1]} steps; |F_sim - F| = {err_F:.1e} m/s",
    )
    row_FJ = stats_row(
        SECTION_C,
        "numerical: F + dF/dbeta_c by central differences (5 simulations)",
        t_FJ,
        note=f"rel. error of dF/dbeta_c = {err_J:.1e} (step {FD_STEP:g})",
    )
    set_ratios(rows_c + [row_F, row_FJ], crow)
    for r in (row_F, row_FJ):
        r.extra["cost_ratio_vs_compiled_from_python"] = r.median / compiled_py.median
        r.note += f"; {r.median / compiled_py.median:.2g}x the compiled call from Python"
    row_FJ.extra.update(
        {
            "F_compiled": float(Fc[0]),
            "F_simulated": v_sim,
            "jac_compiled": Jc.ravel().tolist(),
            "jac_finite_differences": J_fd.tolist(),
            "tolerance": TOL,
            "start_perturbation": PERTURB,
        }
    )
    rows_c += [row_F, row_FJ, ratio_c]
    return rows + rows_c


def interpreter_ratio_row(
    section: str, label: str, interpreted: list[float], compiled: list[float], extra: dict
) -> Row:
    """Row of median(interpreter) / median(compiled), both timed from Python in the same run
    (interleaved); min and max are the ratios of the per-repeat samples."""
    ratios = [a / b for a, b in zip(interpreted, compiled, strict=True)]
    row = Row(
        section,
        label,
        "x",
        float(np.median(interpreted) / np.median(compiled)),
        min(ratios),
        max(ratios),
        repeats=len(ratios),
        note=(
            f"interpreter {np.median(interpreted) * 1e6:.1f} us vs compiled "
            f"{np.median(compiled) * 1e6:.2f} us per call (same run, interleaved)"
        ),
    )
    row.extra = {
        "interpreter_median_s": float(np.median(interpreted)),
        "compiled_median_s": float(np.median(compiled)),
        **extra,
    }
    return row
