"""Checks of the C core and the examples built with sanitizers (`make sanitize`; used by
tests/toolchain/test_sanitize.py): paper-step and paper-disturbance walked by examples/walker
against steps.csv of the same Python run, two_walkers on both, the bad run files, and a fuzz of the
run-file reader.

    python tests/c_checks.py BIN_DIR [--fuzz-cases N] [--fuzz-seconds S] [--seed K]

BIN_DIR holds the programs of examples/ (walker, two_walkers). Every program runs with
ASAN_OPTIONS/UBSAN_OPTIONS exit code 86, so a sanitizer report is never taken for a fall
(exit 1); any report on stderr fails the check. Exit status 0: all clean.
"""

from __future__ import annotations

import argparse
import csv
import os
import random
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO_ROOT))

from rabbit import walk_config  # noqa: E402

SANITIZER_EXIT = 86
ENV = {
    **os.environ,
    "ASAN_OPTIONS": f"exitcode={SANITIZER_EXIT}:abort_on_error=0:detect_leaks=1",
    "UBSAN_OPTIONS": f"exitcode={SANITIZER_EXIT}:print_stacktrace=1:halt_on_error=1",
}
REPORTS = ("runtime error:", "AddressSanitizer", "LeakSanitizer", "UndefinedBehaviorSanitizer")
SCENARIOS = ("paper-step", "paper-disturbance")
COLUMNS = "step t_impact v_actual v_desired v_recommended pace torso step_length_c saturated"
CASE_TIMEOUT = 20.0
"""[s] A fuzz case (a run of at most FUZZ_STEPS steps) that takes longer is a hang."""
FUZZ_STEPS = 2


@dataclass
class Result:
    rc: int
    stdout: str
    stderr: str
    seconds: float

    def reports(self) -> list[str]:
        """The sanitizer reports on stderr (none: clean)."""
        return [line for line in self.stderr.splitlines() if any(r in line for r in REPORTS)]


def run(program: Path, *args, stdin: str | None = None, timeout: float = 300.0) -> Result:
    start = time.perf_counter()
    try:
        proc = subprocess.run(
            [str(program), *map(str, args)],
            capture_output=True,
            text=True,
            errors="replace",
            input=stdin,
            env=ENV,
            timeout=timeout,
        )
    except subprocess.TimeoutExpired:
        return Result(-9, "", f"timed out after {timeout:g} s", time.perf_counter() - start)
    return Result(proc.returncode, proc.stdout, proc.stderr, time.perf_counter() - start)


# --- the valid runs ----------------------------------------------------------------------


def export(folder: Path) -> dict[str, Path]:
    """paper-step and paper-disturbance through rabbit.simulate (steps.csv in folder/NAME/)
    and their exported run files folder/NAME.run."""
    from rabbit.simulate import simulate

    for name in SCENARIOS:
        simulate(
            name,
            out=folder / name,
            progress=False,
            figures=False,
            export_c=folder / f"{name}.run",
        )
    return {name: folder / f"{name}.run" for name in SCENARIOS}


def walker_steps(stdout: str) -> list[list[str]]:
    return [line.split() for line in stdout.splitlines() if not line.startswith("#")]


def python_steps(steps_csv: Path) -> list[list[float]]:
    with steps_csv.open() as fh:
        return [[float(r[k]) for k in COLUMNS.split()] for r in csv.DictReader(fh)]


def check_scenario(bin_dir: Path, run_file: Path) -> tuple[Result, list[str]]:
    """The walker on a valid run: exit 0, clean, every step equal to steps.csv."""
    res = run(bin_dir / "walker", run_file)
    problems = [f"exit {res.rc}"] if res.rc != 0 else []
    problems += res.reports()
    c = [[float(v) for v in row] for row in walker_steps(res.stdout)]
    py = python_steps(run_file.with_suffix("") / "steps.csv")
    if c != py:
        problems.append(f"{len(c)} steps differ from steps.csv ({len(py)} steps)")
    return res, problems


# --- the bad run files -------------------------------------------------------------------


def _unsealed(text: str) -> list[str]:
    lines = text.splitlines(keepends=True)
    assert lines[-1].startswith("end "), "not a sealed run file"
    return lines[:-1]


def _set(lines: list[str], name: str, value: str) -> list[str]:
    """lines with the values of field `name` replaced by one value."""
    out = [f"{name} {value}\n" if ln.split()[:1] == [name] else ln for ln in lines]
    assert out != lines, name
    return out


