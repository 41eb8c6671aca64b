"""Where the runtime finds the generated code and the closed-loop core, and keeps its build
cache (overridable by env)."""

from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent


def _source_dir(variable: str, folder: str, marker: str, package: str) -> Path:
    """$variable, else the repository's folder (when it holds `marker`), else the folder of the
    data package an installed wheel ships it as, else the repository's folder."""
    if variable in os.environ:
        return Path(os.environ[variable])
    repo = REPO_ROOT / folder
    if (repo / marker).is_file():
        return repo
    import importlib.util

    spec = importlib.util.find_spec(package)
    if spec is not None and spec.submodule_search_locations:
        return Path(next(iter(spec.submodule_search_locations)))
    return repo


def generated_dir() -> Path:
    """RABBIT_GENERATED_DIR, else the repository's generated/, else (an installed wheel) the
    copy of generated/ shipped as the data package `rabbit_generated`."""
    return _source_dir("RABBIT_GENERATED_DIR", "generated", "manifest.json", "rabbit_generated")


def core_dir() -> Path:
    """RABBIT_CORE_DIR, else the repository's core/ (the hand-written closed-loop core, a
    source of its own beside the generated kernels), else (an installed wheel) its copy
    shipped as the data package `rabbit_core`."""
    return _source_dir("RABBIT_CORE_DIR", "core", "rabbit_walk.h", "rabbit_core")


def cache_dir() -> Path:
    """RABBIT_CACHE_DIR, else ~/.cache/rabbit (XDG_CACHE_HOME respected)."""
    if "RABBIT_CACHE_DIR" in os.environ:
        return Path(os.environ["RABBIT_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "rabbit"
