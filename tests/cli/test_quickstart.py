"""The Python quick start (examples/python/quickstart.py) runs, and rabbit.results.load reads
a run back."""

from __future__ import annotations

import importlib.util
import subprocess
import sys

import numpy as np
import pytest
from conftest import REPO_ROOT, requires_gcc

from rabbit import results

pytestmark = requires_gcc


def test_quickstart_runs_and_writes_the_figures(tmp_path):
    out = tmp_path / "qs"
    proc = subprocess.run(
        [sys.executable, str(REPO_ROOT / "examples" / "python" / "quickstart.py"), str(out)],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "run: 20 steps" in proc.stdout and "fell: False" in proc.stdout
    assert (out / "speed.png").is_file()
    run = results.load(out)
    assert len(run.steps["step"]) == 20
    assert run.trajectory["q"].shape[1] == 5 and np.all(np.diff(run.trajectory["t"]) > 0)
    if importlib.util.find_spec("pandas") is None:
        with pytest.raises(ImportError, match="pip install pandas"):
            results.load(out, pandas=True)
    else:
        steps, traj, summary = results.load(out, pandas=True)
        assert len(steps) == 20 and "q5" in traj.columns and summary["steps_completed"] == 20
