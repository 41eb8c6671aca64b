"""URDF import and export of planar five-link walkers (rabbit_codegen.urdf, urdf_export,
model_files): RABBIT's URDF against rabbit.toml and against Pinocchio reading the same file,
an own robot written by hand, the round trip, and the files that are not walkers."""

from __future__ import annotations

import dataclasses
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import MODELS_DIR, REPO_ROOT

import rabbit
from rabbit_codegen.model_files import load_model_file, model_hash, resolve_model_file
from rabbit_codegen.params import load_model
from rabbit_codegen.urdf import UrdfError, read_urdf
from rabbit_codegen.urdf_export import urdf_text

RABBIT_URDF = MODELS_DIR / "rabbit.urdf"
WALKER_URDF = REPO_ROOT / "examples" / "own-robot" / "walker.urdf"
PHYSICAL = ("gravity", "torso", "femur", "tibia", "rotor_inertia", "gear_ratio")


def _physical(p) -> tuple:
    return tuple(getattr(p, k) for k in (*PHYSICAL, "include_rotor_inertia"))


def test_rabbit_urdf_reads_to_the_parameters_of_rabbit_toml():
    toml, urdf = load_model("rabbit"), load_model_file(RABBIT_URDF)
    assert _physical(urdf) == _physical(toml)
    assert urdf.name == "rabbit" and model_hash(urdf) == model_hash(toml)
    # the URDF's own transmissions: gear ratio 50, rotor 3.32e-4, recorded, not included
    w = read_urdf(RABBIT_URDF)
    assert (w.gear_ratio, w.rotor_inertia) == (50.0, 3.32e-4)
    assert urdf.include_rotor_inertia is False and urdf.reflected_inertia == 0.0


@pytest.fixture(scope="module")
def urdf_model():
    """RABBIT from its URDF: generated once into the session's cache, compiled."""
    return rabbit.Model.load(RABBIT_URDF)


def test_rabbit_urdf_mass_matrix_and_gravity_equal_the_toml_models(model, urdf_model):
    assert Path(urdf_model.params.source).parent.name == "models"  # the cached model file
    assert urdf_model.library.generated_dir != model.library.generated_dir
    rng = np.random.default_rng(3)
    worst_d = worst_g = 0.0
    for _ in range(100):
        q = rng.uniform(-np.pi, np.pi, 5)
        worst_d = max(worst_d, np.abs(urdf_model.mass_matrix(q) - model.mass_matrix(q)).max())
        worst_g = max(worst_g, np.abs(urdf_model.gravity_vector(q) - model.gravity_vector(q)).max())
    assert worst_d <= 1e-12 and worst_g <= 1e-12, (worst_d, worst_g)


pin = pytest.importorskip("pinocchio")


def _compare_with_pinocchio(walker, D, G, seed: int) -> tuple[float, float]:
    """Largest |D - D_pin| and |G - G_pin| / max|G| at random states."""
    rng = np.random.default_rng(seed)
    worst_d = worst_g = 0.0
    for _ in range(50):
        q = rng.uniform(-np.pi, np.pi, 5)
        g = G(q)
        worst_d = max(worst_d, np.abs(walker.mass_matrix(q) - D(q)).max())
        worst_g = max(worst_g, np.abs(walker.gravity_vector(q) - g).max() / np.abs(g).max())
    return worst_d, worst_g


def test_rabbit_urdf_in_pinocchio_with_a_planar_root_matches(urdf_model):
    from rabbit.pinocchio_urdf import PinocchioWalker

    walker = PinocchioWalker(
        RABBIT_URDF, ("left_hip", "left_knee"), ("right_hip", "right_knee"), "left_foot"
    )
    assert walker.model.nq == 7  # planar root (x, z, pitch) + four revolute joints
    worst_d, worst_g = _compare_with_pinocchio(
        walker, urdf_model.mass_matrix, urdf_model.gravity_vector, seed=4
    )
    assert worst_d <= 1e-12 and worst_g <= 1e-12, (worst_d, worst_g)


