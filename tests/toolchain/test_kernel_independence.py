"""Codegen and runs do not depend on the BLAS kernel OpenBLAS picks for the processor.

OpenBLAS chooses its kernels by CPU (or by OPENBLAS_CORETYPE), and LAPACK results differ in
their last bits between kernels. rabbit_codegen.quadrature and chain_constants compute every
emitted constant in exact or 40-digit arithmetic rounded once, and the runtime solves the
family spline without LAPACK (rabbit.gait.spline), so codegen writes the same bytes and a
scenario the same steps.csv under every kernel. Each check runs in a subprocess with
OPENBLAS_CORETYPE set, because OpenBLAS reads it once, at load.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import GENERATED_DIR, REPO_ROOT
from scipy.interpolate import CubicSpline

from rabbit.gait.spline import natural_cubic_spline


def _cpu_flags() -> set[str]:
    """The processor's feature flags (Linux /proc/cpuinfo; empty elsewhere)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        return set()
    for line in text.splitlines():
        if line.startswith("flags"):
            return set(line.split(":", 1)[1].split())
    return set()


def _kernels(flags: set[str]) -> tuple[str, ...]:
    """The oldest x86-64 kernel (SSE3) and the widest one this processor can run: a kernel
    it cannot run dies with SIGILL (SkylakeX's AVX-512 on an AMD EPYC without it)."""
    if "avx512f" in flags:
        return ("Prescott", "SkylakeX")
    if "avx2" in flags:
        return ("Prescott", "Haswell")
    return ("Prescott",)


KERNELS = _kernels(_cpu_flags())
"""OpenBLAS kernels to force, as different from each other as this processor allows."""


def _env(kernel: str | None) -> dict:
    env = {k: v for k, v in os.environ.items() if not k.startswith("OPENBLAS_")}
    if kernel is not None:
        env["OPENBLAS_CORETYPE"] = kernel
    return env


@pytest.mark.parametrize("kernel", KERNELS)
def test_codegen_writes_generated_byte_for_byte_under_another_kernel(kernel, tmp_path):
    out = tmp_path / "generated"
    proc = subprocess.run(
        [sys.executable, "-m", "rabbit_codegen", "--out", str(out)],
        cwd=REPO_ROOT,
        env=_env(kernel),
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    differ = [
        p.name
        for p in sorted(GENERATED_DIR.iterdir())
        if p.is_file() and p.read_bytes() != (out / p.name).read_bytes()
    ]
    assert not differ, f"OPENBLAS_CORETYPE={kernel}: {differ} differ from generated/"


def _paper_step(tmp_path, kernel: str | None):
    out = tmp_path / f"run-{kernel}"
    run_file = tmp_path / f"run-{kernel}.run"
    cmd = [sys.executable, "-m", "rabbit.simulate", "--scenario", "paper-step", "--steps", "16"]
    cmd += ["--out", str(out), "--no-figures", "--no-animation", "--quiet"]
    cmd += ["--export-c", str(run_file)]
    proc = subprocess.run(cmd, env=_env(kernel), capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return (out / "steps.csv").read_bytes(), run_file.read_bytes()


def test_paper_step_is_the_same_under_two_kernels(tmp_path):
    """The configuration handed to the C core (the exported run file: family spline, reachable
    range, gains) and the steps it walks are identical, byte for byte."""
    steps_a, config_a = _paper_step(tmp_path, KERNELS[0])
    steps_b, config_b = _paper_step(tmp_path, KERNELS[1] if len(KERNELS) > 1 else None)
    assert config_a == config_b
    assert steps_a == steps_b


def test_natural_spline_matches_scipy():
    """The LAPACK-free spline is scipy's natural CubicSpline to rounding (2 to 20 knots)."""
    rng = np.random.default_rng(3)
    for n in (2, 3, 4, 9, 20):
        x = np.sort(rng.uniform(0.0, 3.0, n)) + np.arange(n) * 1e-3
        y = rng.normal(size=(n, 6))
        ours, ref = natural_cubic_spline(x, y), CubicSpline(x, y, axis=0, bc_type="natural")
        t = np.linspace(x[0] - 0.1, x[-1] + 0.1, 101)
        for nu in (0, 1, 2):
            scale = max(1.0, float(np.abs(ref(t, nu)).max()))
            assert np.abs(ours(t, nu) - ref(t, nu)).max() <= 1e-12 * scale, (n, nu)
    with pytest.raises(ValueError, match="increase strictly"):
        natural_cubic_spline([0.0, 1.0, 1.0], np.zeros((3, 2)))
