"""The binding under threads, its fast paths, and the batched forward dynamics.

The native backend releases the GIL during every C call, so buffers shared between threads
give wrong results (46 of 10,000 with two threads before the buffers became per thread).
Here 4 threads make 10^5 forward-dynamics calls each on random states, against serial
results, bit for bit.
"""

from __future__ import annotations

import sys
import threading

import numpy as np
import pytest

import rabbit

N_THREADS = 4
CALLS_PER_THREAD = 100_000
N_STATES = 2_000


def _native_or_skip(model):
    if model.backend != "native":
        pytest.skip("no C compiler: the native backend is not available")


def _states(n: int, seed: int) -> tuple[np.ndarray, ...]:
    rng = np.random.default_rng(seed)
    return (
        rng.uniform(-np.pi, np.pi, (n, 5)),
        rng.uniform(-3.0, 3.0, (n, 5)),
        rng.uniform(-50.0, 50.0, (n, 4)),
        rng.uniform(-5.0, 5.0, (n, 4)),
    )


def _serial(model, Q, DQ, U, TAU) -> np.ndarray:
    return np.array([model._fd(Q[k], DQ[k], U[k], TAU[k])[0] for k in range(len(Q))])


def _run_threads(work, n_threads: int = N_THREADS) -> list:
    """Run work(i) in n_threads threads at once (a short switch interval to stress them)."""
    results: list = [None] * n_threads
    errors: list = []
    start = threading.Barrier(n_threads)

    def target(i):
        try:
            start.wait()
            results[i] = work(i)
        except BaseException as exc:  # reported in the main thread
            errors.append(exc)

    interval = sys.getswitchinterval()
    sys.setswitchinterval(1e-5)
    try:
        threads = [threading.Thread(target=target, args=(i,)) for i in range(n_threads)]
        for t in threads:
            t.start()
        for t in threads:
            t.join()
    finally:
        sys.setswitchinterval(interval)
    if errors:
        raise errors[0]
    return results


@pytest.mark.parametrize("sharing", ["one Model per thread", "one Model for all threads"])
def test_threads_match_serial_results(model, sharing):
    _native_or_skip(model)
    Q, DQ, U, TAU = _states(N_STATES, seed=10)
    expected = _serial(model, Q, DQ, U, TAU)
    models = (
        [rabbit.Model.load("rabbit") for _ in range(N_THREADS)]
        if sharing.startswith("one Model per")
        else [model] * N_THREADS
    )

    def work(i):
        fd = models[i].forward_dynamics
        index = np.random.default_rng(i).integers(0, N_STATES, CALLS_PER_THREAD)
        out = np.empty((CALLS_PER_THREAD, 5))
        for j, k in enumerate(index.tolist()):
            out[j] = fd(Q[k], DQ[k], U[k], TAU[k])
        return index, out

    mismatches = 0
    for index, out in _run_threads(work):
        mismatches += int(np.sum(np.any(out != expected[index], axis=1)))
    assert mismatches == 0, f"{mismatches} of {N_THREADS * CALLS_PER_THREAD} calls differ"


def test_threads_on_shared_library_functions_and_batches(model):
    """The generic binding (one NativeFunction for every Model) and the batch, concurrently."""
    _native_or_skip(model)
    Q, DQ, U, TAU = _states(N_STATES, seed=11)
    mass = np.array([model.mass_matrix(q) for q in Q])
    bias = np.array([model.bias(q, dq) for q, dq in zip(Q, DQ, strict=True)])
    batch = model.forward_dynamics_batch(Q, DQ, U, TAU)

    def work(i):
        bad = 0
        for k in range(i, N_STATES, 2):
            bad += not np.array_equal(model.mass_matrix(Q[k]), mass[k])
            bad += not np.array_equal(model.bias(Q[k], DQ[k]), bias[k])
        for _ in range(5):
            bad += not np.array_equal(model.forward_dynamics_batch(Q, DQ, U, TAU), batch)
        return bad

    assert sum(_run_threads(work)) == 0


