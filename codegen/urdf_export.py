"""URDF export of a model file: the walker as FROST-style URDF (torso-rooted, no base joint).

Joints turn about y; in the zero pose the torso points up (+z) from the hip at the torso's
origin and the legs hang down (-z); a massless fixed `head` link marks the torso's length
and a massless fixed foot link each shin's end. Transmissions carry the gear ratio and the
rotor inertia (mechanicalReduction, motorInertia). rabbit_codegen.urdf reads it back to
the same parameters (every number is written exactly, repr).
"""

from __future__ import annotations

from .params import Link, ModelParams

HEADER = '<?xml version="1.0"?>\n'


def _inertial(link: Link, z: float) -> str:
    i = repr(link.inertia)
    return (
        f'    <inertial>\n      <origin xyz="0 0 {z!r}" rpy="0 0 0"/>\n'
        f'      <mass value="{link.mass!r}"/>\n'
        f'      <inertia ixx="{i}" ixy="0" ixz="0" iyy="{i}" iyz="0" izz="{i}"/>\n'
        "    </inertial>\n"
    )


def _link(name: str, link: Link | None = None, z: float = 0.0) -> str:
    body = _inertial(link, z) if link is not None else ""
    return f'  <link name="{name}">\n{body}  </link>\n'


def _joint(name: str, kind: str, parent: str, child: str, z: float) -> str:
    extra = ""
    if kind == "revolute":
        extra = (
            '    <axis xyz="0 1 0"/>\n'
            '    <limit lower="-3.14159" upper="3.14159" effort="150" velocity="20"/>\n'
        )
    return (
        f'  <joint name="{name}" type="{kind}">\n    <parent link="{parent}"/>\n'
        f'    <child link="{child}"/>\n    <origin xyz="0 0 {z!r}" rpy="0 0 0"/>\n'
        f"{extra}  </joint>\n"
    )


def _transmission(joint: str, p: ModelParams) -> str:
    return (
        f'  <transmission name="{joint}_transmission">\n'
        "    <type>transmission_interface/SimpleTransmission</type>\n"
        f'    <joint name="{joint}">\n'
        "      <hardwareInterface>hardware_interface/EffortJointInterface</hardwareInterface>\n"
        "    </joint>\n"
        f'    <actuator name="{joint}_motor">\n'
        f"      <mechanicalReduction>{p.gear_ratio!r}</mechanicalReduction>\n"
        f"      <motorInertia>{p.rotor_inertia!r}</motorInertia>\n"
        "    </actuator>\n  </transmission>\n"
    )


def urdf_text(p: ModelParams, comment: str | None = None) -> str:
    """The URDF of model parameters p (legs 'left' and 'right'); `comment` replaces the
    default comment at its top."""
    if comment is None:
        comment = (
            "A planar five-link walker, exported from a rabbit model file. The planar base\n"
            "(x, z, rotation about y) is added by the importer; gravity is -z. Reflected rotor\n"
            f"inertia included in the source model: {str(p.include_rotor_inertia).lower()}."
        )
    lines = comment.splitlines()
    parts = [
        HEADER,
        "<!-- " + "\n     ".join(lines) + " -->\n",
        f'<robot name="{p.name}">\n',
        _link("torso", p.torso, p.torso.com),
        _link("head"),
        _joint("head_fixed", "fixed", "torso", "head", p.torso.length),
    ]
    joints = []
    for side in ("left", "right"):
        thigh, shin, foot = f"{side}_thigh", f"{side}_shin", f"{side}_foot"
        parts += [
            _link(thigh, p.femur, -p.femur.com),
            _link(shin, p.tibia, -p.tibia.com),
            _link(foot),
            _joint(f"{side}_hip", "revolute", "torso", thigh, 0.0),
            _joint(f"{side}_knee", "revolute", thigh, shin, -p.femur.length),
            _joint(f"{side}_ankle_fixed", "fixed", shin, foot, -p.tibia.length),
        ]
        joints += [f"{side}_hip", f"{side}_knee"]
    parts += [_transmission(j, p) for j in joints]
    parts.append("</robot>\n")
    return "".join(parts)


def main(argv: list[str] | None = None) -> int:
    """python -m rabbit_codegen.urdf_export [--model NAME|PATH] OUT.urdf"""
    import argparse
    import sys
    from pathlib import Path

    from .model_files import load_model_file
    from .params import ModelFileError

    parser = argparse.ArgumentParser(
        prog="python -m rabbit_codegen.urdf_export",
        description="Write the URDF of a model file (a built-in name, a .toml or a .urdf).",
    )
    parser.add_argument("out", type=Path, help="the .urdf file to write")
    parser.add_argument("--model", default="rabbit", help="built-in name, .toml or .urdf path")
    args = parser.parse_args(argv)
    try:
        p = load_model_file(args.model)
        args.out.write_text(urdf_text(p))
    except ModelFileError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        print(f"error: {args.out}: cannot write ({exc.strerror or exc})", file=sys.stderr)
        return 2
    print(f"wrote {args.out} (model '{p.name}')")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