def bad_files(valid: Path, folder: Path) -> dict[str, Path]:
    """Bad run files made from a valid one: damaged (cut, edited, lines deleted, duplicated,
    appended; not resealed) and sealed ones with bad values (so that the reader's value
    checks, not its seal, refuse them), a directory and an empty file."""
    folder.mkdir(parents=True, exist_ok=True)
    text = valid.read_text()
    body = _unsealed(text)
    sealed = lambda lines: walk_config.seal("".join(lines))  # noqa: E731
    files = {
        "cut-after-40-lines": "".join(text.splitlines(keepends=True)[:40]),
        "cut-mid-line": text[: len(text) // 2],
        "no-end-line (before sealing)": "".join(body),
        "edited-value": text.replace("\ndt 0.001\n", "\ndt 0.002\n"),
        "deleted-line": "".join(body[:30] + body[31:]) + text.splitlines(keepends=True)[-1],
        "duplicated-line": "".join(body[:30] + body[29:]) + text.splitlines(keepends=True)[-1],
        "appended-line": text + "dt 0.5\n",
        "bad-end-line": "".join(body) + "end x y\n",
        "empty": "",
        "steps 1e300": sealed(_set(body, "steps", "1e300")),
        "steps nan": sealed(_set(body, "steps", "nan")),
        "steps -5": sealed(_set(body, "steps", "-5")),
        "steps 2.5": sealed(_set(body, "steps", "2.5")),
        "int field 1e300": sealed(_set(body, "record", "1e300")),
        "int field nan": sealed(_set(body, "substeps", "nan")),
        "dt nan": sealed(_set(body, "dt", "nan")),
        "dt -1": sealed(_set(body, "dt", "-1")),
        "unknown field": sealed(body + ["no_such_field 1\n"]),
        "too many values": sealed(_set(body, "dt", "0.001 0.002")),
        "field name too long": sealed(body + ["x" * 100 + " 1\n"]),
    }
    paths = {}
    for i, (name, content) in enumerate(files.items()):
        paths[name] = folder / f"{i:02d}.run"
        paths[name].write_text(content)
    paths["a directory"] = folder / "directory.run"
    paths["a directory"].mkdir(exist_ok=True)
    paths["no such file"] = folder / "missing.run"
    return paths


def check_bad(bin_dir: Path, path: Path) -> tuple[Result, list[str]]:
    """A bad file: exit 2 with one line on stderr, no step walked, clean."""
    res = run(bin_dir / "walker", path, timeout=60)
    problems = res.reports()
    if res.rc != 2:
        problems.append(f"exit {res.rc}, not 2")
    if len(res.stderr.splitlines()) != 1:
        problems.append(f"{len(res.stderr.splitlines())} lines on stderr, not 1")
    if walker_steps(res.stdout):
        problems.append("walked steps")
    return res, problems


# --- the fuzz ----------------------------------------------------------------------------

ODD_VALUES = (
    "nan", "-nan", "inf", "-inf", "1e300", "-1e300", "1e309", "-1", "-1e-300", "0", "-0",
    "2147483648", "-2147483649", "9.3e18", "1e10", "0x1p3", "1e", "abc", "", "1" * 400,
)  # fmt: skip


def mutate(lines: list[str], rng: random.Random) -> tuple[str, str]:
    """One random mutation of a run file's lines (its end line dropped): (kind, text)."""
    kind = rng.choice(("flip", "truncate", "duplicate", "delete", "swap", "value", "scale"))
    lines = list(lines)
    i = rng.randrange(len(lines))
    if kind in ("flip", "truncate"):
        data = bytearray("".join(lines).encode())
        k = rng.randrange(len(data))
        if kind == "flip":
            data[k] ^= 1 << rng.randrange(8)
            return kind, data.decode("utf-8", "replace")
        return kind, data[:k].decode("utf-8", "replace")
    if kind == "duplicate":
        lines.insert(i, lines[i])
    elif kind == "delete":
        del lines[i]
    elif kind == "swap":
        j = rng.randrange(len(lines))
        lines[i], lines[j] = lines[j], lines[i]
    else:
        fields = [k for k, ln in enumerate(lines) if len(ln.split()) > 1 and ln[0] != "#"]
        fields = [k for k in fields if not lines[k].startswith("steps ")]
        i = rng.choice(fields)
        name, *values = lines[i].split()
        j = rng.randrange(len(values))
        if kind == "value":
            values[j] = rng.choice(ODD_VALUES)
        else:
            # huge or negative; not tiny: the core takes any dt > 0, and dt = 1e-300 walks
            # for ever (rabbit_walk_config.c has no range for dt; rabbit.simulate does)
            scale = rng.choice((-1.0, 1.0)) * 10.0 ** rng.randint(0, 300)
            values[j] = repr(float(values[j]) * scale)
        lines[i] = " ".join([name, *values]) + "\n"
    return kind, "".join(lines)


@dataclass
class FuzzStats:
    cases: int = 0
    seconds: float = 0.0
    by_rc: dict[int, int] = field(default_factory=dict)
    by_kind: dict[str, int] = field(default_factory=dict)
    failures: list[str] = field(default_factory=list)

    def line(self) -> str:
        rcs = ", ".join(f"exit {rc}: {n}" for rc, n in sorted(self.by_rc.items()))
        kinds = ", ".join(f"{k} {n}" for k, n in sorted(self.by_kind.items()))
        return (
            f"fuzz: {self.cases} cases in {self.seconds:.1f} s ({rcs}; {kinds}); "
            f"{len(self.failures)} failures"
        )


def fuzz(
    bin_dir: Path, valid: list[Path], folder: Path, cases: int, seconds: float, seed: int = 0
) -> FuzzStats:
    """Up to `cases` mutated run files (at most `seconds`) through the walker: half of them
    resealed (so they reach the value checks and the core), half not (the seal must refuse
    them: exit 2). Every case must end with 0, 1 (a fall) or 2 (with one line on stderr),
    clean, within CASE_TIMEOUT."""
    rng = random.Random(seed)
    folder.mkdir(parents=True, exist_ok=True)
    bases = [_set(_unsealed(p.read_text()), "steps", str(FUZZ_STEPS)) for p in valid]
    stats = FuzzStats()
    start = time.perf_counter()
    while stats.cases < cases and time.perf_counter() - start < seconds:
        base = bases[stats.cases % len(bases)]
        kind, text = mutate(base, rng)
        resealed = rng.random() < 0.5
        if text == "".join(base):
            continue  # a mutation that changed nothing (e.g. a swap of a line with itself)
        path = folder / f"case-{stats.cases:05d}.run"
        path.write_text(walk_config.seal(text) if resealed else text)
        res = run(bin_dir / "walker", path, timeout=CASE_TIMEOUT)
        stats.cases += 1
        label = f"{kind}{' resealed' if resealed else ''}"
        stats.by_kind[label] = stats.by_kind.get(label, 0) + 1
        stats.by_rc[res.rc] = stats.by_rc.get(res.rc, 0) + 1
        bad = res.reports()
        if res.rc not in (0, 1, 2) or (not resealed and res.rc != 2):
            bad.append(f"exit {res.rc}")
        if res.rc == 2 and len(res.stderr.splitlines()) != 1:
            bad.append(f"{len(res.stderr.splitlines())} lines on stderr")
        if bad:
            keep = folder / f"failed-{stats.cases:05d}.run"
            path.rename(keep)
            stats.failures.append(f"{keep} ({label}): {'; '.join(bad[:3])}")
        else:
            path.unlink()
    stats.seconds = time.perf_counter() - start
    return stats


# --- all of it ---------------------------------------------------------------------------


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("bin_dir", type=Path)
    parser.add_argument("--fuzz-cases", type=int, default=400)
    parser.add_argument("--fuzz-seconds", type=float, default=30.0)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    work = args.bin_dir / "checks"
    work.mkdir(parents=True, exist_ok=True)
    failed = 0
    runs = export(work)
    for name, path in runs.items():
        res, problems = check_scenario(args.bin_dir, path)
        n = len(walker_steps(res.stdout))
        print(f"{name}: exit {res.rc}, {n} steps in {res.seconds:.1f} s, ", end="")
        print("identical to steps.csv, clean" if not problems else "; ".join(problems))
        failed += bool(problems)
    res = run(args.bin_dir / "two_walkers", *runs.values())
    ok = res.rc == 0 and not res.reports() and res.stdout.rstrip().endswith("identical")
    print(f"two_walkers: exit {res.rc}, {'identical, clean' if ok else res.stderr[-400:]}")
    failed += not ok
    for name, path in bad_files(runs["paper-step"], work / "bad").items():
        res, problems = check_bad(args.bin_dir, path)
        message = res.stderr.strip().splitlines()[0] if res.stderr.strip() else ""
        print(f"bad file '{name}': exit {res.rc}, {'clean' if not problems else problems}")
        print(f"    {message}")
        failed += bool(problems)
    stats = fuzz(
        args.bin_dir, list(runs.values()), work / "fuzz", args.fuzz_cases, args.fuzz_seconds,
        args.seed,
    )  # fmt: skip
    print(stats.line())
    for f in stats.failures[:10]:
        print(f"    {f}")
    failed += bool(stats.failures)
    print("sanitizers: clean" if not failed else f"sanitizers: {failed} checks FAILED")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
