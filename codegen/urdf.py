"""URDF import of planar serial five-link walkers (standard library only: xml.etree).

Accepted: a torso-rooted tree with no floating base (the planar base, x, height and pitch,
is added by convention, as FROST does), two legs of two links each (thigh, shin) on
revolute or continuous joints about one common axis, every link along one direction in
the zero pose, both hips at one point, identical legs. Optional massless fixed children:
a head on the torso (its origin gives the torso's length) and a point foot on each shin
(its origin gives the shin's length; without one, the shin's cylinder or box geometry).

Read: masses; COMs (distance along the link from the joint nearer the hip; a COM off the
link's line in the plane is refused); the inertia about the joint axis through the COM,
I_a = a^T R I R^T a (R: the inertial frame's rotation in the torso frame); link lengths
from joint origins; transmissions (mechanicalReduction N, motorInertia J_r: the model's
gear_ratio and rotor_inertia; the reflected inertia J_r N^2 is NOT included by default,
as in rabbit.toml and as Pinocchio reads the file). URDF has no gravity: 9.81 m/s^2.

Anything else is refused with one line naming the link or joint (UrdfError).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .params import Link, ModelFileError

GRAVITY = 9.81
"""URDF carries no gravity; the walker's model uses this one [m/s^2]."""
TOL = 1e-9
"""Geometric tolerance [m, or unit vectors] on parallel axes, coincident points, COM lines."""
MOVING = ("revolute", "continuous")


class UrdfError(ModelFileError):
    """A URDF that is not a planar serial five-link walker (the message names the culprit)."""


@dataclass(frozen=True)
class UrdfJoint:
    name: str
    kind: str
    parent: str
    child: str
    xyz: np.ndarray
    rpy: np.ndarray
    axis: np.ndarray


@dataclass(frozen=True)
class UrdfWalker:
    """What a walker URDF holds, in the model's terms (legs identical)."""

    name: str
    torso: Link
    femur: Link
    tibia: Link
    rotor_inertia: float = 0.0
    gear_ratio: float = 1.0
    axis: tuple = (0.0, 1.0, 0.0)  # the common joint axis in the torso frame
    joints: dict = field(default_factory=dict)  # role -> joint name (hip_a, knee_a, ...)


def _vec(text: str | None, default: tuple, where: str) -> np.ndarray:
    if text is None:
        return np.array(default, dtype=float)
    try:
        values = [float(v) for v in text.split()]
    except ValueError:
        raise UrdfError(f"{where}: {text!r} is not three numbers") from None
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise UrdfError(f"{where}: {text!r} is not three finite numbers")
    return np.array(values)


def rotation(rpy: np.ndarray) -> np.ndarray:
    """URDF's fixed-axis roll-pitch-yaw: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = rpy
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


def _origin(elem: ET.Element | None, where: str) -> tuple[np.ndarray, np.ndarray]:
    if elem is None:
        return np.zeros(3), np.zeros(3)
    return (
        _vec(elem.get("xyz"), (0, 0, 0), f"{where} origin xyz"),
        _vec(elem.get("rpy"), (0, 0, 0), f"{where} origin rpy"),
    )


def _parse(path: Path) -> tuple[str, dict, list[UrdfJoint], ET.Element]:
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise UrdfError(f"{path}: not valid XML: {exc}") from None
    if root.tag != "robot":
        raise UrdfError(f"{path}: the root element is <{root.tag}>, not <robot>")
    links = {e.get("name"): e for e in root.findall("link")}
    joints = []
    for e in root.findall("joint"):
        name, kind = e.get("name"), e.get("type")
        where = f"joint '{name}'"
        parent, child = e.find("parent"), e.find("child")
        if parent is None or child is None:
            raise UrdfError(f"{path}: {where} lacks a <parent> or <child>")
        xyz, rpy = _origin(e.find("origin"), where)
        ax = e.find("axis")
        axis = _vec(ax.get("xyz") if ax is not None else None, (1, 0, 0), f"{where} axis")
        joints.append(UrdfJoint(name, kind, parent.get("link"), child.get("link"), xyz, rpy, axis))
    return root.get("name") or path.stem, links, joints, root


def _check_tree(path: Path, links: dict, joints: list[UrdfJoint]) -> str:
    """The root link's name; refuses closed chains, unknown links and non-planar joints."""
    parents: dict[str, str] = {}
    for j in joints:
        for end in (j.parent, j.child):
            if end not in links:
                raise UrdfError(f"{path}: joint '{j.name}' names an unknown link '{end}'")
        if j.child in parents:
            raise UrdfError(
                f"{path}: link '{j.child}' is the child of joints '{parents[j.child]}' and "
                f"'{j.name}': a closed chain; a walker is a tree rooted at the torso"
            )
        parents[j.child] = j.name
        if j.kind in ("floating", "planar"):
            raise UrdfError(
                f"{path}: joint '{j.name}' is {j.kind}: the planar base is added by "
                "convention; root the file at the torso link, without a base joint"
            )
        if j.kind not in (*MOVING, "fixed"):
            raise UrdfError(
                f"{path}: joint '{j.name}' has type '{j.kind}'; a walker's joints are "
                "revolute or continuous (fixed for a head or a point foot)"
            )
    roots = [n for n in links if n not in parents]
    if len(roots) != 1:
        raise UrdfError(f"{path}: {len(roots)} root links {roots}; a walker has one (the torso)")
    return roots[0]


