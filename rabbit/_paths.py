"""Where the runtime finds the generated code and the closed-loop core, and keeps its build
cache (overridable by env)."""

from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent


def generated_dir() -> Path:
    """RABBIT_GENERATED_DIR, else the repository's generated/, else (an installed wheel) the
    copy of generated/ shipped as the data package `rabbit_generated`."""
    if "RABBIT_GENERATED_DIR" in os.environ:
        return Path(os.environ["RABBIT_GENERATED_DIR"])
    repo = REPO_ROOT / "generated"
    if (repo / "manifest.json").is_file():
        return repo
    import importlib.util

    spec = importlib.util.find_spec("rabbit_generated")
    if spec is not None and spec.submodule_search_locations:
        return Path(next(iter(spec.submodule_search_locations)))
    return repo


def core_dir() -> Path:
    """RABBIT_CORE_DIR, else the repository's core/ (the hand-written closed-loop core, a
    source of its own beside the generated kernels), else (an installed wheel) its copy
    shipped as the data package `rabbit_core`."""
    if "RABBIT_CORE_DIR" in os.environ:
        return Path(os.environ["RABBIT_CORE_DIR"])
    repo = REPO_ROOT / "core"
    if (repo / "rabbit_walk.h").is_file():
        return repo
    import importlib.util

    spec = importlib.util.find_spec("rabbit_core")
    if spec is not None and spec.submodule_search_locations:
        return Path(next(iter(spec.submodule_search_locations)))
    return repo


def cache_dir() -> Path:
    """RABBIT_CACHE_DIR, else ~/.cache/rabbit (XDG_CACHE_HOME respected)."""
    if "RABBIT_CACHE_DIR" in os.environ:
        return Path(os.environ["RABBIT_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "rabbit"
