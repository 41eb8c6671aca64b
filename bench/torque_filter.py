"""Section: the contact-constrained torque filter (core/rabbit_torque_filter.c) in bare C.

Cases come from the generated model: random walking-like stance states (q near the nominal
posture ± 0.3 rad, dq ± 1.5 rad/s) with a joint disturbance d (0, ±100 or ±400 N m on all
joints, folded into F0 as the integrator would), F0 and Fu from rabbit_forward_dynamics and
rabbit_stance_force, and a random command u_cmd (± 300 N m); L = 150 N m, F_min = 20 N,
mu_c = 0.6, unit weights. The C harness (bench/c/torque_filter_bench.c) runs the filter once
on every case, groups the cases by its status and times each group as a loop over its own
cases, interleaved with the reference: one rabbit_forward_dynamics call on one state, in the
same process. It also times building F0 and Fu from the generated model (5 forward
dynamics + 5 stance_force calls), which an integration has to pay unless codegen emits them.

The torque limit in the outputs' metric (core/rabbit_torque_box.c, what the filter applies
where only the limit binds) is timed by bench/c/torque_box_bench.c the same way: A = LgLfy
from the generated u_io (the family's gait at 1.0 m/s) at the same kind of random states,
commands of ±300 N m, against one rabbit_forward_dynamics call in the same process.
"""

from __future__ import annotations

import json
import subprocess

import numpy as np

from .common import BENCH_DIR, GENERATED, REPO_ROOT, Row, set_ratios, stats_row

SECTION = "torque filter"
SOURCE = BENCH_DIR / "c" / "torque_filter_bench.c"
BOX_SOURCE = BENCH_DIR / "c" / "torque_box_bench.c"
CORE = REPO_ROOT / "core"
N_CASES = 6000
LIMIT, F_MIN, MU_C = 150.0, 20.0, 0.6
STATUS = {
    0: "inactive (u_cmd returned: the check only)",
    1: "clipped (only the torque limit acts)",
    2: "active (a contact constraint acts: dual active set)",
    3: "infeasible (lexicographic rule: t*, then the relaxed QP)",
    -1: "error (bad input)",
    -2: "failed (no KKT point)",
}