def test_pinocchio_map_puts_the_hip_where_rabbit_does(model):
    from rabbit.pinocchio_urdf import PinocchioWalker

    walker = PinocchioWalker(
        RABBIT_URDF, ("left_hip", "left_knee"), ("right_hip", "right_knee"), "left_foot"
    )
    rng = np.random.default_rng(5)
    for _ in range(10):
        q = rng.uniform(-np.pi, np.pi, 5)
        qp = walker.configuration(q)
        pin.framesForwardKinematics(walker.model, walker.data, qp)
        swing = walker.data.oMf[walker.model.getFrameId("right_foot")].translation
        kin = model.kinematics(q)
        np.testing.assert_allclose(qp[:2], kin["hip"], atol=1e-14)
        np.testing.assert_allclose(swing[[0, 2]], kin["foot_sw"], atol=1e-14)


def _symbolic(p):
    """D(q), G(q) of ModelParams p from the symbolic layer (no C generated)."""
    import casadi as ca

    from rabbit_codegen import dynamics

    q = ca.SX.sym("q", 5)
    fd = ca.Function("D", [q], [dynamics.mass_matrix(q, p)])
    fg = ca.Function("G", [q], [dynamics.gravity_vector(q, p)])
    return (lambda x: np.array(fd(x))), (lambda x: np.array(fg(x)).ravel())


def test_own_robot_urdf_reads_as_written_and_matches_pinocchio():
    """examples/own-robot/walker.urdf: torso frame at its COM (hips 0.20 m below), no foot
    links (shin length from the collision cylinder), continuous hips, gear ratio 40."""
    from rabbit.pinocchio_urdf import PinocchioWalker

    p = load_model_file(WALKER_URDF)
    expect = {
        "torso": (0.55, 10.0, 0.9, 0.20),
        "femur": (0.42, 5.5, 0.35, 0.12),
        "tibia": (0.40, 2.6, 0.15, 0.22),
    }
    for part, values in expect.items():
        link = getattr(p, part)
        got = (link.length, link.mass, link.inertia, link.com)
        np.testing.assert_allclose(got, values, rtol=1e-15, atol=1e-15, err_msg=part)
    assert (p.gear_ratio, p.rotor_inertia, p.include_rotor_inertia) == (40.0, 4e-4, False)
    walker = PinocchioWalker(
        WALKER_URDF, ("l_hip", "l_knee"), ("r_hip", "r_knee"), ("l_knee", (0, 0, -0.4))
    )
    assert walker.model.nq == 9  # continuous hips: (cos, sin) each
    worst_d, worst_g = _compare_with_pinocchio(walker, *_symbolic(p), seed=6)
    assert worst_d <= 1e-12 and worst_g <= 1e-12, (worst_d, worst_g)


@pytest.mark.parametrize("name", ["rabbit", "rabbit-uniform", "rabbit-heavy-torso"])
def test_export_then_import_gives_the_same_model(tmp_path, name):
    p = load_model(name)
    path = tmp_path / f"{name}.urdf"
    path.write_text(urdf_text(p))
    back = load_model_file(path, tmp_path / "cache")
    assert _physical(dataclasses.replace(back, include_rotor_inertia=p.include_rotor_inertia)) == (
        _physical(p)
    )
    assert back.name == p.name
    # the translated model file is cached once, by content
    assert resolve_model_file(path, tmp_path / "cache") == Path(back.source)


def test_export_of_the_own_robot_round_trips(tmp_path):
    p = load_model_file(WALKER_URDF, tmp_path)
    path = tmp_path / "again.urdf"
    path.write_text(urdf_text(p))
    assert _physical(load_model_file(path, tmp_path)) == _physical(p)


# ---------------------------------------------------------------- files that are not walkers

