"""Section 4: code generation time, compile time of the generated C, sizes."""

from __future__ import annotations

import filecmp
import subprocess
import sys
import time
from pathlib import Path

from .common import GENERATED, REPO_ROOT, Row, stats_row

SECTION = "build"


def _run(cmd: list[str], cwd: Path | None = None) -> float:
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, cwd=cwd, capture_output=True, text=True)
    dt = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed (exit {proc.returncode}):\n{proc.stderr}")
    return dt


def run(ctx) -> list[Row]:
    from rabbit._native import CFLAGS, sources

    repeats = 1 if ctx.quick else 3
    rows: list[Row] = []

    # ------------------------------------------------------------------ generation
    gen_times, identical = [], True
    out = ctx.workdir / "codegen"
    for r in range(repeats):
        target = out / str(r)
        gen_times.append(
            _run([sys.executable, "-m", "rabbit_codegen", "--out", str(target)], cwd=REPO_ROOT)
        )
        for f in GENERATED.iterdir():
            if f.is_file() and not filecmp.cmp(f, target / f.name, shallow=False):
                identical = False
    rows.append(
        stats_row(
            SECTION,
            "generation: python -m rabbit_codegen --out TMPDIR (all modules)",
            gen_times,
            note="output byte-identical to generated/"
            if identical
            else "output DIFFERS from generated/ (run make generate)",
        )
    )

    # ------------------------------------------------------------------ compilation
    cc = ctx.harness.compiler
    compile_flags = [f for f in CFLAGS if f != "-shared" and not f.startswith("-Wl,")]
    link_flags = ["-shared"] + [f for f in CFLAGS if f.startswith("-Wl,")]
    srcs = sources(GENERATED)
    obj_dir = ctx.workdir / "obj"
    obj_dir.mkdir(exist_ok=True)
    per_file = {s.name: [] for s in srcs}
    link, totals = [], []
    for _ in range(repeats):
        total = 0.0
        for s in srcs:
            dt = _run([cc, *compile_flags, "-c", str(s), "-o", str(obj_dir / f"{s.stem}.o")])
            per_file[s.name].append(dt)
            total += dt
        so = obj_dir / "librabbit.so"
        objs = [str(obj_dir / f"{s.stem}.o") for s in srcs]
        dt = _run([cc, *link_flags, "-o", str(so), *objs, "-lm"])
        link.append(dt)
        totals.append(total + dt)
    flags = " ".join(compile_flags)
    for s in srcs:
        rows.append(
            stats_row(
                SECTION,
                f"compile {s.name} ({flags})",
                per_file[s.name],
                note=f"{s.stat().st_size / 1024:.0f} KiB of C, "
                f"{(obj_dir / f'{s.stem}.o').stat().st_size / 1024:.0f} KiB object",
            )
        )
    rows.append(stats_row(SECTION, "link librabbit.so (-shared -Wl,-Bsymbolic)", link))
    rows.append(
        stats_row(
            SECTION,
            "compile all generated C + link, one file after the other",
            totals,
            note="what the runtime does once per content hash (one gcc call, serial)",
        )
    )

    # ------------------------------------------------------------------ sizes
    files = sorted(f for f in GENERATED.iterdir() if f.is_file())
    size_c = sum(f.stat().st_size for f in files if f.suffix == ".c")
    size_all = sum(f.stat().st_size for f in files)
    lines = sum(f.read_bytes().count(b"\n") for f in files if f.suffix == ".c")
    for f in files:
        rows.append(Row(SECTION, f"size of generated/{f.name}", "B", f.stat().st_size, repeats=1))
    rows.append(
        Row(
            SECTION,
            "size of generated/ in total",
            "B",
            size_all,
            repeats=1,
            note=f"{size_c / 1024:.0f} KiB of C in {lines} lines",
        )
    )
    rows.append(
        Row(
            SECTION,
            "size of the compiled librabbit.so",
            "B",
            (obj_dir / "librabbit.so").stat().st_size,
            repeats=1,
        )
    )
    return rows
