"""Figures and animation of a run (rabbit.viz), from a small synthetic but kinematically
consistent run.

The synthetic run walks with a symmetric pose at each impact: q- = (pi/2 + a + k,
pi/2 + a - k, torso, pi/2 - a + k, pi/2 - a - k) puts the swing foot exactly on the
ground (SPEC section 3 kinematics, the two legs mirror images), 2 (l_t sin(a + k) +
l_f sin(a - k)) ahead; each step interpolates from the relabeled previous pre-impact pose
q+ = (q5, q4, q3, q2, q1) to the next pre-impact pose, with a swing-knee bend in between.
"""

from __future__ import annotations

import ast
import csv
import json
from pathlib import Path

import numpy as np
import pytest

from rabbit import results, viz
from rabbit.model import Model
from rabbit.viz import analysis, animation, pose
from rabbit_codegen.params import load_model

PARAMS = load_model("rabbit")
VIZ_DIR = Path(viz.__file__).parent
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


@pytest.fixture(scope="module")
def model() -> Model:
    return Model.load("rabbit")


def _check_png(path: Path, min_bytes: int = 15_000) -> None:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n", path
    assert len(data) > min_bytes, (path, len(data))


def test_synthetic_run_is_consistent(model):
    """The generator itself: the swing foot is on the ground at each pre-impact pose."""
    q = pre_impact_pose(0.33, 1.7)
    pts = pose.joint_points(q, model)
    assert abs(pts[pose.FOOT_SW, 1]) < 1e-12
    assert pts[pose.FOOT_SW, 0] == pytest.approx(step_length_of(0.33), abs=1e-12)
    # relabeling swaps the legs: the old stance foot is now the swing foot, one step behind
    pts_plus = pose.joint_points(relabel(q), model)
    assert pts_plus[pose.FOOT_SW, 0] == pytest.approx(-step_length_of(0.33), abs=1e-12)
    assert np.allclose(pts_plus[pose.HIP] - pts_plus[pose.FOOT_SW], pts[pose.HIP])


def _link_direction(a: np.ndarray) -> np.ndarray:
    return np.stack([-np.cos(a), np.sin(a)], axis=-1)


def test_joint_points_are_the_generated_kinematics(model):
    """The animation's points are Model.kinematics' (by key) and, independently, the
    chain of docs/control.md: a link of length l at absolute angle a spans l (-cos a, sin a)."""
    rng = np.random.default_rng(3)
    qs = np.pi / 2 + 0.5 * rng.standard_normal((4, 5))
    pts = pose.joint_points(qs, model)
    assert pts.shape == (4, len(pose.POINTS), 2)
    lt, lf, l_torso = PARAMS.tibia.length, PARAMS.femur.length, PARAMS.torso.length
    for q, p in zip(qs, pts):
        assert np.array_equal(p, pose.joint_points(q, model))
        kin = model.kinematics(q)
        assert np.all(p[pose.STANCE_FOOT] == 0.0)
        for row, name in enumerate(pose.POINTS[1:], start=1):
            assert np.array_equal(p[row], kin[name]), name
        e = _link_direction(q)
        knee_st = lt * e[0]
        hip = knee_st + lf * e[1]
        expected = [hip + l_torso * e[2], hip - lf * e[3], hip - lf * e[3] - lt * e[4]]
        assert np.allclose(p[[pose.KNEE_ST, pose.HIP]], [knee_st, hip], atol=1e-12)
        assert np.allclose(p[[pose.HEAD, pose.KNEE_SW, pose.FOOT_SW]], expected, atol=1e-12)
        assert pose.swing_foot_x(q, model) == pytest.approx(model.swing_foot(q, np.zeros(5))[0][0])


def test_hip_velocity_is_the_generated_kinematics_derivative(model):
    """hip_velocity_x (the folded swing leg of Model.swing_foot) against a central
    difference of Model.kinematics' hip along dq."""
    rng = np.random.default_rng(4)
    qs = np.pi / 2 + 0.5 * rng.standard_normal((5, 5))
    dqs = rng.standard_normal((5, 5))
    v = pose.hip_velocity_x(qs, dqs, model)
    h = 1e-6
    for q, dq, vi in zip(qs, dqs, v):
        ahead, behind = model.kinematics(q + h * dq)["hip"], model.kinematics(q - h * dq)["hip"]
        assert vi == pytest.approx((ahead[0] - behind[0]) / (2 * h), abs=1e-8)


