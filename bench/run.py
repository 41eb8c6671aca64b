"""Run the benchmarks: `make bench`, `python -m bench` or `python bench/run.py`.

    python -m bench [--quick] [--repeats N] [--json bench/results.json]
                    [--only dynamics,speed_map,closed_loop,build,torque_filter,
                            mujoco_loop,gait_family]

Writes bench/results.json (every row with its repeats' median, min and max, the machine and
the versions) and prints the results as Markdown tables. See bench/README.md.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import time
import traceback
from pathlib import Path

if __package__ in (None, ""):  # `python bench/run.py`
    sys.path.insert(0, str(Path(__file__).resolve().parent.parent))
    __package__ = "bench"

from bench.common import BENCH_DIR, REPO_ROOT, MissingDependency, Row, temporary_dir  # noqa: E402

SECTIONS = (
    "dynamics",
    "speed_map",
    "closed_loop",
    "build",
    "torque_filter",
    "mujoco_loop",
    "gait_family",
)
TIME_LIMIT = 600.0


# --------------------------------------------------------------------------- formatting


def _fmt_seconds(v: float) -> str:
    a = abs(v)
    if a < 1e-6:
        return f"{v * 1e9:.0f} ns"
    if a < 1e-3:
        return f"{v * 1e6:.3g} µs"
    if a < 1.0:
        return f"{v * 1e3:.3g} ms"
    return f"{v:.3g} s"


def fmt_value(v: float | None, unit: str) -> str:
    if v is None:
        return "n/a"
    if unit == "s":
        return _fmt_seconds(v)
    if unit == "s/s":
        return f"{_fmt_seconds(v)}/s"
    if unit == "x":
        return f"{v:.3g}x"
    if unit == "B":
        return f"{v / 1024:.0f} KiB" if v < 1024**2 else f"{v / 1024**2:.2f} MiB"
    return f"{v:.4g} {unit}"


def markdown(rows: list[dict]) -> str:
    out, section = [], None
    for r in rows:
        if r["section"] != section:
            section = r["section"]
            ref = next(
                (x["ratio_to"] for x in rows if x["section"] == section and x["ratio_to"]), None
            )
            out.append("")
            out.append(f"### {section}" + (f" (ratio: to “{ref}”)" if ref else ""))
            out.append("")
            out.append("| benchmark | median | min | max | ratio | notes |")
            out.append("|---|---:|---:|---:|---:|---|")
        ratio = "" if r["ratio"] is None else f"{r['ratio']:.3g}x"
        many = r["repeats"] > 1
        lo = fmt_value(r["min"], r["unit"]) if many else ""
        hi = fmt_value(r["max"], r["unit"]) if many else ""
        note = r["note"].replace("|", "\\|")
        out.append(
            f"| {r['label']} | {fmt_value(r['median'], r['unit'])} | {lo} | {hi} | {ratio} "
            f"| {note} |"
        )
    return "\n".join(out).lstrip("\n")


# --------------------------------------------------------------------------- metadata


def _version(module: str) -> str | None:
    try:
        mod = __import__(module)
    except ImportError:
        return None
    return getattr(mod, "__version__", "?")


def _cpu() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _cmd(cmd: list[str]) -> str | None:
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=REPO_ROOT, timeout=10)
    except (OSError, subprocess.TimeoutExpired):
        return None
    return proc.stdout.strip().splitlines()[0] if proc.returncode == 0 and proc.stdout else None


def metadata(compiler: str | None) -> dict:
    return {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "host": platform.node(),
        "cpu": _cpu(),
        "cpus": os.cpu_count(),
        "loadavg_start": list(os.getloadavg()) if hasattr(os, "getloadavg") else None,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "numpy": _version("numpy"),
        "scipy": _version("scipy"),
        "casadi": _version("casadi"),
        "pinocchio": _version("pinocchio"),
        "compiler": compiler,
        "compiler_version": _cmd([compiler, "--version"]) if compiler else None,
        "git_commit": _cmd(["git", "rev-parse", "HEAD"]),
        "git_dirty": bool(_cmd(["git", "status", "--porcelain", "--", "generated", "codegen"])),
    }


# --------------------------------------------------------------------------- main


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m bench", description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer repeats and shorter runs")
    parser.add_argument("--repeats", type=int, default=None, help="micro-benchmark repeats")
    parser.add_argument("--only", default=",".join(SECTIONS), help="comma-separated sections")
    parser.add_argument("--json", type=Path, default=BENCH_DIR / "results.json")
    args = parser.parse_args(argv)
    sections = [s.strip() for s in args.only.split(",") if s.strip()]
    unknown = [s for s in sections if s not in SECTIONS]
    if unknown:
        parser.error(f"unknown section(s) {unknown}; choose from {', '.join(SECTIONS)}")
    repeats = args.repeats or (3 if args.quick else 7)
    target = 0.05 if args.quick else 0.1

    start = time.perf_counter()
    import importlib

    failed = []
    rows: list[Row] = []
    timings = {}
    with temporary_dir() as tmp:
        try:
            from bench.context import Context

            ctx = Context.create(repeats, target, args.quick, Path(tmp))
        except MissingDependency as exc:
            print(f"bench: {exc}", file=sys.stderr)
            return 2
        meta = metadata(ctx.harness.compiler)
        for name in sections:
            print(f"bench: {name} ...", file=sys.stderr, flush=True)
            t0 = time.perf_counter()
            try:
                module = importlib.import_module(f"bench.{name}")
                rows += module.run(ctx)
            except MissingDependency as exc:
                print(f"bench: {name}: {exc}", file=sys.stderr)
                failed.append(name)
                rows.append(Row(name, f"{name} skipped", "s", None, note=f"n/a: {exc}"))
            except Exception as exc:  # report and keep going: the other sections still count
                traceback.print_exc()
                failed.append(name)
                rows.append(Row(name, f"{name} failed", "s", None, note=f"error: {exc}"))
            timings[name] = time.perf_counter() - t0
            print(f"bench: {name} took {timings[name]:.0f} s", file=sys.stderr, flush=True)
    total = time.perf_counter() - start
    meta["loadavg_end"] = list(os.getloadavg()) if hasattr(os, "getloadavg") else None
    meta["repeats"] = repeats
    meta["quick"] = args.quick
    meta["section_seconds"] = timings
    meta["total_seconds"] = total
    data = {"meta": meta, "rows": [r.as_dict() for r in rows], "failed": failed}
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(data, indent=2, default=float) + "\n")
    print(markdown(data["rows"]))
    print()
    print(
        f"{meta['cpu']}, {meta['cpus']} CPUs, load {meta['loadavg_start']}; Python "
        f"{meta['python']}, CasADi {meta['casadi']}, NumPy {meta['numpy']}, SciPy "
        f"{meta['scipy']}, Pinocchio {meta['pinocchio'] or 'n/a'}; {repeats} repeats"
    )
    print(f"total {total:.0f} s ({', '.join(f'{k} {v:.0f} s' for k, v in timings.items())})")
    print(f"results: {args.json}")
    if total > TIME_LIMIT:
        print(
            f"bench: WARNING: took {total:.0f} s, over the {TIME_LIMIT:.0f} s budget",
            file=sys.stderr,
        )
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
