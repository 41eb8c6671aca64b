"""Figures and animation of a run, from a small synthetic but kinematically consistent run.

The synthetic run walks with a symmetric pose at each impact: q- = (pi/2 + a + k,
pi/2 + a - k, torso, pi/2 - a + k, pi/2 - a - k) puts the swing foot exactly on the
ground (SPEC section 3 kinematics, the two legs mirror images), 2 (l_t sin(a + k) +
l_f sin(a - k)) ahead; each step interpolates from the relabeled previous pre-impact pose
q+ = (q5, q4, q3, q2, q1) to the next pre-impact pose, with a swing-knee bend in between.
"""

from __future__ import annotations

import csv
import json
from pathlib import Path

import numpy as np
import pytest

from codegen.params import load_model
from rabbit import animation, plots

PARAMS = load_model("rabbit")
DT = 1e-3
KNEE = 0.05


def pre_impact_pose(a: float, torso: float) -> np.ndarray:
    h = np.pi / 2
    return np.array([h + a + KNEE, h + a - KNEE, torso, h - a + KNEE, h - a - KNEE])


def relabel(q: np.ndarray) -> np.ndarray:
    return q[::-1].copy()


def step_length_of(a: float) -> float:
    lt, lf = PARAMS.tibia.length, PARAMS.femur.length
    return 2 * (lt * np.sin(a + KNEE) + lf * np.sin(a - KNEE))


def write_synthetic_run(
    out: Path,
    demand: list[float],
    *,
    sine: bool = False,
    disturbance: tuple[int, int] | None = None,
    stance_foot_x: bool = True,
    saturated: tuple[int, ...] = (),
) -> dict:
    """Write steps.csv, trajectory.npz, summary.json for len(demand) steps; return facts."""
    out.mkdir(parents=True, exist_ok=True)
    n_steps = len(demand)
    rows, chunks = [], []
    v_act, psi_level = demand[0], 0.0
    t0, x_stance = 0.0, 0.0
    a_prev = 0.35
    q_prev = pre_impact_pose(a_prev, 1.65)
    footholds = [0.0]
    for k, v_des in enumerate(demand):
        changed = k > 0 and abs(v_des - demand[k - 1]) > 0.05
        v_act += 0.5 * (v_des - v_act)  # lags the demand
        torso = 1.65 + 0.08 * (v_act - 1.0)
        a = 0.35 + (0.04 * (v_act - 1.0) if sine else 0.0)
        L = step_length_of(a)
        T = L / v_act
        q_minus = pre_impact_pose(a, torso)
        q_plus = relabel(q_prev)
        t = np.arange(t0, t0 + T, DT)
        s = (t - t0) / T
        # a smooth, monotone phase profile; torso sway; swing-leg bend that lifts the
        # swing foot off the ground (the legs mirror each other without it: foot y = 0)
        h = s - 0.1 * np.sin(2 * np.pi * s)
        dh = (1 - 0.2 * np.pi * np.cos(2 * np.pi * s)) / T
        sn, cs = np.sin(np.pi * s), np.pi * np.cos(np.pi * s)
        bend = np.zeros((len(t), 5))
        dbend = np.zeros((len(t), 5))
        bend[:, 2], dbend[:, 2] = 0.03 * sn, 0.03 * cs / T
        bend[:, 3], dbend[:, 3] = -0.7 * sn * s, -0.7 * (cs * s + sn) / T
        bend[:, 4], dbend[:, 4] = 1.0 * sn * (1 - s), 1.0 * (cs * (1 - s) - sn) / T
        q = q_plus + h[:, None] * (q_minus - q_plus) + bend
        dq = dh[:, None] * (q_minus - q_plus) + dbend
        disturbed = disturbance is not None and disturbance[0] <= k <= disturbance[1]
        tau = np.zeros((len(t), 4))
        if disturbed:
            tau[s < 0.2] = 100.0
        psi_level = 0.9 if (changed or disturbed) else psi_level
        psi = psi_level * np.exp(-(t - t0) / 0.5)
        psi_level = float(psi[-1])
        alpha = np.where(psi[:, None] > 0.6, 0.01, 0.3) * np.ones((len(t), 2))
        u = (
            v_act**2
            * np.column_stack(
                [40 * np.sin(2 * np.pi * s + j) + 20 * np.exp(-s / 0.03) for j in range(4)]
            )
            + 0.7 * tau
        )
        y_norm = 0.05 * np.exp(-s / 0.1) + 1e-4
        chunks.append(
            dict(
                t=t,
                q=q,
                dq=dq,
                u=u,
                beta_c=np.column_stack([np.full(len(t), torso), np.full(len(t), L)]),
                psi=psi,
                alpha=alpha,
                v_desired=np.full(len(t), v_des),
                step=np.full(len(t), k),
                tau_dist=tau,
                y_norm=y_norm,
                stance_foot_x=np.full(len(t), x_stance),
            )
        )
        rows.append(
            dict(
                step=k,
                t_start=t0,
                t_impact=t0 + T,
                step_length=L,
                v_actual=v_act,
                v_desired=v_des,
                v_recommended=v_act + 0.6 * (v_des - v_act),
                torso=torso,
                step_length_c=L,
                psi=psi[-1],
                alpha1=alpha[-1, 0],
                alpha2=alpha[-1, 1],
                peak_abs_u=float(np.abs(u).max()),
                min_normal_force=150.0,
                max_friction_ratio=0.3,
                saturated=int(k in saturated),
                disturbed=int(disturbed),
            )
        )
        x_stance += L
        footholds.append(x_stance)
        t0 += T
        q_prev = q_minus
    traj = {name: np.concatenate([c[name] for c in chunks]) for name in chunks[0]}
    if not stance_foot_x:
        del traj["stance_foot_x"]
    np.savez(out / "trajectory.npz", **traj)
    with (out / "steps.csv").open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    dist = None
    if disturbance is not None:
        dist = {
            "first_step": disturbance[0],
            "n_steps": disturbance[1] - disturbance[0] + 1,
            "share": 0.2,
            "amplitude": 100.0,
        }
    summary = {
        "scenario": "synthetic-sine" if sine else "synthetic-step",
        "gait": "paper",
        "knobs": ["torso", "step_length"] if sine else ["torso"],
        "segments": [],
        "reachable": {"speed_min": 0.8, "speed_max": 1.25},
        "disturbance": dist,
        "fall": None,
        "n_steps": n_steps,
    }
    (out / "summary.json").write_text(json.dumps(summary))
    return {"footholds": np.array(footholds), "traj": traj}