def _float(text: str, where: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise UrdfError(f"{where}: {text!r} is not a number") from None
    if not math.isfinite(value):
        raise UrdfError(f"{where}: {text!r} is not finite")
    return value


def _inertial(elem: ET.Element, where: str) -> tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """(mass, COM xyz, inertial rpy, 3x3 inertia about the COM) of a link, zeros if none."""
    inertial = elem.find("inertial")
    if inertial is None:
        return 0.0, np.zeros(3), np.zeros(3), np.zeros((3, 3))
    m = inertial.find("mass")
    mass = _float(m.get("value", "0"), f"{where} mass") if m is not None else 0.0
    xyz, rpy = _origin(inertial.find("origin"), f"{where} inertial")
    i = inertial.find("inertia")

    def get(key: str) -> float:
        return _float(i.get(key, "0"), f"{where} inertia {key}") if i is not None else 0.0

    ixx, iyy, izz, ixy, ixz, iyz = (get(k) for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz"))
    tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    return mass, xyz, rpy, tensor


def _geometry_length(elem: ET.Element, d_local: np.ndarray) -> float | None:
    """A link's cylinder length or box extent along its own direction, if it has one."""
    for tag in ("collision", "visual"):
        for g in elem.findall(f"{tag}/geometry"):
            cyl, box = g.find("cylinder"), g.find("box")
            if cyl is not None and cyl.get("length"):
                return float(cyl.get("length"))
            if box is not None and box.get("size"):
                size = _vec(box.get("size"), (0, 0, 0), "box size")
                return float(abs(size @ d_local))
    return None


def _has_size(elem: ET.Element) -> str | None:
    """A description of a link's collision geometry if it has any size (None: a point)."""
    for g in elem.findall("collision/geometry"):
        for shape in g:
            sizes = [
                float(x)
                for key, text in shape.attrib.items()
                if key != "filename"
                for x in text.split()
            ]
            if shape.tag == "mesh" or any(s > 0 for s in sizes):
                return f"{shape.tag} {shape.attrib}"
    return None


class _Frames:
    """Zero-pose transforms of every link in the torso (root) frame."""

    def __init__(self, root: str, joints: list[UrdfJoint]):
        self.R: dict[str, np.ndarray] = {root: np.eye(3)}
        self.p: dict[str, np.ndarray] = {root: np.zeros(3)}
        todo = list(joints)
        while todo:
            ready = [j for j in todo if j.parent in self.R]
            for j in ready:
                self.R[j.child] = self.R[j.parent] @ rotation(j.rpy)
                self.p[j.child] = self.p[j.parent] + self.R[j.parent] @ j.xyz
                todo.remove(j)

    def axis(self, j: UrdfJoint) -> np.ndarray:
        a = self.R[j.child] @ j.axis
        n = np.linalg.norm(a)
        if n < TOL:
            raise UrdfError(f"joint '{j.name}': its axis is zero")
        return a / n


def _link(path, links, frames, name, offset, span, direction, axis) -> Link:
    """A link from its joint nearer the hip, at `offset` from the link's frame, over the
    vector `span` to its other end, along `direction` (vectors in the torso frame, relative
    ones so that no rounding enters where the link's frame sits at its joint)."""
    where = f"link '{name}'"
    mass, xyz, rpy, tensor = _inertial(links[name], where)
    if mass <= 0:
        raise UrdfError(f"{path}: {where}: mass must be > 0, got {mass}")
    R = frames.R[name]
    c = R @ xyz - offset
    com = float(c @ direction)
    off = c - com * direction - (c @ axis) * axis
    if np.linalg.norm(off) > TOL:
        raise UrdfError(
            f"{path}: {where}: its COM is {np.linalg.norm(off):.3g} m off the link's line in "
            "the plane; the model puts each COM on its link's line"
        )
    Ri = R @ rotation(rpy)
    inertia = float(axis @ Ri @ tensor @ Ri.T @ axis)
    if inertia <= 0:
        raise UrdfError(
            f"{path}: {where}: its inertia about the joint axis {axis.round(6).tolist()} is "
            f"{inertia}; give it about that axis (e.g. iyy for axis y)"
        )
    length = float(span @ direction)
    if not 0 <= com <= length:
        raise UrdfError(f"{path}: {where}: its COM ({com} m) lies outside the link (0..{length})")
    return Link(length=length, mass=mass, inertia=inertia, com=com)


def read_urdf(path: str | Path) -> UrdfWalker:
    """The walker of a URDF file, or UrdfError naming what makes it something else."""
    path = Path(path)
    name, links, joints, root_elem = _parse(path)
    torso = _check_tree(path, links, joints)
    children: dict[str, list[UrdfJoint]] = {}
    for j in joints:
        children.setdefault(j.parent, []).append(j)
    frames = _Frames(torso, joints)

    def moving(link):
        return [j for j in children.get(link, []) if j.kind in MOVING]

    def fixed(link):
        return [j for j in children.get(link, []) if j.kind == "fixed"]

    hips = moving(torso)
    if len(hips) != 2:
        raise UrdfError(
            f"{path}: link '{torso}' (the torso) has {len(hips)} moving child joints "
            f"{[j.name for j in hips]}; a five-link walker has two legs"
        )
    legs = []
    for hip in hips:
        thigh = hip.child
        knees = moving(thigh)
        if len(knees) != 1 or fixed(thigh):
            raise UrdfError(
                f"{path}: link '{thigh}' (a thigh) has child joints "
                f"{[j.name for j in children.get(thigh, [])]}; a thigh has one: the knee"
            )
        shin = knees[0].child
        if moving(shin) or len(fixed(shin)) > 1:
            raise UrdfError(
                f"{path}: link '{shin}' (a shin) has child joints "
                f"{[j.name for j in children.get(shin, [])]}; a shin has at most a fixed foot"
            )
        legs.append((hip, knees[0], fixed(shin)))
    axis = frames.axis(hips[0])
    for hip, knee, _ in legs:
        for j in (hip, knee):
            if np.linalg.norm(np.cross(frames.axis(j), axis)) > TOL:
                raise UrdfError(
                    f"{path}: joint '{j.name}' turns about {frames.axis(j).round(6).tolist()}, "
                    f"not the common axis {axis.round(6).tolist()} of joint '{hips[0].name}'"
                )
    hip_point = frames.p[hips[0].child]
    if np.linalg.norm(frames.p[hips[1].child] - hip_point) > TOL:
        raise UrdfError(
            f"{path}: joints '{hips[0].name}' and '{hips[1].name}' (the hips) are at "
            "different points; the model has one hip"
        )
    knee0 = frames.p[legs[0][1].child]
    down = knee0 - hip_point
    if np.linalg.norm(down) < TOL:
        raise UrdfError(f"{path}: joint '{legs[0][1].name}' (a knee) is at the hip")
    down = down / np.linalg.norm(down)
    if abs(down @ axis) > TOL:
        raise UrdfError(
            f"{path}: joint '{legs[0][1].name}' is off the plane normal to the joint axis"
        )

    def along(point, base, what):
        v = point - base
        if np.linalg.norm(v - (v @ down) * down) > TOL or v @ down <= 0:
            raise UrdfError(
                f"{path}: {what} is not along the leg direction {down.round(6).tolist()} in "
                "the zero pose; every link must lie along one direction"
            )
        return point

    parsed = []
    for hip, knee, feet in legs:
        thigh, shin = hip.child, knee.child
        k = along(frames.p[shin], hip_point, f"joint '{knee.name}'")
        thigh_span = frames.R[thigh] @ knee.xyz
        for f in feet:
            _check_massless(path, links, f.child, "a foot")
            if size := _has_size(links[f.child]):
                raise UrdfError(
                    f"{path}: link '{f.child}' (a foot) has collision geometry {size}; "
                    "the model has point feet"
                )
        if feet:
            along(frames.p[feet[0].child], k, f"joint '{feet[0].name}' (the foot)")
            shin_span = frames.R[shin] @ feet[0].xyz
        else:
            glen = _geometry_length(links[shin], frames.R[shin].T @ down)
            if glen is None:
                raise UrdfError(
                    f"{path}: link '{shin}' (a shin) has no foot: add a fixed child link at "
                    "its end or a cylinder or box geometry of its length"
                )
            shin_span = glen * down
        parsed.append(
            (
                _link(path, links, frames, thigh, np.zeros(3), thigh_span, down, axis),
                _link(path, links, frames, shin, np.zeros(3), shin_span, down, axis),
            )
        )
    for i in range(2):  # femur, tibia
        a, b = parsed[0][i], parsed[1][i]
        if not np.allclose(
            [a.length, a.mass, a.inertia, a.com],
            [b.length, b.mass, b.inertia, b.com],
            rtol=TOL,
            atol=0,
        ):
            raise UrdfError(
                f"{path}: links '{legs[0][i].child}' and '{legs[1][i].child}' differ ({a} vs "
                f"{b}); the model needs identical legs"
            )
    heads = fixed(torso)
    if len(heads) > 1:
        raise UrdfError(f"{path}: link '{torso}' has fixed children {[j.child for j in heads]}")
    up = -down
    if heads:
        _check_massless(path, links, heads[0].child, "the head")
        head = frames.p[heads[0].child]
        along(2 * hip_point - head, hip_point, f"joint '{heads[0].name}' (the head)")
    else:
        glen = _geometry_length(links[torso], frames.R[torso].T @ up)
        if glen is None:
            raise UrdfError(
                f"{path}: link '{torso}' (the torso) has no length: add a fixed child link "
                "(a head) at its top or a cylinder or box geometry of its length"
            )
        head = hip_point + glen * up
    torso_link = _link(path, links, frames, torso, hip_point, head - hip_point, up, axis)
    rotor, gear = _transmissions(path, root_elem, [j for h, k, _ in legs for j in (h, k)])
    roles = {}
    for side, (h, k, _) in zip("ab", legs):
        roles[f"hip_{side}"], roles[f"knee_{side}"] = h.name, k.name
    return UrdfWalker(
        name=name,
        torso=torso_link,
        femur=parsed[0][0],
        tibia=parsed[0][1],
        rotor_inertia=rotor,
        gear_ratio=gear,
        axis=tuple(axis.tolist()),
        joints=roles,
    )


def _check_massless(path: Path, links: dict, name: str, what: str) -> None:
    mass = _inertial(links[name], f"link '{name}'")[0]
    if mass > 0:
        raise UrdfError(
            f"{path}: link '{name}' ({what}, on a fixed joint) has mass {mass} kg; "
            "lump it into its parent link"
        )


def _tag_number(path: Path, where: str, elems: tuple, tag: str, default: float) -> float:
    """The number in the first <tag> of `elems` (actuator, then transmission), or default."""
    for elem in elems:
        e = elem.find(tag)
        if e is not None and e.text:
            try:
                return float(e.text)
            except ValueError:
                raise UrdfError(f"{path}: {where}: <{tag}> {e.text!r} is not a number") from None
    return default


def _transmissions(path: Path, root: ET.Element, joints: list[UrdfJoint]) -> tuple[float, float]:
    """(motorInertia, mechanicalReduction), the same on the four joints, or (0, 1) if none."""
    names = {j.name for j in joints}
    found: dict[str, tuple[float, float]] = {}
    for t in root.findall("transmission"):
        where = f"transmission '{t.get('name')}'"
        jn = [j.get("name") for j in t.findall("joint")]
        act = t.find("actuator")
        if act is None or len(jn) != 1:
            raise UrdfError(f"{path}: {where}: one <joint> and one <actuator> expected")
        if jn[0] not in names:
            raise UrdfError(f"{path}: {where} drives joint '{jn[0]}', not a hip or knee")
        found[jn[0]] = (
            _tag_number(path, where, (act, t), "motorInertia", 0.0),
            _tag_number(path, where, (act, t), "mechanicalReduction", 1.0),
        )
    if not found:
        return 0.0, 1.0
    for j in joints:
        if j.name not in found:
            raise UrdfError(f"{path}: joint '{j.name}' has no transmission; the others do")
        if found[j.name] != found[joints[0].name]:
            raise UrdfError(
                f"{path}: joint '{j.name}' has transmission {found[j.name]} (motorInertia, "
                f"mechanicalReduction), joint '{joints[0].name}' {found[joints[0].name]}; "
                "the model has four identical actuators"
            )
    rotor, gear = found[joints[0].name]
    if rotor < 0 or gear <= 0:
        raise UrdfError(f"{path}: joint '{joints[0].name}': motorInertia < 0 or reduction <= 0")
    return rotor, gear