def _viz_imports(path: Path, modules: set[str]) -> set[str]:
    """The rabbit.viz modules `path` imports ("__init__": the package itself)."""
    found: set[str] = set()

    def names(aliases: list[ast.alias]) -> set[str]:
        return {a.name if a.name in modules else "__init__" for a in aliases}

    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.ImportFrom):
            module = node.module or ""
            if node.level == 0 and (module == "rabbit.viz" or module.startswith("rabbit.viz.")):
                module, inside = module[len("rabbit.viz") :].lstrip("."), True
            else:
                inside = node.level == 1
            if inside:
                found |= {module.split(".")[0]} if module else names(node.names)
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name == "rabbit.viz" or a.name.startswith("rabbit.viz."):
                    found.add(a.name.split(".")[2] if a.name.count(".") > 1 else "__init__")
    return found


def test_viz_modules_import_no_cycle_and_stay_small():
    """No module of rabbit.viz imports another in a cycle (the package's __init__ included),
    and each stays within 400 lines."""
    files = {p.stem: p for p in VIZ_DIR.glob("*.py")}
    assert {"__init__", "analysis", "style", "animation", "pose"} <= set(files)
    graph = {name: _viz_imports(path, set(files)) - {name} for name, path in files.items()}
    assert graph["__init__"] and not graph["analysis"], graph
    for name, targets in graph.items():
        assert targets <= set(files), (name, targets)
        assert len(files[name].read_text().splitlines()) <= 400, name
    state: dict[str, str] = {}

    def visit(name: str, path: list[str]) -> None:
        state[name] = "open"
        for target in sorted(graph[name]):
            assert state.get(target) != "open", f"import cycle: {' -> '.join(path + [target])}"
            if target not in state:
                visit(target, path + [target])
        state[name] = "done"

    for name in sorted(graph):
        if name not in state:
            visit(name, [name])


def test_plot_all_writes_figures(step_run):
    paths = viz.plot_all(step_run)
    names = [p.name for p in paths]
    assert names == [*viz.FIGURES, animation.SNAPSHOTS_FILE]
    for p in paths:
        assert p.parent == step_run
        _check_png(p)


def test_plot_all_sine_two_knobs_without_optional_arrays(tmp_path):
    """Continuous demand (colorbar), two knobs, and no optional trajectory arrays."""
    demand = list(1.2 + 0.4 * np.sin(2 * np.pi * (np.arange(8) + 0.5) / 8))
    write_synthetic_run(tmp_path, demand, sine=True, disturbance=(2, 3), stance_foot_x=False)
    with np.load(tmp_path / "trajectory.npz") as data:
        minimal = {k: data[k] for k in results.TRAJECTORY_ARRAYS}
    np.savez(tmp_path / "trajectory.npz", **minimal)
    run = results.load_run(tmp_path)
    assert not analysis.demand_is_piecewise_constant(run)
    assert run.knobs == ("torso", "step_length")
    for p in viz.plot_all(tmp_path):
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
    run = results.load_run(tmp_path)
    assert len(run.step_index) == 0 and analysis.fall_of(run)["cause"] == "knee"
    for p in viz.plot_all(tmp_path):
        _check_png(p, min_bytes=5_000)
    assert animation.animate(tmp_path, fps=5).stat().st_size > 5_000


def test_segments_and_disturbance_window(step_run):
    run = results.load_run(step_run)
    assert analysis.demand_is_piecewise_constant(run)
    assert analysis.demand_segments(run) == [
        analysis.Segment(0, 2, 1.0),
        analysis.Segment(3, 5, 1.3),
    ]
    assert analysis.demand_changes(run) == [3]
    assert analysis.disturbance_window_steps(run) == (4, 4)
    t0, t1 = analysis.disturbance_window_time(run)
    row = list(run.step_index).index(4)
    assert (t0, t1) == (run.steps["t_start"][row], run.steps["t_impact"][row])


