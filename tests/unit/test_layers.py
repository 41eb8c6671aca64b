"""The layers hold: the runtime imports no CasADi (the symbolic layer is a build-time tool)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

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


ROOT = Path(__file__).resolve().parents[2]
MAX_LINES = 400


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _import_graph(package: str) -> dict[str, set[str]]:
    """Module -> the modules of `package` it imports at module level or inside functions
    (relative imports resolved; `from P import x` counts as P.x when x is a module)."""
    files = {_module_name(p): p for p in (ROOT / package).rglob("*.py")}
    graph: dict[str, set[str]] = {}
    for name, path in files.items():
        is_pkg = path.name == "__init__.py"
        here = name if is_pkg else name.rpartition(".")[0]
        deps: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    anchor = here.split(".")[: len(here.split(".")) - (node.level - 1)]
                    base = ".".join(anchor + ([base] if base else []))
                targets = [
                    f"{base}.{a.name}" if f"{base}.{a.name}" in files else base for a in node.names
                ]
            else:
                continue
            deps.update(t for t in targets if t in files and t != name)
        graph[name] = deps
    return graph


def _cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    out: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in graph:
        if v not in index:
            visit(v)
    return out


def test_the_graph_sees_a_cycle():
    assert _cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]


@pytest.mark.parametrize("package", ["rabbit", "codegen"])
def test_no_import_cycle(package):
    """No two modules import each other, directly or through others (a package's
    __init__ re-exporting its own modules is not a cycle unless one imports it back)."""
    assert _cycles(_import_graph(package)) == []


def test_runtime_modules_are_small():
    sizes = {
        str(p.relative_to(ROOT)): len(p.read_text(encoding="utf-8").splitlines())
        for p in (ROOT / "rabbit").rglob("*.py")
    }
    assert {p: n for p, n in sizes.items() if n > MAX_LINES} == {}


def test_the_symbolic_layer_is_imported_as_rabbit_codegen(tmp_path):
    """The folder codegen/ installs as rabbit_codegen (the name `codegen` is taken on PyPI):
    nothing imports it under its folder name, which works only from the repository root."""
    code = (
        "import sys, rabbit, rabbit.simulate, rabbit.gait.optimize, rabbit_codegen.generate; "
        "print(sorted(m for m in sys.modules if m.split('.')[0] == 'codegen'))"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=tmp_path
    )
    assert out.stdout.strip() == "[]", out.stdout + out.stderr
