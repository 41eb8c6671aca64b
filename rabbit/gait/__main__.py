"""python -m rabbit.gait {report,atlas,optimize,export}: nominal gaits, margins, the speed atlas
and gait files for the C examples."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .._cli import InputError, Parser, out_dir, out_file
from .._cli import run as run_cli
from .single import GAITS_DIR, Gait, gait_path, read_gait_file


def _robust_arguments(parser) -> None:
    """--robust-torque D, --robust-sign, --robust-window (rabbit.gait.robust_torque)."""
    parser.add_argument(
        "--robust-torque",
        type=float,
        default=None,
        metavar="D",
        help="contact held for u + d, d in the box [-D, D]^4 [N m] (GaitTarget.robust_torque)",
    )
    parser.add_argument(
        "--robust-sign",
        default=None,
        help="the set of d: both ([-D, D]^4, default), positive ([0, D]^4), negative, or "
        "all-joints (t D (1, 1, 1, 1), t in [0, 1]: the paper's pulse) or all-joints-both "
        "(t in [-1, 1])",
    )
    parser.add_argument(
        "--robust-window",
        type=float,
        nargs=2,
        default=None,
        metavar=("START", "END"),
        help="the phases sigma where d is expected (default 0 1)",
    )


def _robust_option(args, meta: dict | None = None):
    """(d_max, sign, window) from the arguments, else from the file's target; None if off."""
    from .robust_torque import check_option, target_option

    stored = target_option(meta or {}) or (0.0, "both", (0.0, 1.0))
    d = args.robust_torque if args.robust_torque is not None else stored[0]
    sign = args.robust_sign or stored[1]
    window = tuple(args.robust_window) if args.robust_window is not None else stored[2]
    try:
        check_option(d, sign, window, "--robust-torque")
    except ValueError as exc:
        raise InputError(str(exc)) from None
    return (float(d), sign, window) if d > 0 else None


def _print_robust(found, option) -> None:
    from .robust_torque import report

    rep = report(found, option)
    lo, hi = rep["box"]
    print(
        f"  robust contact for u + d, d {rep['sign']} in [{lo:g}, {hi:g}] N m at phases "
        f"{rep['window'][0]:g}-{rep['window'][1]:g} (worst case over the set):"
    )
    for m in rep.get("members", [rep]):
        head = f"{m['speed']:.3f} m/s" if "speed" in m else "gait"
        print(
            f"    {head}: min F_n {m['min_normal_force']:7.1f} N, friction margin "
            f"{m['friction_margin']:7.1f} N, ratio {m['max_friction_ratio']:.3f}, binds at "
            f"sigma {m['binding_phase']:.2f}: {'holds' if m['valid'] else 'VIOLATED'}"
        )
    if "scan" in rep:
        sc = rep["scan"]
        verdict = "holds" if sc["all_valid"] else f"VIOLATED at {len(sc['invalid_paces'])}"
        print(
            f"    pace knob ({sc['points']} points): {verdict}; min F_n "
            f"{sc['min_normal_force']:.1f} N, friction margin {sc['friction_margin']:.1f} N "
            f"(worst at {sc['worst_pace']:.3f} m/s)"
        )


def _report_family(family, args) -> int:
    """Members and the dense scan along the pace knob; --figure writes the family figure."""
    from ..results import strict_json

    rep = family.report()
    robust = _robust_option(args, family.meta)
    if robust is not None and args.json:
        from .robust_torque import report

        rep["robust_torque"] = report(family, robust)
    if args.figure is not None:
        from .family_plot import plot_family

        rep["figure"] = str(plot_family(family, args.figure))
    if args.json:
        print(strict_json(rep))
        return 0
    lo, hi = rep["pace_range"]
    print(
        f"gait family '{rep['name']}' (M = {rep['M']}, model '{args.model}'): "
        f"pace {lo:.3f}-{hi:.3f} m/s"
    )
    print("  speed   step   time   torso   delta2  peak u  friction  min F_n")
    for m in rep["members"]:
        print(
            f"  {m['speed']:.3f}  {m['step_length']:.3f}  {m['step_time']:.3f}  "
            f"{m['torso']:.3f}  {m['delta2']:.3f}  {m['peak_torque']:6.1f}  "
            f"{m['max_friction_ratio']:.3f}     {m['min_normal_force']:6.1f}"
        )
    sc = rep["scan"]
    verdict = "all valid" if sc["all_valid"] else f"INVALID at {sc['invalid_paces']}"
    print(
        f"  dense scan ({sc['points']} points): {verdict}; F monotone: {sc['monotone']}; "
        f"|F - pace| <= {sc['max_speed_minus_pace']:.2g} m/s; invariance <= "
        f"{sc['max_invariance_error']:.1e}; friction <= {sc['max_friction_ratio']:.3f}; "
        f"F_n >= {sc['min_normal_force']:.1f} N; peak u <= {sc['max_peak_torque']:.1f} N m"
    )
    if robust is not None:
        _print_robust(family, robust)
    if "figure" in rep:
        print(f"  figure: {rep['figure']}")
    return 0