def test_stance_foot_reconstruction(tmp_path, model):
    facts = write_synthetic_run(tmp_path, [1.0, 1.1, 1.2, 1.2, 1.0], stance_foot_x=False)
    traj = results.load_trajectory(tmp_path / "trajectory.npz")
    assert "stance_foot_x" not in traj
    x = pose.reconstruct_stance_foot_x(traj["step"], traj["q"], model)
    step, q = traj["step"], traj["q"]
    changes = np.flatnonzero(np.diff(step) != 0) + 1
    assert len(changes) == 4
    assert np.all(x[: changes[0]] == 0.0)
    for i in changes:
        # the new stance foot is where the previous swing foot was just before the impact
        swing_world = x[i - 1] + pose.swing_foot_x(q[i - 1], model)
        assert x[i] == pytest.approx(swing_world, abs=1e-12)
        # ... and (the last sample is < 1 ms before the impact) within 1 cm of the foothold
        assert x[i] == pytest.approx(facts["footholds"][step[i]], abs=1e-2)
        # constant during a step
        a, b = i, (changes[changes > i][0] if np.any(changes > i) else len(x))
        assert np.all(x[a:b] == x[a])
    # world points: the swing foot lands on the next stance foot; no jump of the hip
    pts = pose.world_points(traj, model)
    for i in changes:
        assert pts[i - 1, pose.FOOT_SW, 0] == pytest.approx(pts[i, 0, 0], abs=1e-12)
        assert np.linalg.norm(pts[i, pose.HIP] - pts[i - 1, pose.HIP]) < 5e-3
    # with the exact step lengths of steps.csv the footholds are exact
    steps = results.load_steps(tmp_path / "steps.csv")
    lengths = pose.step_lengths_of(steps)
    exact = pose.reconstruct_stance_foot_x(step, q, model, step_lengths=lengths)
    assert np.allclose(exact[changes], facts["footholds"][step[changes]], atol=1e-12)
    # a recorded stance_foot_x wins
    recorded = dict(traj, stance_foot_x=np.full(len(step), 7.0))
    assert np.all(pose.stance_foot_x(recorded, model) == 7.0)


def test_animate_writes_gif(step_run, tmp_path):
    path = animation.animate(step_run, steps=(1, 2), fps=10, path=tmp_path / "walk.gif")
    data = path.read_bytes()
    assert data[:6] in (b"GIF89a", b"GIF87a")
    assert 10_000 < len(data) < 5_000_000
    from PIL import Image

    run = results.load_run(step_run)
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
    with pytest.raises(results.ResultFileError, match=message):
        viz.plot_all(tmp_path)
    if name == "trajectory.npz":
        with pytest.raises(results.ResultFileError, match=message):
            animation.animate(tmp_path)


def test_malformed_values_name_row_and_column(tmp_path, step_run):
    lines = (step_run / "steps.csv").read_text().splitlines()
    header = lines[0].split(",")
    cells = lines[2].split(",")
    cells[header.index("v_actual")] = "fast"
    (tmp_path / "steps.csv").write_text("\n".join([lines[0], lines[1], ",".join(cells)]) + "\n")
    with pytest.raises(results.ResultFileError, match=r"row 3, column v_actual.*'fast'"):
        results.load_steps(tmp_path / "steps.csv")
    with np.load(step_run / "trajectory.npz") as data:
        arrays = {k: data[k] for k in data.files}
    arrays["q"] = arrays["q"][:, :4]
    np.savez(tmp_path / "trajectory.npz", **arrays)
    with pytest.raises(results.ResultFileError, match=r"trajectory.npz: array q has shape"):
        results.load_trajectory(tmp_path / "trajectory.npz")
    del arrays["q"]
    np.savez(tmp_path / "trajectory.npz", **arrays)
    with pytest.raises(results.ResultFileError, match=r"missing array\(s\) q"):
        results.load_trajectory(tmp_path / "trajectory.npz")
