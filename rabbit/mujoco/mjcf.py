"""MJCF (MuJoCo XML) export of a RABBIT model file: an independent plant for the controller.

The robot is five rigid links in the vertical plane: two legs (tibia + femur each) and a
torso, joined at the hip, with point feet. rabbit describes a pose by absolute link angles,
each the angle of the vector from the link's lower joint to its upper joint (torso: hip to
head), measured clockwise from the backward horizontal, so a vertical link is at pi/2 and a
link whose upper end is ahead of its lower end is above pi/2; the stance foot is the origin,
x points forward, y up. The MuJoCo world has z up, so rabbit's (x, y) is MuJoCo's (x, z).

Body tree (one chain, rooted at the foot of leg "a")::

    world
     +- tibia_a    joints base_x, base_z (slides), base_pitch (hinge), all at foot a
         +- femur_a    joint knee_a (at knee a)
             +- torso      joint hip_a (at the hip)
                 +- femur_b    joint hip_b (at the hip)
                     +- tibia_b    joint knee_b (at knee b; foot b at its end)

Every body frame sits at the link's joint nearer the foot of leg a, and in qpos = 0 every
link is vertical (all absolute angles pi/2) with both feet at the origin. A positive hinge
angle about MuJoCo's +y axis tilts +z toward +x, which is rabbit's clockwise direction,
so with theta = qpos[2:7] the absolute angles of (tibia_a, femur_a, torso, femur_b, tibia_b)
are pi/2 + cumsum(theta). When leg a is on the ground these are rabbit's q; when leg b is,
rabbit's q is the same five angles reversed (the legs swap roles; because every angle
points from lower to upper joint, no angle changes sign).

Each hinge angle is, up to sign, one of rabbit's relative joint angles (knee = femur minus
tibia, hip = torso minus femur), so the reflected rotor inertia J_r N^2 of a model file with
`include_rotor_inertia = true` is exactly the hinge `armature`. The four motors, named after
their joints, take as ctrl the torque [N m] acting on that relative angle (upper link
minus lower link); `gear = -1` on leg b's joints makes that so. With leg a on the ground
the ctrl vector (knee_a, hip_a, hip_b, knee_b) equals rabbit's u = (stance knee, stance
hip, swing hip, swing knee); with leg b on the ground it is u reversed.

Masses, centres of mass (along each link, measured from the joint nearer the hip as the
model file does) and inertias about the COM are copied from the model file; geoms carry no
mass. Only the inertia about y acts in the plane; the other two principal moments are set
equal to it so the inertia is valid.

Contact (`weld_stance=False`): each foot is a sphere of radius `foot_radius` (0.1 mm)
centred at the foot point. Its contacts have a margin of `CONTACT_MARGIN` (1 um): MuJoCo
then treats a foot as touching when it is less than the margin above the floor, so the
floor plane lies foot_radius + margin below z = 0, and a foot at height 0 touches it at
once (without the margin a foot started exactly on the floor flies free for one step).
Friction is an elliptic cone with coefficient mu (condim 3: in the plane,
|F_t| <= mu F_n exactly); `impratio` = 10 makes the friction constraint stiffer than
the normal one, against micro-slip. The softness is tuned toward the rigid, perfectly
plastic impact that rabbit's impact map assumes:

* timestep 0.1 ms and solref time constant 0.2 ms = 2 timestep, the least MuJoCo accepts
  (a smaller one is silently raised to it);
* solref damping ratio 10 (overdamped). The contact's reference acceleration is
  -b v - k r with b = 2 / (dmax timeconst) and k = d / (dmax timeconst dampratio)^2; the
  damping b stops the foot within one step, and a small k keeps the penetration r, which
  the foot builds up in the step before its contact is detected, from pushing it back out.
  With the critically damped ratio 1 and a foot that entered the floor for one step
  (no margin), a strike at 1.9 m/s rebounded at 0.47 m/s whatever the timestep, since
  r ~ v timestep and k r timestep ~ v / 2; with the margin, ratio 1 leaves 0.17 % of max
  |dq| after a strike, ratio 10 0.05 %;
* solimp = (0.99, 0.999, 0.001, 0.5, 2): the constraint takes 99-99.9 % of the force
  that would meet its reference acceleration.

Measured with these defaults (rabbit.mujoco.check_contact, MuJoCo 4.0.1, on five gaits: the
committed paper and low-torque gaits and the family at 0.6, 1.0 and 1.4 m/s): a strike is
over in one 0.1 ms step (the foot's speed falls below 1 % of its strike speed) without
rebound or slip (< 1 um); that step's impulse is within 1.7 % of the rigid map's, and
the velocities 2 ms later within 0.05 % of max |dq| of the rigid model over the same
window (0.1 % at a 0.5 ms step). In single
support the contact-held robot follows the pinned-foot model to 0.003 rad/s over 0.1 s;
its foot point travels 0.1 mm per radian of tibia rotation, the rolling of the sphere.
Touch sensors `foot_a_touch`, `foot_b_touch` report each foot's normal force, the signal
for detecting an impact.

`weld_stance=True` drops the two slides: the base hinge sits at the world origin, which pins
foot a there (rabbit's single support with leg a as stance), and contact is disabled. That
5-DOF model is the one whose mass matrix and gravity equal rabbit's D(q) and G(q) after the
change of coordinates; use it with a fine timestep and RK4 for energy checks.

`build` loads the text into MuJoCo (the optional `mujoco` package, imported on first use).

Command line: `python -m rabbit.mujoco.mjcf FILE [--model NAME_OR_PATH] [--friction MU]
[--torque-limit N] [--timestep S] [--weld-stance]` writes FILE.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path
from types import ModuleType
from typing import Any

from rabbit_codegen.model_files import load_model_file as load_model
from rabbit_codegen.params import ModelParams

from .._cli import InputError, Parser, out_file
from .._cli import run as run_cli

FOOT_RADIUS = 1e-4
"""[m] radius of the foot spheres: small enough to be a point foot."""

CONTACT_MARGIN = 1e-6
"""[m] contact margin of the feet and the floor (the floor is lowered by as much)."""

TIMESTEP = 1e-4
"""[s] default integration step of the contact model."""

TIMECONST = 2.0 * TIMESTEP
"""[s] default contact time constant (solref[0]): 2 timestep, the least MuJoCo accepts."""

DAMPRATIO = 10.0
"""Default contact damping ratio (solref[1]): overdamped, so a strike does not rebound."""

SOLIMP = (0.99, 0.999, 0.001, 0.5, 2.0)
"""Contact impedance (dmin, dmax, width [m], midpoint, power): near rigid."""

IMPRATIO = 10.0
"""Ratio of friction to normal constraint stiffness (elliptic cones)."""

BODY_NAMES = ("tibia_a", "femur_a", "torso", "femur_b", "tibia_b")
HINGE_NAMES = ("base_pitch", "knee_a", "hip_a", "hip_b", "knee_b")
ACTUATOR_NAMES = ("knee_a", "hip_a", "hip_b", "knee_b")
ACTUATOR_GEARS = (1.0, 1.0, -1.0, -1.0)
"""ctrl of each motor = torque on (upper link angle - lower link angle) at its joint."""


def _f(x: float) -> str:
    """A float written so that MuJoCo reads back the same double."""
    return repr(float(x))


def _vec(*xs: float) -> str:
    return " ".join(_f(x) for x in xs)


def _check(name: str, value: float, *, low: float = 0.0, strict: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise InputError(f"{name}: must be a number, got {value!r}")
    value = float(value)
    ok = math.isfinite(value) and (value > low if strict else value >= low)
    if not ok:
        raise InputError(f"{name}: must be finite and {'>' if strict else '>='} {low}, got {value}")
    return value


def _inertial(mass: float, com_z: float, inertia: float) -> str:
    return (
        f'<inertial pos="0 0 {_f(com_z)}" mass="{_f(mass)}" '
        f'diaginertia="{_vec(inertia, inertia, inertia)}"/>'
    )


def _capsule(name: str, z0: float, z1: float, rgba: str) -> str:
    return (
        f'<geom name="{name}" type="capsule" fromto="0 0 {_f(z0)} 0 0 {_f(z1)}" '
        f'size="0.02" rgba="{rgba}" contype="0" conaffinity="0" group="1"/>'
    )


def to_mjcf(
    params: ModelParams,
    *,
    friction: float = 0.7,
    torque_limit: float = 150.0,
    timestep: float = TIMESTEP,
    weld_stance: bool = False,
    timeconst: float | None = None,
    dampratio: float = DAMPRATIO,
    solimp: tuple[float, ...] = SOLIMP,
    impratio: float = IMPRATIO,
    foot_radius: float = FOOT_RADIUS,
    integrator: str = "implicitfast",
) -> str:
    """The MJCF text of the robot described by `params` (a loaded model file).

    friction: foot-floor friction coefficient mu (> 0). torque_limit [N m]: each motor's
    ctrlrange is +-torque_limit. timestep [s]: integration step. weld_stance: pin foot a to
    the origin (no slides, no contact) for comparing with the pinned-foot dynamics.
    timeconst [s]: contact solref time constant (default 2 timestep);
    dampratio: solref damping ratio.
    solimp, impratio, foot_radius [m], integrator: contact and solver settings; the module
    docstring explains the defaults.
    """
    friction = _check("friction", friction)
    torque_limit = _check("torque limit", torque_limit)
    timestep = _check("timestep", timestep)
    foot_radius = _check("foot radius", foot_radius)
    impratio = _check("impratio", impratio)
    if timeconst is None:
        timeconst = 2.0 * timestep
    timeconst = _check("timeconst", timeconst)
    dampratio = _check("dampratio", dampratio)
    if len(solimp) != 5:
        raise InputError(f"solimp: needs 5 numbers, got {len(solimp)}")
    if integrator not in ("Euler", "RK4", "implicit", "implicitfast"):
        raise InputError(
            f"integrator: {integrator!r} is not one of Euler, RK4, implicit, implicitfast"
        )
    t, f, T = params.tibia, params.femur, params.torso
    armature = params.reflected_inertia
    arm = f' armature="{_f(armature)}"' if armature else ""
    contact_attrs = (
        f'condim="3" friction="{_vec(friction, 0.005, 0.0001)}" '
        f'solref="{_vec(timeconst, dampratio)}" solimp="{_vec(*solimp)}" '
        f'margin="{_f(CONTACT_MARGIN)}"'
    )
    flags = (
        '<flag energy="enable"/>'
        if not weld_stance
        else ('<flag energy="enable" contact="disable"/>')
    )
    if weld_stance:
        base_joints = '<joint name="base_pitch" type="hinge" axis="0 1 0"/>'
    else:
        base_joints = (
            '<joint name="base_x" type="slide" axis="1 0 0"/>\n'
            '        <joint name="base_z" type="slide" axis="0 0 1"/>\n'
            '        <joint name="base_pitch" type="hinge" axis="0 1 0"/>'
        )
    leg_rgba, other_rgba, torso_rgba = "0.2 0.4 0.8 1", "0.8 0.4 0.2 1", "0.5 0.5 0.5 1"

    def foot(name: str, z: float) -> str:
        return (
            f'<geom name="{name}" type="sphere" pos="0 0 {_f(z)}" size="{_f(foot_radius)}" '
            f'rgba="0 0 0 1" {contact_attrs}/>\n'
            f'{" " * 8}<site name="{name}_site" type="sphere" pos="0 0 {_f(z)}" '
            f'size="{_f(2.0 * foot_radius)}"/>'
        )

    motors = "\n".join(
        f'    <motor name="{n}" joint="{n}" gear="{_f(g)}" ctrllimited="true" '
        f'ctrlrange="{_vec(-torque_limit, torque_limit)}"/>'
        for n, g in zip(ACTUATOR_NAMES, ACTUATOR_GEARS)
    )
    return f"""<mujoco model="{params.name}">
  <!-- Written by rabbit.mujoco.mjcf from {Path(params.source).name or "a model file"}
       (sha256 {params.sha256 or "unknown"}). Planar five-link biped; see rabbit/mujoco/mjcf.py
       for the conventions. weld_stance={weld_stance} -->
  <compiler angle="radian" inertiafromgeom="false" autolimits="true"/>
  <option timestep="{_f(timestep)}" gravity="0 0 {_f(-params.gravity)}"
          integrator="{integrator}" cone="elliptic" impratio="{_f(impratio)}"
          iterations="100" tolerance="1e-12" ls_iterations="50">
    {flags}
  </option>
  <worldbody>
    <geom name="floor" type="plane" pos="0 0 {_f(-foot_radius - CONTACT_MARGIN)}" size="50 1 0.1"
          rgba="0.9 0.9 0.9 1" {contact_attrs}/>
    <body name="tibia_a" pos="0 0 0">
        {base_joints}
        {_inertial(t.mass, t.length - t.com, t.inertia)}
        {_capsule("tibia_a_geom", 0.0, t.length, leg_rgba)}
        {foot("foot_a", 0.0)}
      <body name="femur_a" pos="0 0 {_f(t.length)}">
        <joint name="knee_a" type="hinge" axis="0 1 0"{arm}/>
        {_inertial(f.mass, f.length - f.com, f.inertia)}
        {_capsule("femur_a_geom", 0.0, f.length, leg_rgba)}
        <body name="torso" pos="0 0 {_f(f.length)}">
          <joint name="hip_a" type="hinge" axis="0 1 0"{arm}/>
          {_inertial(T.mass, T.com, T.inertia)}
          {_capsule("torso_geom", 0.0, T.length, torso_rgba)}
          <body name="femur_b" pos="0 0 0">
            <joint name="hip_b" type="hinge" axis="0 1 0"{arm}/>
            {_inertial(f.mass, -f.com, f.inertia)}
            {_capsule("femur_b_geom", 0.0, -f.length, other_rgba)}
            <body name="tibia_b" pos="0 0 {_f(-f.length)}">
              <joint name="knee_b" type="hinge" axis="0 1 0"{arm}/>
              {_inertial(t.mass, -t.com, t.inertia)}
              {_capsule("tibia_b_geom", 0.0, -t.length, other_rgba)}
              {foot("foot_b", -t.length)}
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
{motors}
  </actuator>
  <sensor>
    <touch name="foot_a_touch" site="foot_a_site"/>
    <touch name="foot_b_touch" site="foot_b_site"/>
  </sensor>