THIRD_LEG = """
  <link name="mid_thigh"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1"
    ixy="0" ixz="0" iyz="0"/></inertial></link>
  <joint name="mid_hip" type="revolute"><parent link="torso"/><child link="mid_thigh"/>
    <axis xyz="0 1 0"/><limit lower="-1" upper="1" effort="1" velocity="1"/></joint>
</robot>"""
LOOP = """
  <joint name="ankle_link" type="fixed"><parent link="left_shin"/><child link="right_shin"/>
  </joint>
</robot>"""
FLOATING = """
  <link name="world"/>
  <joint name="base" type="floating"><parent link="world"/><child link="torso"/></joint>
</robot>"""


def _variant(tmp_path: Path, name: str, edit) -> Path:
    path = tmp_path / f"{name}.urdf"
    path.write_text(edit(RABBIT_URDF.read_text()))
    return path


def _axis(text: str, joint: str, axis: str) -> str:
    pattern = rf'(<joint name="{joint}" type="revolute">.*?<axis xyz=")[^"]*(")'
    return re.sub(pattern, rf"\g<1>{axis}\g<2>", text, count=1, flags=re.S)


NOT_WALKERS = {
    "three-legs": (
        lambda t: t.replace("</robot>", THIRD_LEG),
        "link 'torso' (the torso) has 3 moving child joints "
        "['left_hip', 'right_hip', 'mid_hip']; a five-link walker has two legs",
    ),
    "crossed-axes": (
        lambda t: _axis(t, "right_knee", "1 0 0"),
        "joint 'right_knee' turns about [1.0, 0.0, 0.0], not the common axis "
        "[0.0, 1.0, 0.0] of joint 'left_hip'",
    ),
    "closed-chain": (
        lambda t: t.replace("</robot>", LOOP),
        "link 'right_shin' is the child of joints 'right_knee' and 'ankle_link': a closed "
        "chain; a walker is a tree rooted at the torso",
    ),
    "floating-base": (
        lambda t: t.replace("</robot>", FLOATING),
        "joint 'base' is floating: the planar base is added by convention",
    ),
    "foot-with-size": (
        lambda t: t.replace(
            '<link name="left_foot">\n',
            '<link name="left_foot">\n    <collision><geometry><sphere radius="0.03"/>'
            "</geometry></collision>\n",
        ),
        "link 'left_foot' (a foot) has collision geometry sphere {'radius': '0.03'}; the "
        "model has point feet",
    ),
    "inertia-about-another-axis": (
        lambda t: re.sub(r'<axis xyz="0 1 0"/>', '<axis xyz="1 0 0"/>', t).replace(
            'ixx="0.47"', 'ixx="0"'
        ),
        "link 'left_thigh': its inertia about the joint axis [1.0, 0.0, 0.0] is 0.0",
    ),
}


@pytest.mark.parametrize("case", sorted(NOT_WALKERS))
def test_a_urdf_that_is_not_a_walker_is_refused_naming_the_culprit(tmp_path, case):
    edit, message = NOT_WALKERS[case]
    path = _variant(tmp_path, case, edit)
    with pytest.raises(UrdfError) as info:
        read_urdf(path)
    assert message in str(info.value)
    assert str(info.value).startswith(str(path)) and "\n" not in str(info.value)


@pytest.mark.parametrize(
    "command",
    [
        ["rabbit_codegen", "--out", "gen"],
        ["rabbit.gait", "report", "--gait", "paper"],
        ["rabbit.simulate", "--scenario", "paper-step", "--out", "run", "--steps", "2"],
        ["rabbit.mujoco.mjcf", "robot.xml"],
        ["rabbit.study", "push", "--trials", "1", "--out", "study"],
    ],
    ids=lambda c: c[0],
)
def test_clis_refuse_a_non_walker_urdf_in_one_line_with_status_2(tmp_path, command):
    edit, message = NOT_WALKERS["three-legs"]
    path = _variant(tmp_path, "three-legs", edit)
    proc = subprocess.run(
        [sys.executable, "-m", *command, "--model", str(path)],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 2, proc.stdout + proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), proc.stderr
    assert "link 'torso' (the torso) has 3 moving child joints" in lines[0]


