"""Section 1: forward dynamics ddq = f(q, dq, u, tau_dist), one state and 10,000 states."""

from __future__ import annotations

import numpy as np

from .common import Row, na_row, optional, set_ratios, stats_row, time_interleaved
from .pin_model import T_INV, T_MAP, build_pinocchio_model, to_pinocchio

SECTION = "dynamics"
BATCH = "dynamics, 10,000 states"
N_BATCH = 10_000
FD = "rabbit_forward_dynamics"


def _states(n: int, seed: int = 0) -> np.ndarray:
    """n x 18 states (q [rad], dq [rad/s], u [N m], tau_dist = 0), reproducible."""
    rng = np.random.default_rng(seed)
    q = rng.uniform(-np.pi, np.pi, (n, 5))
    dq = rng.uniform(-3.0, 3.0, (n, 5))
    u = rng.uniform(-50.0, 50.0, (n, 4))
    return np.hstack([q, dq, u, np.zeros((n, 4))])


def run(ctx) -> list[Row]:
    import casadi as ca

    import rabbit

    lib = ctx.library
    raw = lib[FD]
    model = rabbit.Model(lib)
    interp = ctx.casadi_functions[FD]
    external = ca.external(FD, str(ctx.library_path))
    pin = optional("pinocchio")

    s = _states(1)[0]
    q, dq, u, tau = s[0:5], s[5:10], s[10:14], s[14:18]
    B = model.input_matrix

    # ------------------------------------------------------------------ one state
    c_samples, c_number, c_out = ctx.harness.forward_dynamics(s, ctx.repeats, ctx.target)
    prepared = model.forward_dynamics_prepared()
    prepared.q[:], prepared.dq[:], prepared.u[:], prepared.tau_dist[:] = q, dq, u, tau
    cfun, call_args = raw._cfun, raw._call_args  # this thread's prebuilt call arguments
    variants = {
        "ctypes call only (prebuilt byref pointers, no argtypes, no copies)": lambda: cfun(
            *call_args
        ),
        "Model.forward_dynamics_prepared() call (unchecked, inputs written in place)": lambda: (
            prepared()
        ),
        "Model.forward_dynamics(q, dq, u, tau)": lambda: model.forward_dynamics(q, dq, u, tau),
        "Model.forward_dynamics(q, dq, u)": lambda: model.forward_dynamics(q, dq, u),
        "raw NativeFunction lib['rabbit_forward_dynamics'](q, dq, u, tau)": lambda: raw(
            q, dq, u, tau
        ),
        "casadi.external on the same librabbit.so": lambda: external(q, dq, u, tau),
        "CasADi interpreted Function (codegen build_modules)": lambda: interp(q, dq, u, tau),
    }
    reference = {
        "raw": raw(q, dq, u, tau)[0],
        "model": model.forward_dynamics(q, dq, u, tau),
        "model_no_tau": model.forward_dynamics(q, dq, u),
        "prepared": prepared().copy(),
        "external": np.asarray(external(q, dq, u, tau)).ravel(),
        "interp": np.asarray(interp(q, dq, u, tau)).ravel(),
    }
    if pin is not None:
        pmodel = build_pinocchio_model(pin, lib.params)
        pdata = pmodel.createData()
        qr, vr, tr = to_pinocchio(q, dq, B @ (u + tau))
        variants["Pinocchio aba (Python, relative coordinates)"] = lambda: pin.aba(
            pmodel, pdata, qr, vr, tr
        )
        reference["pinocchio"] = T_MAP @ np.array(pin.aba(pmodel, pdata, qr, vr, tr))
    raw(q, dq, u, tau)  # leave the raw buffers at this state for the ctypes-only variant
    timed = time_interleaved(variants, ctx.repeats, ctx.target)
    errors = {k: float(np.max(np.abs(v - c_out))) for k, v in reference.items()}

    rows = [
        stats_row(
            SECTION,
            "bare C, harness (-O2, rabbit_model.c linked statically)",
            c_samples,
            number=c_number,
            note="reference",
        )
    ]
    for label, (samples, number) in timed.items():
        rows.append(stats_row(SECTION, label, samples, number=number))
    if pin is None:
        rows.append(na_row(SECTION, "Pinocchio aba (Python)", "pinocchio is not installed"))
    notes = {
        "ctypes call only": "the floor of a ctypes call (the binding's own call arguments)",
        "Model.forward_dynamics_prepared": "no copies, no checks; returns its own array",
        "Model.forward_dynamics(q, dq, u": "fast path: shape and NaN/inf checked, new array",
        "raw NativeFunction": "the generic checked binding",
        "casadi.external": "numpy in, DM out",
        "CasADi interpreted": "CasADi VM",
        "Pinocchio aba": "aba only; the maps to/from absolute angles are not timed",
    }
    for r in rows:
        r.note = r.note or next((v for k, v in notes.items() if r.label.startswith(k)), "")
    set_ratios(rows, rows[0])
    _pinocchio_ratios(rows)
    rows[0].extra["max_abs_diff_vs_c"] = errors
    ctx.cache["fd_c_seconds"] = rows[0].median
    by_label = {r.label: r for r in rows}
    ctx.cache["fd_call_overhead"] = {
        "ctypes": rows[1].median - rows[0].median,
        "native_function": by_label[
            "raw NativeFunction lib['rabbit_forward_dynamics'](q, dq, u, tau)"
        ].median
        - rows[0].median,
        "model_forward_dynamics": by_label["Model.forward_dynamics(q, dq, u, tau)"].median
        - rows[0].median,
    }

    # ------------------------------------------------------------------ 10,000 states
    states = _states(N_BATCH, seed=1)
    Q, DQ, U, TAU = (
        np.ascontiguousarray(states[:, a:b]) for a, b in ((0, 5), (5, 10), (10, 14), (14, 18))
    )
    c_batch, c_ends = ctx.harness.forward_dynamics_batch(states, ctx.repeats)
    out = np.empty((N_BATCH, 5))

    def python_loop():
        for k in range(N_BATCH):
            out[k] = raw(Q[k], DQ[k], U[k], TAU[k])[0]
        return out

    ext_map = external.map(N_BATCH)
    vm_map = interp.map(N_BATCH)
    Qt, DQt, Ut, TAUt = Q.T.copy(), DQ.T.copy(), U.T.copy(), TAU.T.copy()
    out_batch = np.empty((N_BATCH, 5))
    batch_variants = {
        "Model.forward_dynamics_batch(Q, DQ, U, TAU): generated map, chunks of 256": lambda: (
            model.forward_dynamics_batch(Q, DQ, U, TAU)
        ),
        "Model.forward_dynamics_batch(Q, DQ, U, TAU, out=...)": lambda: (
            model.forward_dynamics_batch(Q, DQ, U, TAU, out=out_batch)
        ),
        "Python loop over Model.forward_dynamics (fast path)": lambda: [
            model.forward_dynamics(Q[k], DQ[k], U[k], TAU[k]) for k in range(N_BATCH)
        ],
        "Python loop over the raw NativeFunction": python_loop,
        "casadi.external(...).map(10000): compiled C, loop in CasADi": lambda: ext_map(
            Qt, DQt, Ut, TAUt
        ),
        "CasADi interpreted Function.map(10000) (VM)": lambda: vm_map(Qt, DQt, Ut, TAUt),
    }
    checks = {
        "python_loop": python_loop().copy(),
        "model_batch": model.forward_dynamics_batch(Q, DQ, U, TAU),
        "external_map": np.asarray(ext_map(Qt, DQt, Ut, TAUt)).T,
        "vm_map": np.asarray(vm_map(Qt, DQt, Ut, TAUt)).T,
    }
    if pin is not None:
        Qr, Vr = Q @ T_INV.T, DQ @ T_INV.T
        TAUr = (U + TAU) @ B.T @ T_MAP
        pout = np.empty((N_BATCH, 5))

        def pin_loop():
            for k in range(N_BATCH):
                pout[k] = pin.aba(pmodel, pdata, Qr[k], Vr[k], TAUr[k])
            return pout

        batch_variants["Python loop over Pinocchio aba"] = pin_loop
        checks["pinocchio_loop"] = pin_loop() @ T_MAP.T
    numbers = dict.fromkeys(batch_variants, 1)
    timed = time_interleaved(batch_variants, ctx.repeats, numbers=numbers)
    batch_rows = [
        stats_row(
            BATCH,
            "bare C loop over 10,000 states, harness",
            c_batch,
            number=1,
            note="reference (rabbit_forward_dynamics, QR); the batch kernel solves by LDL^T",
        )
    ]
    for label, (samples, _) in timed.items():
        batch_rows.append(
            stats_row(BATCH, label, [t / N_BATCH for t in samples], number=1, note="per state")
        )
    if pin is None:
        batch_rows.append(
            na_row(BATCH, "Python loop over Pinocchio aba", "pinocchio is not installed")
        )
    set_ratios(batch_rows, batch_rows[0])
    _pinocchio_ratios(batch_rows)
    ends = checks["python_loop"]
    batch_rows[0].extra["max_abs_diff_vs_c"] = {
        "c_first_last": float(
            max(np.max(np.abs(c_ends[0] - ends[0])), np.max(np.abs(c_ends[1] - ends[-1])))
        ),
        **{k: float(np.max(np.abs(v - ends))) for k, v in checks.items()},
    }
    return rows + batch_rows


def _pinocchio_ratios(rows: list[Row]) -> None:
    """Each row's median over Pinocchio's aba in the same section and run (note and extra)."""
    pin = next((r for r in rows if "Pinocchio aba" in r.label and r.median), None)
    if pin is None:
        return
    for r in rows:
        if r.median is not None and r is not pin:
            ratio = r.median / pin.median
            r.extra["ratio_to_pinocchio_aba"] = ratio
            r.note = (
                f"{r.note}; {ratio:.2f}x Pinocchio aba"
                if r.note
                else (f"{ratio:.2f}x Pinocchio aba")
            )
