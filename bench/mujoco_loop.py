"""Section: the MuJoCo plant's closed loop per control tick (1 ms = 10 MuJoCo steps at the
default 0.1 ms): its C loop (rabbit/mujoco/c/rabbit_mj_loop.c), its Python loop (the
reference, rabbit.mujoco.plant) and bare mj_step, in C and in a Python loop.

The closed loops walk the default gait family at 1.0 m/s (the test scenario of
tests/closed_loop/test_mujoco_plant.py), from the start state for a fixed number of steps;
their time per tick is the run's wall time over its control ticks (setup excluded: building
the MJCF, the walker). Bare mj_step runs on the same exported model in blocks of 20 ms (200 steps)
from states the C closed loop walked through (every 20th tick of its run, the stance foot
on the floor, the motors held at the torque of that tick), so that the contacts are what
a walking tick sees; its time per tick is ten steps'. All four are measured
interleaved, so their ratios come from the same run. The reference row is bare mj_step in
C (bench/c/mj_step_bench.c, linked to the same libmujoco): the closed loop can be no faster.
"""

from __future__ import annotations

import ctypes
import subprocess
import time

import numpy as np

from .common import BENCH_DIR, MissingDependency, Row, set_ratios, stats_row

SECTION = "MuJoCo closed loop"
SOURCE = BENCH_DIR / "c" / "mj_step_bench.c"
BLOCK = 200  # MuJoCo steps per bare block (20 ms)
EVERY = 20  # ticks between two bare blocks' start states


def _walker():
    from rabbit import walk_config
    from rabbit.gait import load_gait
    from rabbit.knobs import knob_map
    from rabbit.reachable import reachable_range
    from rabbit.scenario import Demand, Scenario
    from rabbit.sim.options import HybridOptions
    from rabbit.study.closed_loop import gait
    from rabbit.walk import Core, Walker

    family = load_gait("family")
    gait("family")
    sc = Scenario(name="bench", knobs=("pace",), demand=Demand(initial=1.0))
    knobs = knob_map(family, sc.high_level)
    reach = reachable_range(knobs, sc.knobs, sc.high_level)
    opts = HybridOptions(torque_limit=150.0, friction=0.7)
    cfg = walk_config.scenario(Core.of(family.library), sc, knobs, opts, reach)
    return Walker(family.library, cfg), family.library.params


def _harness(ctx):
    exe = ctx.workdir / "libmj_step_bench.so"
    from rabbit.mujoco.native import mujoco_files

    include, lib = mujoco_files()
    cmd = [ctx.harness.compiler, "-O2", "-fPIC", "-shared", "-std=c99", f"-I{include}",
           str(SOURCE), str(lib), f"-Wl,-rpath,{lib.parent}", "-o", str(exe)]  # fmt: skip
    proc = subprocess.run(cmd, capture_output=True, text=True)
    if proc.returncode != 0:
        raise RuntimeError(f"compiling {SOURCE.name} failed:\n{' '.join(cmd)}\n{proc.stderr}")
    h = ctypes.CDLL(str(exe))
    h.rabbit_bench_mj_steps.argtypes = [ctypes.c_void_p] * 5 + [
        ctypes.c_long, ctypes.c_long, ctypes.c_void_p
    ]  # fmt: skip
    return h


def _starts(walked, params, m):
    """(qpos, qvel, ctrl) of every EVERY-th tick of a walked run: its measured state with
    the stance foot at the origin, the motors at the torque of that tick."""
    from rabbit.mujoco.state import ctrl_from_u, mujoco_state

    x = np.asarray(walked.samples["x"]).reshape(len(walked.samples), 14)
    steps = np.asarray(walked.samples["step"])
    qpos, qvel, ctrl = [], [], []
    for i in range(0, len(x), EVERY):
        stance = "a" if int(steps[i] - steps[0]) % 2 == 0 else "b"  # the run starts on a
        qp, qv = mujoco_state(x[i, :5], x[i, 5:10], params, stance=stance)
        qpos.append(qp)
        qvel.append(qv)
        ctrl.append(ctrl_from_u(x[i, 10:14], stance))
    assert qpos and len(qpos[0]) == m.nq
    return (np.ascontiguousarray(qpos), np.ascontiguousarray(qvel), np.ascontiguousarray(ctrl))


