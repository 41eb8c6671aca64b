"""A fuzz of scenario values through `python -m rabbit.simulate` (its main, in process):
random out-of-range, NaN, infinite, huge, negative and wrong-type values in the keys of the
scenario tables. Every case must end with exit status 2 and one line `error: ...` naming the
key (or the file), or with a clean short run (exit 0, or 1 for a fall with its summary):
never a traceback or an internal error. Bounded by a number of cases and seconds.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import random
import sys
import time
from dataclasses import fields

from rabbit.scenario.files import _TABLES
from rabbit.scenario.ranges import RANGES
from rabbit.scenario.tables import SCENARIOS_DIR
from rabbit.simulate import main

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

CASES, SECONDS = 1000, 20.0
"""This many cases, or fewer if the seconds run out first (a busy machine)."""
STEPS = 3
"""The base scenarios' steps: a case that is accepted runs this short."""

ODD = (
    math.nan, math.inf, -math.inf, 1e308, -1e308, 1e-308, -1.0, 0, -0.0, 2**63 - 1, -(2**63),
    10**6 + 1, 0.5, "x", "", True, False, [], [1, 2], [math.nan], [[1, 2]], {"a": 1},
)  # fmt: skip


def _keys() -> list[tuple[str | None, str]]:
    """(table, key) of every key a scenario takes (None: top level) and of the ranges."""
    keys = [(None, k) for k in ("steps", "knobs", "gait", "torque_limit", "name", "model")]
    for table, cls in _TABLES.items():
        keys += [(table, f.name) for f in fields(cls)]
    keys += [tuple(k.split(".")) for k in RANGES if "." in k]
    return sorted(set(keys), key=str)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        if math.isnan(v):
            return "nan"
        if math.isinf(v):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, int):
        return str(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{k} = {_toml_value(x)}" for k, x in v.items()) + "}"
    raise TypeError(v)


def _toml(doc: dict) -> str:
    top = [f"{k} = {_toml_value(v)}" for k, v in doc.items() if not isinstance(v, dict)]
    tables = [
        f"[{k}]\n" + "\n".join(f"{kk} = {_toml_value(vv)}" for kk, vv in v.items())
        for k, v in doc.items()
        if isinstance(v, dict)
    ]
    return "\n".join(top) + "\n\n" + "\n\n".join(tables) + "\n"


def _mutate(base: dict, keys, rng: random.Random) -> tuple[dict, list[str]]:
    """base with 1 to 3 keys set to odd values (deep copy); the keys changed."""
    doc = json.loads(json.dumps(base))
    changed = []
    for _ in range(rng.randint(1, 3)):
        table, key = rng.choice(keys)
        value = rng.choice(ODD)
        if isinstance(value, (int, float)) and not isinstance(value, bool) and rng.random() < 0.3:
            value = value * rng.choice((10.0, -10.0, 1e-3))  # near or beyond a range's edge
        target = doc if table is None else doc.setdefault(table, {})
        target[key] = value
        changed.append(f"{table + '.' if table else ''}{key} = {_toml_value(value)}")
    return doc, changed


def _run(argv) -> tuple[int, str]:
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        rc = main(argv)
    return rc, err.getvalue()


def test_scenario_value_fuzz(tmp_path):
    rng = random.Random(21)
    bases = []
    for name in ("paper-step", "paper-disturbance"):
        doc = tomllib.loads((SCENARIOS_DIR / f"{name}.toml").read_text())
        bases.append({**doc, "steps": STEPS})
    keys = _keys()
    for i, base in enumerate(bases):  # unmutated: clean (and the library built, untimed)
        (tmp_path / f"base{i}.toml").write_text(_toml(base))
        argv = ["--scenario", str(tmp_path / f"base{i}.toml"), "--out", str(tmp_path / f"b{i}")]
        rc, stderr = _run([*argv, "--no-figures", "--quiet"])
        assert rc == 0 and "error" not in stderr, stderr
    counts: dict[int, int] = {}
    failures = []
    start = time.perf_counter()
    cases = 0
    while cases < CASES and time.perf_counter() - start < SECONDS:
        doc, changed = _mutate(bases[cases % 2], keys, rng)
        path, out = tmp_path / f"s{cases}.toml", tmp_path / f"o{cases}"
        path.write_text(_toml(doc))
        rc, stderr = _run(["--scenario", str(path), "--out", str(out), "--no-figures", "--quiet"])
        rc_lines = stderr.strip().splitlines()
        cases += 1
        counts[rc] = counts.get(rc, 0) + 1
        bad = "Traceback" in stderr or "internal error" in stderr or rc not in (0, 1, 2)
        if rc == 2:
            bad |= len(rc_lines) != 1 or not rc_lines[0].startswith("error: ")
        if rc == 1:  # a fall: a complete result that says so
            summary = out / "summary.json"
            bad |= not (summary.is_file() and json.loads(summary.read_text())["fell"])
        if bad:
            failures.append(f"{changed}: exit {rc}: {stderr[-500:]}")
    seconds = time.perf_counter() - start
    print(f"scenario fuzz: {cases} cases in {seconds:.1f} s, exit status counts {counts}")
    assert not failures, failures[:5]
    assert cases >= 50 and counts.get(2, 0) > 0


def test_a_sine_run_that_falls_in_its_first_step_is_a_result(tmp_path):
    """Found by the fuzz: a sine demand whose run fell before its first impact (here a
    torque limit of 1e-308 N m) was an internal error (max() of no step rows); it is a
    complete result of no segments, exit 1."""
    path, out = tmp_path / "s.toml", tmp_path / "o"
    doc = tomllib.loads((SCENARIOS_DIR / "paper-disturbance.toml").read_text())
    path.write_text(_toml({**doc, "steps": STEPS, "plant": {"torque_limit": 1e-308}}))
    rc, stderr = _run(["--scenario", str(path), "--out", str(out), "--no-figures", "--quiet"])
    assert rc == 1 and "internal error" not in stderr, stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["fell"] and summary["steps_completed"] == 0 and summary["segments"] == []