def test_rabbits_family_runs_on_rabbits_urdf(urdf_model):
    """The family records RABBIT's model hash, a hash of the physics: the URDF that matches
    rabbit.toml is the same robot."""
    from rabbit.gait import load_gait

    family = load_gait("family", model=RABBIT_URDF)
    assert family.library is urdf_model.library
    assert family.point([1.2, 0.0, 0.0]).speed == pytest.approx(1.2, abs=0.01)


def test_urdf_export_cli_round_trips(tmp_path):
    out = tmp_path / "uniform.urdf"
    proc = subprocess.run(
        [sys.executable, "-m", "rabbit_codegen.urdf_export", "--model", "rabbit-uniform", str(out)],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    assert _physical(load_model_file(out, tmp_path)) == _physical(load_model("rabbit-uniform"))
    bad = subprocess.run(
        [sys.executable, "-m", "rabbit_codegen.urdf_export", "--model", "nope", str(out)],
        capture_output=True,
        text=True,
    )
    assert bad.returncode == 2 and bad.stderr.startswith("error: unknown model 'nope'")


def _cli(module: str, *args, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", module, *map(str, args)], cwd=cwd, capture_output=True, text=True
    )


def _model_lines(path: Path) -> list[str]:
    """A model file's lines but the comment naming the URDF it was translated from."""
    return [line for line in path.read_text().splitlines() if "Translated from" not in line]


@pytest.mark.parametrize("source", [WALKER_URDF, RABBIT_URDF], ids=lambda p: p.stem)
def test_urdf_import_cli_round_trips_urdf_toml_urdf_toml(tmp_path, source):
    first, again = tmp_path / "first.toml", tmp_path / "again.toml"
    proc = _cli("rabbit_codegen.urdf_import", source, first, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert (
        _cli("rabbit_codegen.urdf_export", "--model", first, "back.urdf", cwd=tmp_path).returncode
        == 0
    )
    proc = _cli("rabbit_codegen.urdf_import", "back.urdf", again, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    # the same text but for the comment naming the source URDF
    assert _model_lines(first) == _model_lines(again) and len(_model_lines(first)) > 10
    # the written file is the model --model SOURCE.urdf reads
    want = load_model_file(source, tmp_path / "cache")
    assert _physical(load_model(first)) == _physical(want) and load_model(first).name == want.name


def test_urdf_import_cli_errors_name_the_file_in_one_line_with_status_2(tmp_path):
    edit, message = NOT_WALKERS["three-legs"]
    legs = _variant(tmp_path, "three-legs", edit)
    (tmp_path / "bad.urdf").write_text("<robot")
    cases = [
        ((legs, "out.toml"), message),
        (("missing.urdf", "out.toml"), "missing.urdf: no such file"),
        ((RABBIT_URDF, "out.txt"), "out.txt: the model file must end in .toml"),
        (("bad.urdf", "out.toml"), "bad.urdf: not valid XML"),
        ((MODELS_DIR / "rabbit.toml", "out.toml"), "rabbit.toml: not a .urdf file"),
        ((RABBIT_URDF, "no/such/dir/out.toml"), "out.toml: cannot write"),
    ]
    for args, text in cases:
        proc = _cli("rabbit_codegen.urdf_import", *args, cwd=tmp_path)
        lines = proc.stderr.strip().splitlines()
        assert proc.returncode == 2 and len(lines) == 1, (args, proc.stderr)
        assert lines[0].startswith("error: ") and text in lines[0], (args, lines)
    assert not (tmp_path / "out.toml").exists() and not (tmp_path / "out.txt").exists()