@pytest.fixture(scope="module")
def step_run(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("step-run")
    write_synthetic_run(out, [1.0, 1.0, 1.0, 1.3, 1.3, 1.3], disturbance=(4, 4), saturated=(3,))
    return out


def _check_png(path: Path, min_bytes: int = 15_000) -> None:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    assert len(data) > min_bytes, (path, len(data))


def test_synthetic_run_is_consistent():
    """The generator itself: the swing foot is on the ground at each pre-impact pose."""
    q = pre_impact_pose(0.33, 1.7)
    pts = animation.joint_points(q, PARAMS)
    assert abs(pts[animation.FOOT_SW, 1]) < 1e-12
    assert pts[animation.FOOT_SW, 0] == pytest.approx(step_length_of(0.33), abs=1e-12)
    # relabeling swaps the legs: the old stance foot is now the swing foot, one step behind
    pts_plus = animation.joint_points(relabel(q), PARAMS)
    assert pts_plus[animation.FOOT_SW, 0] == pytest.approx(-step_length_of(0.33), abs=1e-12)
    assert np.allclose(pts_plus[animation.HIP] - pts_plus[animation.FOOT_SW], pts[animation.HIP])


def test_plot_all_writes_figures(step_run):
    paths = plots.plot_all(step_run)
    names = [p.name for p in paths]
    assert names == [*plots.FIGURES, animation.SNAPSHOTS_FILE]
    for p in paths:
        assert p.parent == step_run
        _check_png(p)


def test_plot_all_sine_two_knobs_without_optional_arrays(tmp_path):
    """Continuous demand (colorbar), two knobs, and no optional trajectory arrays."""
    demand = list(1.2 + 0.4 * np.sin(2 * np.pi * (np.arange(8) + 0.5) / 8))
    write_synthetic_run(tmp_path, demand, sine=True, disturbance=(2, 3), stance_foot_x=False)
    with np.load(tmp_path / "trajectory.npz") as data:
        minimal = {k: data[k] for k in plots.TRAJECTORY_ARRAYS}
    np.savez(tmp_path / "trajectory.npz", **minimal)
    run = plots.load_run(tmp_path)
    assert not plots.demand_is_piecewise_constant(run)
    assert run.knobs == ("torso", "step_length")
    for p in plots.plot_all(tmp_path):
        _check_png(p)


def test_fall_in_the_first_step(tmp_path, step_run):
    """A run that fell before completing a step: no rows in steps.csv, a fall in the summary;
    the figures and the animation are still drawn (that is when they are needed most)."""
    for f in ("steps.csv", "trajectory.npz", "summary.json"):
        (tmp_path / f).write_bytes((step_run / f).read_bytes())
    (tmp_path / "steps.csv").write_bytes(_header_only((step_run / "steps.csv").read_bytes()))
    with np.load(step_run / "trajectory.npz") as data:
        n = int(np.sum(data["step"] == 0))
        np.savez(tmp_path / "trajectory.npz", **{k: data[k][:n] for k in data.files})
    summary = json.loads((step_run / "summary.json").read_text())
    summary["fall"] = {"time": 0.4, "step": 0, "cause": "knee", "detail": "test"}
    (tmp_path / "summary.json").write_text(json.dumps(summary))
    run = plots.load_run(tmp_path)
    assert len(run.step_index) == 0 and plots.fall_of(run)["cause"] == "knee"
    for p in plots.plot_all(tmp_path):
        _check_png(p, min_bytes=5_000)
    assert animation.animate(tmp_path, fps=5).stat().st_size > 5_000


def test_segments_and_disturbance_window(step_run):
    run = plots.load_run(step_run)
    assert plots.demand_is_piecewise_constant(run)
    assert plots.demand_segments(run) == [
        plots.Segment(0, 2, 1.0),
        plots.Segment(3, 5, 1.3),
    ]
    assert plots.demand_changes(run) == [3]
    assert plots.disturbance_window_steps(run) == (4, 4)
    t0, t1 = plots.disturbance_window_time(run)
    row = list(run.step_index).index(4)
    assert (t0, t1) == (run.steps["t_start"][row], run.steps["t_impact"][row])


def test_stance_foot_reconstruction(tmp_path):
    facts = write_synthetic_run(tmp_path, [1.0, 1.1, 1.2, 1.2, 1.0], stance_foot_x=False)
    traj = plots.load_trajectory(tmp_path / "trajectory.npz")
    assert "stance_foot_x" not in traj
    x = animation.reconstruct_stance_foot_x(traj["step"], traj["q"], PARAMS)
    step, q = traj["step"], traj["q"]
    changes = np.flatnonzero(np.diff(step) != 0) + 1
    assert len(changes) == 4
    assert np.all(x[: changes[0]] == 0.0)
    for i in changes:
        # the new stance foot is where the previous swing foot was just before the impact
        swing_world = x[i - 1] + animation.swing_foot_x(q[i - 1], PARAMS)
        assert x[i] == pytest.approx(swing_world, abs=1e-12)
        # ... and (the last sample is < 1 ms before the impact) within 1 cm of the foothold
        assert x[i] == pytest.approx(facts["footholds"][step[i]], abs=1e-2)
        # constant during a step
        a, b = i, (changes[changes > i][0] if np.any(changes > i) else len(x))
        assert np.all(x[a:b] == x[a])
    # world points: the swing foot lands on the next stance foot; no jump of the hip
    pts = animation.world_points(traj, PARAMS)
    for i in changes:
        assert pts[i - 1, animation.FOOT_SW, 0] == pytest.approx(pts[i, 0, 0], abs=1e-12)
        assert np.linalg.norm(pts[i, animation.HIP] - pts[i - 1, animation.HIP]) < 5e-3
    # with the exact step lengths of steps.csv the footholds are exact
    steps = plots.load_steps(tmp_path / "steps.csv")
    lengths = animation.step_lengths_of(steps)
    exact = animation.reconstruct_stance_foot_x(step, q, PARAMS, step_lengths=lengths)
    assert np.allclose(exact[changes], facts["footholds"][step[changes]], atol=1e-12)
    # a recorded stance_foot_x wins
    recorded = dict(traj, stance_foot_x=np.full(len(step), 7.0))
    assert np.all(animation.stance_foot_x(recorded, PARAMS) == 7.0)


def test_animate_writes_gif(step_run, tmp_path):
    path = animation.animate(step_run, steps=(1, 2), fps=10, path=tmp_path / "walk.gif")
    data = path.read_bytes()
    assert data[:6] in (b"GIF89a", b"GIF87a")
    assert 10_000 < len(data) < 5_000_000
    from PIL import Image

    run = plots.load_run(step_run)
    rows = (run.step_index >= 1) & (run.step_index <= 2)
    duration = run.steps["t_impact"][rows][-1] - run.steps["t_start"][rows][0]
    with Image.open(path) as gif:
        n_frames = gif.n_frames
        delay = gif.info["duration"] / 1000
    assert delay == pytest.approx(animation.gif_frame_interval(10))
    assert n_frames * delay == pytest.approx(duration, abs=2 * delay)  # real time


def test_animate_default_range_and_snapshots(step_run):
    path = animation.animate(step_run, fps=5)
    assert path == step_run / animation.ANIMATION_FILE and path.stat().st_size > 10_000
    snap = animation.snapshots(step_run, step=2)
    _check_png(snap)
    with pytest.raises(ValueError, match="steps 0..5"):
        animation.animate(step_run, steps=(10, 12))
    with pytest.raises(ValueError, match="fps"):
        animation.animate(step_run, fps=100)


def _header_only(data: bytes) -> bytes:
    return data.splitlines(keepends=True)[0]


def _short_row(data: bytes) -> bytes:
    return _header_only(data) + b"0,0.0,0.6\n"


@pytest.mark.parametrize(
    ("name", "corrupt", "message"),
    [
        ("steps.csv", None, "steps.csv: missing"),
        ("trajectory.npz", None, "trajectory.npz: missing"),
        ("summary.json", None, "summary.json: missing"),
        ("steps.csv", lambda d: b"", "steps.csv: empty"),
        ("steps.csv", lambda d: b"step,t_start\n0,0.0\n", "steps.csv: missing column"),
        ("steps.csv", _short_row, "steps.csv: row 2 has 3 fields"),
        ("trajectory.npz", lambda d: b"not a zip archive", "trajectory.npz: cannot be read"),
        ("trajectory.npz", lambda d: d[: len(d) // 2], "trajectory.npz: cannot be read"),
        ("summary.json", lambda d: b"{not json", "summary.json: not valid JSON"),
        ("summary.json", lambda d: b"[1, 2]", "summary.json: must hold a JSON object"),
        ("summary.json", lambda d: b'{"disturbance": {"first_step": "x"}}', "first_step"),
    ],
)
def test_missing_or_malformed_file(tmp_path, step_run, name, corrupt, message):
    for f in ("steps.csv", "trajectory.npz", "summary.json"):
        (tmp_path / f).write_bytes((step_run / f).read_bytes())
    target = tmp_path / name
    if corrupt is None:
        target.unlink()
    else:
        target.write_bytes(corrupt(target.read_bytes()))
    with pytest.raises(plots.ResultFileError, match=message):
        plots.plot_all(tmp_path)
    if name == "trajectory.npz":
        with pytest.raises(plots.ResultFileError, match=message):
            animation.animate(tmp_path)


def test_malformed_values_name_row_and_column(tmp_path, step_run):
    lines = (step_run / "steps.csv").read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[2].split(",")
    cells[header.index("v_actual")] = "fast"
    (tmp_path / "steps.csv").write_text("\n".join([lines[0], lines[1], ",".join(cells)]) + "\n")
    with pytest.raises(plots.ResultFileError, match=r"row 3, column v_actual.*'fast'"):
        plots.load_steps(tmp_path / "steps.csv")
    with np.load(step_run / "trajectory.npz") as data:
        arrays = {k: data[k] for k in data.files}
    arrays["q"] = arrays["q"][:, :4]
    np.savez(tmp_path / "trajectory.npz", **arrays)
    with pytest.raises(plots.ResultFileError, match=r"trajectory.npz: array q has shape"):
        plots.load_trajectory(tmp_path / "trajectory.npz")
    del arrays["q"]
    np.savez(tmp_path / "trajectory.npz", **arrays)
    with pytest.raises(plots.ResultFileError, match=r"missing array\(s\) q"):
        plots.load_trajectory(tmp_path / "trajectory.npz")