def _report(args) -> int:
    from ..results import strict_json
    from . import load_gait
    from .family import GaitFamily

    if args.figure is not None:
        out_file(args.figure, "--figure")
    found = load_gait(args.gait, model=args.model)
    if isinstance(found, GaitFamily):
        return _report_family(found, args)
    gait = found
    rep = gait.report()
    robust = _robust_option(args, gait.meta)
    if robust is not None:
        from .robust_torque import report

        rep["robust_torque"] = report(gait, robust)
    if args.json:
        print(strict_json(rep))
        return 0
    print(f"gait '{rep['name']}' (M = {rep['M']}, model '{args.model}')")
    print(f"  speed F(beta)     {rep['speed']:.6f} m/s")
    print(f"  step length       {rep['step_length']:.4f} m")
    print(f"  step time         {rep['step_time']:.4f} s")
    print(f"  delta^2           {rep['delta2']:.4f}")
    print(f"  theta+ / theta-   {rep['theta_plus']:.4f} / {rep['theta_minus']:.4f} rad")
    c = rep["characterization"]
    print(f"  beta_c            torso {c['torso']:.4f} rad, step {c['step_length']:.4f} m")
    print("  beta (rows: outputs q2..q5, columns: Bezier coefficients beta_0..beta_M)")
    for row in rep["beta"]:
        print("    " + "  ".join(f"{v:8.4f}" for v in row))
    print("  margins:")
    for k, v in rep["margins"].items():
        print(f"    {k:24s} {v: .6g}")
    verdict = "valid" if rep["valid"] else "INVALID: " + ", ".join(rep["reasons"])
    if rep["warnings"]:
        verdict += " (warnings: " + ", ".join(rep["warnings"]) + ")"
    print(f"  verdict: {verdict}")
    if robust is not None:
        _print_robust(gait, robust)
    return 0


def _gait_text(beta) -> str:
    """A gait as text for C: M, then beta's 4 rows (q2..q5), each value exactly (repr)."""
    rows = [" ".join(repr(float(v)) for v in row) for row in beta]
    return "\n".join([str(len(beta[0]) - 1), *rows]) + "\n"


def _export(args) -> int:
    """A single gait: the file only. A family: its spline table, from the model's library
    (which checks that the family was optimized for --model)."""
    out = out_file(args.out) if args.out is not None else None
    path = gait_path(args.gait)
    data = read_gait_file(path)
    if data.get("kind") == "family":
        from .family import GaitFamily

        text = GaitFamily.from_file(path, model=args.model).table_text()
    else:
        text = _gait_text(data["beta"])
    if out is None:
        sys.stdout.write(text)
    else:
        out.write_text(text)
    return 0


def _optimize_paths(args, names: list[str]) -> dict[str, Path]:
    """Where each target's gait file goes: --out FILE.json (one target) or --out DIR.

    The committed gaits (rabbit/gaits/) are RABBIT's: another model needs an --out."""
    from rabbit_codegen.model_files import load_model_file

    load_model_file(args.model)  # a bad model file: one error line before any work
    out = args.out
    if out is None:
        if args.model != "rabbit":
            raise InputError(
                f"--model {args.model}: give --out FILE.json or --out DIR (rabbit/gaits/ holds "
                "RABBIT's committed gaits)"
            )
        out = GAITS_DIR
    if out.suffix == ".json":
        if len(names) != 1:
            raise InputError(f"--out {out}: a file takes one target; give a folder for {names}")
        return {names[0]: out_file(out)}
    out_dir(out)
    out.mkdir(parents=True, exist_ok=True)
    return {name: out / f"{name}.json" for name in names}


def _optimize(args) -> int:
    from dataclasses import replace

    from .._library import require_casadi

    require_casadi("gait optimization (IPOPT)")
    from .family_optimize import FAMILIES
    from .optimize import TARGETS, GaitOptimizationError, optimize

    known = [*TARGETS, *FAMILIES]
    names = known if args.gait == "all" else [args.gait]
    unknown = [n for n in names if n not in known]
    if unknown:
        raise InputError(f"unknown gait target(s) {unknown}; known: {', '.join(known)}")
    paths = _optimize_paths(args, names)
    robust = _robust_option(args)
    extra = {}
    if robust is not None:
        keys = ("robust_torque", "robust_torque_sign", "robust_torque_window")
        extra = dict(zip(keys, robust))
    status = 0
    for name in names:
        if name in FAMILIES:
            target = replace(FAMILIES[name], model=args.model, **extra)
            if robust is not None:
                target = replace(target, name=paths[name].stem)
            if args.speed_range is not None:
                lo, hi = args.speed_range
                if not 0 < lo < target.start_speed < hi:
                    raise InputError(
                        f"--speed-range {lo} {hi}: needs 0 < LO < {target.start_speed} "
                        f"(the start member's speed) < HI"
                    )
                target = replace(target, bottom=lo, top=hi)
            status = max(status, _optimize_family(target, paths[name], args.workers))
            continue
        start = time.perf_counter()
        try:
            target = replace(TARGETS[name], model=args.model, **extra)
            result = optimize(target, verbose=args.verbose)
        except GaitOptimizationError as exc:
            print(f"error: {exc}\n  nothing written for '{name}'", file=sys.stderr)
            status = 1
            continue
        result.write(paths[name])
        print(f"wrote {paths[name]} ({time.perf_counter() - start:.1f} s)")
    return status