def _cases(model, n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    nominal = np.array([1.75, 1.95, 1.6, 1.35, 1.2])
    eye = np.eye(4)
    rows = []
    for k in range(n):
        q = nominal + rng.uniform(-0.3, 0.3, 5)
        dq = rng.uniform(-1.5, 1.5, 5)
        tau = (0.0, 100.0, -100.0, 400.0, -400.0)[k % 5] * np.ones(4)
        F0 = model.stance_force(q, dq, model.forward_dynamics(q, dq, np.zeros(4), tau))
        Fu = np.column_stack(
            [
                model.stance_force(q, dq, model.forward_dynamics(q, dq, eye[i], tau)) - F0
                for i in range(4)
            ]
        )
        u = rng.uniform(-300.0, 300.0, 4)
        rows.append(np.concatenate([F0, Fu.T.ravel(), u]))
    return np.array(rows)


def _compile(ctx, source=SOURCE, unit="rabbit_torque_filter.c"):
    exe = ctx.workdir / source.stem
    cmd = [
        ctx.harness.compiler,
        "-O2",
        "-std=c99",
        f"-I{GENERATED}",
        f"-I{CORE}",
        str(source),
        str(CORE / unit),
        str(GENERATED / "rabbit_model.c"),
        "-o",
        str(exe),
        "-lm",
    ]
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling {source.name} failed:\n{' '.join(cmd)}\n{proc.stderr}")
    return exe


def _box_cases(library, n: int, seed: int = 2) -> np.ndarray:
    """Rows A[16] (column-major LgLfy from the generated u_io) and c[4] at random states."""
    from rabbit.gait import load_gait
    from rabbit.sim.options import PAPER_GAINS

    fam = load_gait("family")
    beta = fam.beta([1.0, 0.0, 0.0])[0]
    u_io = library[f"rabbit_control_m{fam.M}_u_io"]
    rng = np.random.default_rng(seed)
    nominal = np.array([1.75, 1.95, 1.6, 1.35, 1.2])
    rows = []
    for _ in range(n):
        q = nominal + rng.uniform(-0.3, 0.3, 5)
        dq = rng.uniform(-1.5, 1.5, 5)
        A = np.asarray(u_io(q, dq, beta, np.zeros_like(beta), PAPER_GAINS.as_vector())[1])
        rows.append(np.concatenate([A.ravel(order="F"), rng.uniform(-300.0, 300.0, 4)]))
    return np.array(rows)


def _box_rows(ctx, state: np.ndarray) -> list[Row]:
    exe = _compile(ctx, BOX_SOURCE, "rabbit_torque_box.c")
    cases = _box_cases(ctx.library, 500 if ctx.quick else 2000)
    values = np.concatenate([[LIMIT], state, [len(cases)], cases.ravel()])
    proc = subprocess.run(
        [str(exe), str(ctx.repeats), str(ctx.target)],
        input=" ".join(repr(float(v)) for v in values),
        capture_output=True,
        text=True,
        timeout=600,
    )
    if proc.returncode != 0:
        raise RuntimeError(f"torque_box_bench failed: {proc.stderr.strip()}")
    out = json.loads(proc.stdout)
    s = 1e-9
    reference = stats_row(
        SECTION,
        "rabbit_forward_dynamics, bare C (one state; the box's reference)",
        [t * s for t in out["fd"]],
        number=out["fd_number"],
        note="reference, same process, interleaved",
    )
    box = stats_row(
        SECTION,
        "rabbit_torque_box_lsq: the limit in the outputs' metric (A = LgLfy)",
        [t * s for t in out["box"]],
        number=out["box_number"],
        note=f"{len(cases)} cases: {out['solved']} solved, {out['inside']} inside the box, "
        f"{out['fallback']} fallback",
        extra={k: out[k] for k in ("inside", "solved", "fallback")},
    )
    set_ratios([reference, box], reference)
    return [reference, box]


def run(ctx) -> list[Row]:
    import rabbit

    model = rabbit.Model(ctx.library)
    exe = _compile(ctx)
    cases = _cases(model, N_CASES // (2 if ctx.quick else 1))
    rng = np.random.default_rng(1)
    state = np.concatenate(
        [
            np.array([1.75, 1.95, 1.6, 1.35, 1.2]) + rng.uniform(-0.3, 0.3, 5),
            rng.uniform(-1.5, 1.5, 5),
            rng.uniform(-50, 50, 4),
            np.zeros(4),
        ]
    )
    head = [LIMIT, F_MIN, MU_C, 1.0, 1.0, 1.0, 1.0]
    values = np.concatenate([head, state, [len(cases)], cases.ravel()])
    text = " ".join(repr(float(v)) for v in values)
    proc = subprocess.run(
        [str(exe), str(ctx.repeats), str(ctx.target)],
        input=text,
        capture_output=True,
        text=True,
        timeout=600,
    )
    if proc.returncode != 0:
        raise RuntimeError(f"torque_filter_bench failed: {proc.stderr.strip()}")
    out = json.loads(proc.stdout)
    s = 1e-9
    rows = [
        stats_row(
            SECTION,
            "rabbit_forward_dynamics, bare C (one state)",
            [t * s for t in out["fd"]],
            number=out["fd_number"],
            note="reference, same process, interleaved",
        )
    ]
    for g in out["groups"]:
        fast, dual, enum = g["methods"]
        note = f"{g['count']} of {len(cases)} cases"
        if g["status"] >= 2:
            note += f"; {g['iterations']:.2f} active-set changes on average"
        if enum:
            note += f"; {enum} by the enumeration fallback"
        rows.append(
            stats_row(
                SECTION,
                f"rabbit_torque_filter: {STATUS[g['status']]}",
                [t * s for t in g["ns"]],
                number=g["number"],
                note=note,
                extra={"status": g["status"], "count": g["count"], "methods": g["methods"]},
            )
        )
    rows.append(
        stats_row(
            SECTION,
            "F0 and Fu from the generated model (5 forward dynamics + 5 stance_force)",
            [t * s for t in out["fu"]],
            number=out["fu_number"],
            note="what an integration pays to feed the filter from today's kernels",
        )
    )
    set_ratios(rows, rows[0])
    return rows + _box_rows(ctx, state)
