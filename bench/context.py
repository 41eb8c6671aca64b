"""What every section needs once: the compiled library, CasADi's functions, the C harness."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .common import Harness, MissingDependency, require


@dataclass
class Context:
    repeats: int
    target: float  # seconds per repeat of a micro-benchmark
    quick: bool
    workdir: Path
    library: object = None  # rabbit._library.Library, native backend
    library_path: Path | None = None  # the runtime's cached librabbit.so
    casadi_functions: dict = field(default_factory=dict)  # name -> casadi.Function (codegen)
    harness: Harness | None = None
    cache: dict = field(default_factory=dict)  # results shared between sections

    @classmethod
    def create(cls, repeats: int, target: float, quick: bool, workdir: Path) -> Context:
        require("numpy", "pip install numpy")
        require("scipy", "pip install scipy")
        require("casadi", "pip install casadi==3.8.2")
        try:
            from rabbit import _paths
            from rabbit._library import load_library
            from rabbit._native import build_library, find_compiler
        except ImportError as exc:
            raise MissingDependency(
                f"cannot import the rabbit runtime ({exc}): run `make setup` first"
            ) from exc
        compiler = find_compiler()
        if compiler is None:
            raise MissingDependency(
                "the benchmarks measure the compiled C: install gcc (or set RABBIT_CC)"
            )
        # backend "auto" is what Gait.load and simulate() use: the same cached Library object,
        # so that the profile's call counters see every call of the run
        from rabbit._library import StaleGeneratedCodeError

        try:
            library = load_library("rabbit")
        except StaleGeneratedCodeError as exc:
            raise MissingDependency(f"the generated code is stale: {exc}") from exc
        if library.backend != "native":
            raise MissingDependency(
                f"rabbit loaded the {library.backend!r} backend, not the compiled C"
            )
        path = build_library(library.generated_dir, _paths.cache_dir(), compiler, verbose=False)
        from rabbit_codegen.generate import build_modules

        modules, _ = build_modules("rabbit")
        functions = {e.name: e.function for mod in modules for e in mod.functions}
        return cls(
            repeats=repeats,
            target=target,
            quick=quick,
            workdir=workdir,
            library=library,
            library_path=path,
            casadi_functions=functions,
            harness=Harness(workdir),
        )
