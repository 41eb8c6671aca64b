"""generated/ is what `python -m rabbit_codegen` writes, byte for byte, and it is clean,
standalone C."""

from __future__ import annotations

import difflib
import hashlib
import json
import subprocess
import sys
import textwrap

import numpy as np
import pytest
from conftest import GENERATED_DIR, REPO_ROOT, requires_gcc

STRICT_FLAGS = ["-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror"]


def _diff(name: str, committed: bytes, fresh: bytes, limit: int = 60) -> str:
    lines = list(
        difflib.unified_diff(
            committed.decode("utf-8", "replace").splitlines(),
            fresh.decode("utf-8", "replace").splitlines(),
            f"generated/{name}",
            f"python -m rabbit_codegen: {name}",
            lineterm="",
        )
    )
    more = f"\n... ({len(lines) - limit} more diff lines)" if len(lines) > limit else ""
    return "\n".join(lines[:limit]) + more


def test_python_m_codegen_reproduces_generated_byte_for_byte(tmp_path):
    out = tmp_path / "generated"
    proc = subprocess.run(
        [sys.executable, "-m", "rabbit_codegen", "--out", str(out)],
        cwd=REPO_ROOT,
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stdout + proc.stderr
    committed = {p.name for p in GENERATED_DIR.iterdir() if p.is_file()}
    fresh = {p.name for p in out.iterdir() if p.is_file()}
    problems = []
    if committed != fresh:
        problems.append(
            f"file lists differ: only in generated/: {sorted(committed - fresh)}; "
            f"only in the fresh output: {sorted(fresh - committed)}"
        )
    for name in sorted(committed & fresh):
        a, b = (GENERATED_DIR / name).read_bytes(), (out / name).read_bytes()
        if a != b:
            problems.append(_diff(name, a, b))
    if problems:
        pytest.fail(
            "generated/ is not what the codegen writes now; run `make generate` "
            "(python -m rabbit_codegen) and commit the result.\n" + "\n\n".join(problems),
            pytrace=False,
        )


def test_manifest_hashes_and_lists_the_generated_files():
    manifest = json.loads((GENERATED_DIR / "manifest.json").read_text())
    on_disk = {p.name for p in GENERATED_DIR.iterdir() if p.is_file()} - {"manifest.json"}
    assert set(manifest["files"]) == on_disk
    for name, digest in manifest["files"].items():
        assert hashlib.sha256((GENERATED_DIR / name).read_bytes()).hexdigest() == digest, name
    assert manifest["model"]["file"] == "rabbit/models/rabbit.toml"  # no machine paths
    for entry in manifest["functions"].values():
        assert (GENERATED_DIR / entry["file"]).is_file()


def test_generated_c_has_no_casadi_headers():
    for path in sorted(GENERATED_DIR.glob("*.[ch]")):
        includes = [l for l in path.read_text().splitlines() if l.lstrip().startswith("#include")]
        for line in includes:
            assert "casadi" not in line.lower(), f"{path.name}: {line}"


@requires_gcc
@pytest.mark.parametrize("source", sorted(p.name for p in GENERATED_DIR.glob("*.c")))
def test_generated_c_compiles_without_warnings(source, tmp_path):
    cmd = ["gcc", *STRICT_FLAGS, "-c", str(GENERATED_DIR / source), "-o", "out.o"]
    proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0 and not proc.stderr.strip(), (
        f"{' '.join(cmd)}\n{proc.stdout}{proc.stderr}"
    )


@requires_gcc
def test_generated_headers_compile_without_warnings(tmp_path):
    headers = sorted(p.name for p in GENERATED_DIR.glob("*.h"))
    main = tmp_path / "headers.c"
    main.write_text(
        "".join(f'#include "{h}"\n' for h in headers) + "int main(void) { return 0; }\n"
    )
    cmd = ["gcc", *STRICT_FLAGS, "-I", str(GENERATED_DIR), "-c", str(main), "-o", "headers.o"]
    proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0 and not proc.stderr.strip(), proc.stdout + proc.stderr


STANDALONE = textwrap.dedent(
    """\
    #include <stdio.h>
    #include "rabbit_model.h"

    int main(void) {
      const double q[5] = {1.8, 1.95, 1.62, 1.25, 1.05};
      const double dq[5] = {0.7, -0.3, 0.2, 1.1, -0.6};
      double D[25], qp[5], dqp[5], impulse[2], liftoff[2];
      const double* arg[RABBIT_IMPACT_MAP_SZ_ARG + RABBIT_MASS_MATRIX_SZ_ARG];
      double* res[RABBIT_IMPACT_MAP_SZ_RES + RABBIT_MASS_MATRIX_SZ_RES];
      long long int iw[RABBIT_IMPACT_MAP_SZ_IW + RABBIT_MASS_MATRIX_SZ_IW + 1];
      double w[RABBIT_IMPACT_MAP_SZ_W + RABBIT_MASS_MATRIX_SZ_W + 1];
      int i;
      arg[0] = q;
      res[0] = D;
      if (rabbit_mass_matrix(arg, res, iw, w, 0) != 0) return 1;
      for (i = 0; i < 25; ++i) printf("%.17g\\n", D[i]);
      arg[1] = dq;
      res[0] = qp; res[1] = dqp; res[2] = impulse; res[3] = liftoff;
      if (rabbit_impact_map(arg, res, iw, w, 0) != 0) return 1;
      for (i = 0; i < 5; ++i) printf("%.17g\\n", dqp[i]);
      for (i = 0; i < 2; ++i) printf("%.17g\\n", impulse[i]);
      return 0;
    }
    """
)


@requires_gcc
def test_generated_c_works_without_python(tmp_path, model):
    """Another program includes the header, links the C and gets the runtime's numbers."""
    (tmp_path / "main.c").write_text(STANDALONE)
    exe = tmp_path / "standalone"
    cmd = [
        "gcc",
        *STRICT_FLAGS,
        "-O2",
        "-I",
        str(GENERATED_DIR),
        "main.c",
        str(GENERATED_DIR / "rabbit_model.c"),
        "-o",
        str(exe),
        "-lm",
    ]
    proc = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    run = subprocess.run([str(exe)], capture_output=True, text=True, check=True)
    values = np.array([float(x) for x in run.stdout.split()])
    q = np.array([1.8, 1.95, 1.62, 1.25, 1.05])
    dq = np.array([0.7, -0.3, 0.2, 1.1, -0.6])
    impact = model.impact_map(q, dq)
    expected = np.concatenate(
        [model.mass_matrix(q).ravel(order="F"), impact.dq_plus, impact.impulse]
    )
    np.testing.assert_allclose(values, expected, rtol=1e-14, atol=1e-14)


def test_every_generator_module_is_hashed():
    """A codegen module used by generation but missing from GENERATOR_MODULES would let
    generated/ go stale silently: the manifest hash must cover every imported module."""
    code = (
        "import sys, rabbit_codegen.generate as g; g.build_modules('rabbit'); "
        "print(' '.join(sorted(m.split('.', 1)[1] for m in sys.modules "
        "if m.startswith('rabbit_codegen.'))))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=REPO_ROOT
    ).stdout.split()
    from rabbit_codegen.sources import GENERATOR_MODULES

    missing = sorted(set(out) - set(GENERATOR_MODULES))
    assert not missing, f"add {missing} to codegen/sources.py GENERATOR_MODULES"