def _optimize_family(target, path: Path, workers: int = 2) -> int:
    from .family_optimize import build_family, write_members
    from .optimize import GaitOptimizationError

    start = time.perf_counter()
    try:
        members, ends = build_family(target, workers=workers)
    except GaitOptimizationError as exc:
        print(f"error: {exc}\n  nothing written for '{target.name}'", file=sys.stderr)
        return 1
    write_members(members, target, path, ends)
    print(
        f"wrote {path} ({len(members)} members, {members[0].speed:.3f}-{members[-1].speed:.3f} "
        f"m/s, {time.perf_counter() - start:.0f} s)"
    )
    for end in ("bottom", "top"):
        print(f"  {end}: {ends.get(end, '-')}")
    return 0


def _atlas(args) -> int:
    from .atlas import run_atlas

    if args.n < 2:
        raise InputError(
            f"--n {args.n}: the grid needs at least 2 points per axis; give --n 2 or more"
        )
    gait = Gait.load(args.gait, model=args.model)
    out_dir(args.out)
    run_atlas(gait, args.out, n=args.n)
    return 0


def main(argv: list[str] | None = None) -> int:
    common = argparse.ArgumentParser(add_help=False)
    common.add_argument(
        "--debug", action="store_true", default=argparse.SUPPRESS, help="tracebacks for errors"
    )
    parser = Parser(prog="python -m rabbit.gait", description=__doc__, parents=[common])
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("report", help="print the nominal gait and its margins", parents=[common])
    rep.add_argument("--gait", default="paper", help="committed gait name or JSON path")
    rep.add_argument("--model", default="rabbit", help="built-in name, .toml or .urdf path")
    rep.add_argument("--json", action="store_true", help="machine-readable output")
    rep.add_argument(
        "--figure", type=Path, default=None, help="a gait family: write its figure (PNG) here"
    )
    _robust_arguments(rep)
    rep.set_defaults(run=_report)
    opt = sub.add_parser(
        "optimize", help="rerun the nominal gait optimization (IPOPT)", parents=[common]
    )
    opt.add_argument("--gait", default="all", help="target name or 'all'")
    opt.add_argument(
        "--model", default="rabbit", help="the robot: built-in name, .toml or .urdf path"
    )
    opt.add_argument(
        "--out",
        type=Path,
        default=None,
        help="FILE.json (one target) or folder (default for RABBIT: rabbit/gaits/)",
    )
    opt.add_argument("--verbose", action="store_true")
    opt.add_argument(
        "--workers",
        type=int,
        choices=(1, 2),
        default=2,
        help="a family: 2 runs independent solves side by side (the same result), 1 in turn",
    )
    opt.add_argument(
        "--speed-range",
        type=float,
        nargs=2,
        metavar=("LO", "HI"),
        default=None,
        help="a family's ladder ends [m/s] (default 0.4 1.8); it stops earlier where no "
        "valid member exists",
    )
    _robust_arguments(opt)
    opt.set_defaults(run=_optimize)
    atl = sub.add_parser("atlas", help="speed and validity over a grid of beta_c", parents=[common])
    atl.add_argument("--gait", default="paper")
    atl.add_argument("--model", default="rabbit", help="built-in name, .toml or .urdf path")
    atl.add_argument("--out", type=Path, required=True)
    atl.add_argument("--n", type=int, default=41, help="grid points per axis")
    atl.set_defaults(run=_atlas)
    exp = sub.add_parser(
        "export",
        help="the gait as text for C (examples/embedded_loop.c): M, then beta row by row",
        parents=[common],
    )
    exp.add_argument("--gait", default="paper", help="committed gait name or JSON path")
    exp.add_argument("--out", type=Path, default=None, help="file (default: stdout)")
    exp.add_argument("--model", default="rabbit", help="built-in name, .toml or .urdf path")
    exp.set_defaults(run=_export)
    args = parser.parse_args(argv)
    return run_cli(lambda: args.run(args), getattr(args, "debug", False))


if __name__ == "__main__":
    sys.exit(main())