def test_prepared_call_is_the_same_function(model):
    _native_or_skip(model)
    Q, DQ, U, TAU = _states(50, seed=12)
    fd = model.forward_dynamics_prepared()
    for k in range(50):
        fd.q[:], fd.dq[:], fd.u[:], fd.tau_dist[:] = Q[k], DQ[k], U[k], TAU[k]
        np.testing.assert_array_equal(fd(), model._fd(Q[k], DQ[k], U[k], TAU[k])[0])
    assert fd() is fd.ddq


def test_prepared_call_needs_the_native_backend(casadi_model):
    with pytest.raises(RuntimeError, match="native backend"):
        casadi_model.forward_dynamics_prepared()


# ---------------------------------------------------------------- the single-call fast path


def test_fast_path_equals_checked_binding_for_every_input_form(model, casadi_model):
    _native_or_skip(model)
    rng = np.random.default_rng(13)
    q, dq = rng.uniform(-2, 2, 5), rng.uniform(-2, 2, 5)
    u, tau = rng.uniform(-50, 50, 4), rng.uniform(-5, 5, 4)
    z = np.zeros(4)
    ref = model._fd(q, dq, u, tau)[0]
    forms = [
        ((q, dq, u, tau), ref),
        ((list(q), tuple(dq), list(u), list(tau)), ref),
        ((q.reshape(5, 1), dq.reshape(1, 5), u, tau), ref),
        (
            (q.astype(np.float32), dq, u, tau),
            model._fd(q.astype(np.float32).astype(float), dq, u, tau)[0],
        ),
        ((np.asfortranarray(q), dq[::-1][::-1], u, tau), ref),
        ((q, dq, u), model._fd(q, dq, u, z)[0]),
        ((q, dq), model._fd(q, dq, z, z)[0]),
        ((q, dq, None, tau), model._fd(q, dq, z, tau)[0]),
        ((np.round(q * 100).astype(int), dq, u, tau), model._fd(np.round(q * 100), dq, u, tau)[0]),
    ]
    for args, expected in forms:
        got = model.forward_dynamics(*args)
        assert got.shape == (5,) and got.dtype == np.float64
        np.testing.assert_array_equal(got, expected)
        np.testing.assert_allclose(casadi_model.forward_dynamics(*args), got, rtol=1e-12, atol=1e-9)
    first = model.forward_dynamics(q, dq, u, tau)
    second = model.forward_dynamics(q, dq, u, tau)
    assert first is not second and not np.shares_memory(first, second)


@pytest.mark.parametrize(
    "args, name",
    [
        ((np.zeros(4), np.zeros(5)), "q"),
        ((np.zeros(5), np.zeros(6)), "dq"),
        ((np.zeros(5), np.zeros(5), np.zeros(5)), "u"),
        ((np.zeros(5), np.zeros(5), np.zeros(4), np.zeros(3)), "tau_dist"),
        ((1.0, np.zeros(5)), "q"),
        ((np.zeros(5), np.zeros(1)), "dq"),
        ((np.zeros((5, 5)), np.zeros(5)), "q"),
    ],
)
def test_fast_path_refuses_wrong_sizes(backend_model, args, name):
    with pytest.raises(ValueError, match=rf"rabbit_forward_dynamics: input '{name}' needs"):
        backend_model.forward_dynamics(*args)


@pytest.fixture(params=["native", "casadi"])
def backend_model(request, model, casadi_model):
    if request.param == "native":
        _native_or_skip(model)
        return model
    return casadi_model


PORTS = [("q", 5), ("dq", 5), ("u", 4), ("tau_dist", 4)]


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_fast_path_refuses_non_finite_in_every_entry(model, bad):
    """The fast path detects NaN/inf through ddq[0]: every entry of every input must reach it."""
    _native_or_skip(model)
    rng = np.random.default_rng(14)
    for _ in range(3):
        args = [
            rng.uniform(-2, 2, 5),
            rng.uniform(-2, 2, 5),
            rng.uniform(-50, 50, 4),
            rng.uniform(-5, 5, 4),
        ]
        for p, (name, size) in enumerate(PORTS):
            for i in range(size):
                broken = [a.copy() for a in args]
                broken[p][i] = bad
                with pytest.raises(ValueError, match=rf"input '{name}' contains NaN or inf"):
                    model.forward_dynamics(*broken)
                if p < 2:  # and with u, tau_dist omitted (null pointers)
                    with pytest.raises(ValueError, match=rf"input '{name}' contains NaN"):
                        model.forward_dynamics(*broken[:2])


