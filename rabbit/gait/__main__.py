"""python -m rabbit.gait {report,atlas,optimize,export}: nominal gaits, margins, the speed atlas
and gait files for the C examples."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import GAITS_DIR, Gait, UnknownGaitError


def _report(args) -> int:
    gait = Gait.load(args.gait, model=args.model)
    rep = gait.report()
    if args.json:
        print(json.dumps(rep, indent=2))
        return 0
    print(f"gait '{rep['name']}' (M = {rep['M']}, model '{args.model}')")
    print(f"  speed F(beta)     {rep['speed']:.6f} m/s")
    print(f"  step length       {rep['step_length']:.4f} m")
    print(f"  step time         {rep['step_time']:.4f} s")
    print(f"  delta^2           {rep['delta2']:.4f}")
    print(f"  theta+ / theta-   {rep['theta_plus']:.4f} / {rep['theta_minus']:.4f} rad")
    c = rep["characterization"]
    print(f"  beta_c            torso {c['torso']:.4f} rad, step {c['step_length']:.4f} m")
    print("  alpha (rows q2..q5):")
    for row in rep["alpha"]:
        print("    " + "  ".join(f"{v:8.4f}" for v in row))
    print("  margins:")
    for k, v in rep["margins"].items():
        print(f"    {k:24s} {v: .6g}")
    verdict = "valid" if rep["valid"] else "INVALID: " + ", ".join(rep["reasons"])
    if rep["warnings"]:
        verdict += " (warnings: " + ", ".join(rep["warnings"]) + ")"
    print(f"  verdict: {verdict}")
    return 0


def _export(args) -> int:
    """Reads the gait file only: no compiled library is needed (nor built)."""
    from ..embedded_reference import gait_to_text

    path = Path(args.gait)
    if path.suffix != ".json":
        path = GAITS_DIR / f"{args.gait}.json"
    if not path.is_file():
        known = ", ".join(sorted(p.stem for p in GAITS_DIR.glob("*.json")))
        raise UnknownGaitError(f"unknown gait {args.gait!r}: committed gaits are {known}")
    data = json.loads(path.read_text())
    if data.get("kind") == "family":
        from .family import GaitFamily

        text = GaitFamily.from_file(path).table_text()
    else:
        text = gait_to_text(data["beta"])
    if args.out is None:
        sys.stdout.write(text)
    else:
        args.out.write_text(text)
    return 0


def _optimize(args) -> int:
    from .family_optimize import FAMILIES
    from .optimize import TARGETS, GaitOptimizationError, optimize

    known = [*TARGETS, *FAMILIES]
    names = known if args.gait == "all" else [args.gait]
    unknown = [n for n in names if n not in known]
    if unknown:
        print(
            f"error: unknown gait target(s) {unknown}; known: {', '.join(known)}", file=sys.stderr
        )
        return 2
    status = 0
    args.out.mkdir(parents=True, exist_ok=True)
    for name in names:
        if name in FAMILIES:
            status = max(status, _optimize_family(FAMILIES[name], args.out))
            continue
        try:
            result = optimize(TARGETS[name], verbose=args.verbose)
        except GaitOptimizationError as exc:
            print(f"error: {exc}\n  nothing written for '{name}'", file=sys.stderr)
            status = 1
            continue
        path = args.out / f"{name}.json"
        result.write(path)
        print(f"wrote {path}")
    return status


def _optimize_family(target, out: Path) -> int:
    from .family_optimize import build_family, write_members
    from .optimize import GaitOptimizationError

    try:
        members = build_family(target)
    except GaitOptimizationError as exc:
        print(f"error: {exc}\n  nothing written for '{target.name}'", file=sys.stderr)
        return 1
    path = out / f"{target.name}.json"
    write_members(members, target, path)
    print(
        f"wrote {path} ({len(members)} members, {members[0].speed:.3f}-{members[-1].speed:.3f} m/s)"
    )
    return 0


def _atlas(args) -> int:
    from .atlas import run_atlas

    run_atlas(Gait.load(args.gait, model=args.model), args.out, n=args.n)
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rabbit.gait", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("report", help="print the nominal gait and its margins")
    rep.add_argument("--gait", default="paper", help="committed gait name or JSON path")
    rep.add_argument("--model", default="rabbit")
    rep.add_argument("--json", action="store_true", help="machine-readable output")
    rep.set_defaults(run=_report)
    opt = sub.add_parser("optimize", help="rerun the nominal gait optimization (IPOPT)")
    opt.add_argument("--gait", default="all", help="target name or 'all'")
    opt.add_argument("--out", type=Path, default=GAITS_DIR)
    opt.add_argument("--verbose", action="store_true")
    opt.set_defaults(run=_optimize)
    atl = sub.add_parser("atlas", help="speed and validity over a grid of beta_c")
    atl.add_argument("--gait", default="paper")
    atl.add_argument("--model", default="rabbit")
    atl.add_argument("--out", type=Path, required=True)
    atl.add_argument("--n", type=int, default=41, help="grid points per axis")
    atl.set_defaults(run=_atlas)
    exp = sub.add_parser(
        "export",
        help="the gait as text for C (examples/embedded_loop.c): M, then beta row by row",
    )
    exp.add_argument("--gait", default="paper", help="committed gait name or JSON path")
    exp.add_argument("--out", type=Path, default=None, help="file (default: stdout)")
    exp.set_defaults(run=_export)
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except UnknownGaitError as exc:
        print(f"error: {exc.args[0]}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
