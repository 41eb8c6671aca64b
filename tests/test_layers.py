"""The layers hold: the runtime imports no CasADi (the symbolic layer is a build-time tool)."""

from __future__ import annotations

import subprocess
import sys

import pytest


@pytest.mark.parametrize("module", ["rabbit", "rabbit.simulate", "rabbit.walk"])
def test_runtime_imports_no_casadi(module):
    code = f"import sys, {module}; print('casadi' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False", out.stdout + out.stderr


def test_public_names_are_exported():
    import rabbit

    for name in rabbit.__all__:
        assert getattr(rabbit, name) is not None, name
    assert rabbit.Gait.__name__ == "Gait" and rabbit.GaitFamily.__name__ == "GaitFamily"