# ---------------------------------------------------------------- the batch


def _assert_rows_agree(batch, single):
    """Equal to rounding: the batch solves by LDL^T, the single call by QR."""
    assert batch.shape == single.shape
    scale = np.maximum(1.0, np.abs(single).max(axis=1, keepdims=True, initial=0.0))
    worst = np.abs(batch - single) / scale
    assert np.all(worst <= 1e-12), f"row {np.argmax(worst.max(axis=1))}: {worst.max():.3g}"


@pytest.mark.parametrize("n", [0, 1, 15, 16, 17, 255, 256, 257, 1000, 10_000])
def test_batch_matches_single_calls(model, n):
    _native_or_skip(model)
    Q, DQ, U, TAU = _states(n, seed=15)
    single = _serial(model, Q, DQ, U, TAU) if n else np.empty((0, 5))
    batch = model.forward_dynamics_batch(Q, DQ, U, TAU)
    assert batch.shape == (n, 5) and batch.dtype == np.float64
    _assert_rows_agree(batch, single)
    # TAU omitted is TAU = 0, exactly; a row does not depend on its chunk or position
    np.testing.assert_array_equal(
        model.forward_dynamics_batch(Q, DQ, U), model.forward_dynamics_batch(Q, DQ, U, 0 * TAU)
    )
    if n > 1:
        np.testing.assert_array_equal(
            model.forward_dynamics_batch(Q[::-1], DQ[::-1], U[::-1], TAU[::-1]), batch[::-1]
        )


def test_batch_input_forms_and_out(model):
    _native_or_skip(model)
    Q, DQ, U, TAU = _states(300, seed=16)
    ref = model.forward_dynamics_batch(Q, DQ, U, TAU)
    np.testing.assert_array_equal(
        model.forward_dynamics_batch(np.asfortranarray(Q), DQ.tolist(), U, TAU),
        ref,
    )
    wide = np.hstack([Q, DQ, U, TAU])
    np.testing.assert_array_equal(
        model.forward_dynamics_batch(wide[:, :5], wide[:, 5:10], wide[:, 10:14], wide[:, 14:]),
        ref,
    )
    out = np.full((300, 5), np.nan)
    assert model.forward_dynamics_batch(Q, DQ, U, TAU, out=out) is out
    np.testing.assert_array_equal(out, ref)
    with pytest.raises(ValueError, match="out= needs"):
        model.forward_dynamics_batch(Q, DQ, U, TAU, out=np.empty((300, 5), order="F"))
    with pytest.raises(ValueError, match=r"DQ needs shape \(300, 5\)"):
        model.forward_dynamics_batch(Q, DQ[:-1], U, TAU)
    with pytest.raises(ValueError, match=r"U needs shape"):
        model.forward_dynamics_batch(Q, DQ, U[:, :3], TAU)
    with pytest.raises(ValueError, match=r"Q needs shape"):
        model.forward_dynamics_batch(Q[0], DQ, U, TAU)


@pytest.mark.parametrize("name, column", [("Q", 0), ("DQ", 4), ("U", 2), ("TAU", 3)])
def test_batch_refuses_non_finite_rows(backend_model, name, column):
    arrays = dict(zip(("Q", "DQ", "U", "TAU"), _states(40, seed=17), strict=True))
    arrays[name][33, column] = np.nan
    with pytest.raises(ValueError, match=rf"{name} contains NaN or inf in row 33"):
        backend_model.forward_dynamics_batch(**arrays)


def test_batch_backends_agree(model, casadi_model):
    _native_or_skip(model)
    Q, DQ, U, TAU = _states(100, seed=18)
    _assert_rows_agree(
        model.forward_dynamics_batch(Q, DQ, U, TAU),
        casadi_model.forward_dynamics_batch(Q, DQ, U, TAU),
    )