</mujoco>
"""


class MujocoUnavailableError(RuntimeError):
    """The `mujoco` package is not installed."""


def require_mujoco() -> ModuleType:
    """The `mujoco` module, or MujocoUnavailableError naming `pip install mujoco`."""
    try:
        import mujoco
    except ImportError as exc:
        raise MujocoUnavailableError(
            f"the MuJoCo plant needs the mujoco package ({exc}): pip install mujoco"
        ) from None
    return mujoco


def build(params: ModelParams | str = "rabbit", **mjcf_options) -> tuple[Any, Any]:
    """(MjModel, MjData) of the exported model; `params` is a ModelParams or a model name."""
    mujoco = require_mujoco()
    if not isinstance(params, ModelParams):
        params = load_model(params)
    model = mujoco.MjModel.from_xml_string(to_mjcf(params, **mjcf_options))
    return model, mujoco.MjData(model)


def main(argv: list[str] | None = None) -> int:
    parser = Parser(
        prog="python -m rabbit.mujoco.mjcf",
        description="Write the MuJoCo (MJCF) model of a RABBIT model file.",
    )
    parser.add_argument("file", type=Path, help="the .xml file to write")
    parser.add_argument(
        "--model", default="rabbit", help="built-in model name, .toml or .urdf path"
    )
    parser.add_argument("--friction", type=float, default=0.7, help="foot friction mu")
    parser.add_argument("--torque-limit", type=float, default=150.0, help="motor limit [N m]")
    parser.add_argument("--timestep", type=float, default=TIMESTEP, help="MuJoCo timestep [s]")
    parser.add_argument(
        "--weld-stance", action="store_true", help="pin foot a to the origin (no contact)"
    )
    parser.add_argument("--debug", action="store_true", help="tracebacks for errors")
    args = parser.parse_args(argv)

    def body() -> int:
        path = out_file(args.file, "FILE")
        params = load_model(args.model)
        text = to_mjcf(
            params,
            friction=args.friction,
            torque_limit=args.torque_limit,
            timestep=args.timestep,
            weld_stance=args.weld_stance,
        )
        path.write_text(text)
        print(f"wrote {path} (model {params.name}, mu {args.friction}, limit {args.torque_limit})")
        return 0

    return run_cli(body, args.debug)


if __name__ == "__main__":
    sys.exit(main())
