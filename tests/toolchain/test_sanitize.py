"""The C core, the generated kernels and the examples built with AddressSanitizer and
UndefinedBehaviorSanitizer (`make sanitize-build`, -fno-sanitize-recover=all): paper-step and
paper-disturbance walk clean and equal to steps.csv, every bad run file is exit 2 with one
line, and a time-bounded fuzz of the run-file reader (tests/c_checks.py) ends every case with
0, 1 (a fall) or 2, clean. Skipped where gcc cannot build and run a sanitized program.
"""

from __future__ import annotations

import shutil
import subprocess

import c_checks
import pytest
from conftest import REPO_ROOT, requires_gcc

pytestmark = [
    requires_gcc,
    pytest.mark.skipif(shutil.which("make") is None, reason="make is not installed"),
]

FLAGS = ["-fsanitize=address,undefined", "-fno-sanitize-recover=all"]
FUZZ_CASES, FUZZ_SECONDS = 200, 40.0
"""The fuzz's bound: this many cases, or fewer if these seconds run out first (a busy
machine); about 15 s on 2 idle cores."""
BUILD = REPO_ROOT / "build" / "sanitize"
"""The sanitizer build (as make sanitize): kept, so that a later run rebuilds only what
changed (make)."""


def _sanitizers_work(tmp) -> bool:
    (tmp / "probe.c").write_text("int main(void) { return 0; }\n")
    proc = subprocess.run(
        ["gcc", *FLAGS, "probe.c", "-o", "probe"], cwd=tmp, capture_output=True, text=True
    )
    return proc.returncode == 0 and c_checks.run(tmp / "probe").rc == 0


@pytest.fixture(scope="module")
def sanitized(tmp_path_factory):
    """The sanitizer build (make sanitize-build) and the exported paper runs."""
    root = tmp_path_factory.mktemp("sanitize")
    if not _sanitizers_work(root):
        pytest.skip("gcc cannot build and run a program with -fsanitize=address,undefined")
    proc = subprocess.run(
        ["make", "-s", "sanitize-build", f"SANITIZE_DIR={BUILD}"],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    assert "warning" not in (proc.stdout + proc.stderr).lower()
    return BUILD, c_checks.export(root)


def test_the_checks_see_a_sanitizer_report(tmp_path):
    """The harness itself: an out-of-bounds write and a float-to-int overflow, built with the
    flags of make sanitize, are reported (exit 86, not taken for a fall)."""
    if not _sanitizers_work(tmp_path):
        pytest.skip("gcc cannot build and run a program with -fsanitize=address,undefined")
    (tmp_path / "bug.c").write_text(
        "#include <stdlib.h>\n#include <string.h>\n"
        "int main(int argc, char** argv) {\n"
        "  char* p = malloc(4);\n  double big = 1e300 * argc;\n"
        "  if (argv[1][0] == 'o') memset(p, 0, 5);\n  else p[0] = (char)(int)big;\n"
        "  free(p);\n  return 0;\n}\n"
    )
    flags = ["-fsanitize=address,undefined,float-cast-overflow", "-fno-sanitize-recover=all"]
    subprocess.run(
        ["gcc", *flags, "bug.c", "-o", "bug"], cwd=tmp_path, check=True, capture_output=True
    )
    for arg, report in (("o", "heap-buffer-overflow"), ("c", "runtime error")):
        res = c_checks.run(tmp_path / "bug", arg)
        assert res.rc == c_checks.SANITIZER_EXIT and res.reports(), res.stderr
        assert report in res.stderr


@pytest.mark.parametrize("name", c_checks.SCENARIOS)
def test_paper_runs_are_clean_and_equal_python(sanitized, name):
    bin_dir, runs = sanitized
    res, problems = c_checks.check_scenario(bin_dir, runs[name])
    assert not problems, (problems, res.stderr[-3000:])
    assert len(c_checks.walker_steps(res.stdout)) > 50


def test_bad_run_files_are_one_line_and_exit_2(sanitized, tmp_path):
    bin_dir, runs = sanitized
    files = c_checks.bad_files(runs["paper-step"], tmp_path)
    assert len(files) >= 20
    for name, path in files.items():
        res, problems = c_checks.check_bad(bin_dir, path)
        assert not problems, (name, problems, res.stderr[-2000:])


def test_run_file_fuzz(sanitized, tmp_path):
    """Mutated run files (byte flips, cuts, duplicated, deleted and swapped lines, odd and
    huge or negative values), half of them resealed so that they reach the value checks and
    the core: every case exit 0, 1 or 2 (with one line), clean, within its time limit."""
    bin_dir, runs = sanitized
    stats = c_checks.fuzz(bin_dir, list(runs.values()), tmp_path, FUZZ_CASES, FUZZ_SECONDS, seed=21)
    print(stats.line())
    assert not stats.failures, stats.failures[:5]
    assert stats.cases >= 50, stats.line()  # the time bound left enough cases
    assert stats.by_rc.get(2, 0) > 0 and stats.by_rc.get(0, 0) + stats.by_rc.get(1, 0) > 0