def run(ctx) -> list[Row]:
    try:
        import mujoco
    except ImportError as exc:
        raise MissingDependency(f"the MuJoCo section needs the mujoco package ({exc})") from exc
    from rabbit.mujoco.mjcf import build
    from rabbit.mujoco.native import c_loop
    from rabbit.mujoco.plant import run_mujoco

    lib, why = c_loop()
    if lib is None:
        raise MissingDependency(f"the MuJoCo C loop cannot be built: {why}")
    steps = {"c": 4 if ctx.quick else 10, "python": 2 if ctx.quick else 4}
    walker, params = _walker()
    m, d = build(params)
    walked = run_mujoco(walker, params, steps["c"], loop="c")
    qpos0, qvel0, ctrl0 = _starts(walked, params, m)
    harness = _harness(ctx)
    contacts = ctypes.c_double()
    n = len(qpos0)

    def bare_c():
        t0 = time.perf_counter()
        harness.rabbit_bench_mj_steps(
            m._address, d._address, qpos0.ctypes.data, qvel0.ctypes.data, ctrl0.ctypes.data,
            n, BLOCK, ctypes.byref(contacts),
        )  # fmt: skip
        return (time.perf_counter() - t0) / (n * BLOCK) * 10

    def bare_python():
        step = mujoco.mj_step
        t = 0.0
        for b in range(n):
            d.qpos[:], d.qvel[:], d.ctrl[:] = qpos0[b], qvel0[b], ctrl0[b]
            d.qacc_warmstart[:] = 0.0
            t0 = time.perf_counter()
            for _ in range(BLOCK):
                step(m, d)
            t += time.perf_counter() - t0
        return t / (n * BLOCK) * 10

    runs = {}

    def loop(kind):
        def fn():
            w, p = _walker()
            out = run_mujoco(w, p, steps[kind], loop=kind)
            assert out.fall is None and out.loop == kind, (out.fall, out.loop)
            runs[kind] = out
            return out.wall_time / len(out.samples)

        return fn

    variants = {
        "bare mj_step x 10, C loop (reference)": bare_c,
        "bare mj_step x 10, Python loop": bare_python,
        "closed loop, C (rabbit_mj_loop.c)": loop("c"),
        "closed loop, Python (rabbit.mujoco.plant)": loop("python"),
    }
    samples = {name: [] for name in variants}
    for fn in variants.values():
        fn()  # warm up: caches, the C loop's build
    for _ in range(ctx.repeats if not ctx.quick else 3):
        for name, fn in variants.items():
            samples[name].append(fn())
    rows = []
    notes = {
        "bare mj_step x 10, C loop (reference)": f"{n} blocks of {BLOCK} steps from walked "
        f"states; {contacts.value:.2f} contacts per step",
        "bare mj_step x 10, Python loop": "mujoco.mj_step in a for loop, same blocks",
        "closed loop, C (rabbit_mj_loop.c)": f"{steps['c']} steps walked, "
        f"{len(runs['c'].samples)} ticks; {runs['c'].real_time_factor:.1f}x real time (last)",
        "closed loop, Python (rabbit.mujoco.plant)": f"{steps['python']} steps walked, "
        f"{len(runs['python'].samples)} ticks; {runs['python'].real_time_factor:.1f}x real "
        "time (last)",
    }
    for name, values in samples.items():
        rows.append(stats_row(SECTION, name, values, note=notes[name]))
    set_ratios(rows, rows[0])
    extra = {"bare_python_per_step": float(np.median(samples[list(samples)[1]])) / 10}
    rows[1].extra = extra
    return rows
