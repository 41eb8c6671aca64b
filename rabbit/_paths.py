"""Where the runtime finds generated code and keeps its build cache (overridable by env)."""

from __future__ import annotations

import os
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parent.parent


def generated_dir() -> Path:
    """RABBIT_GENERATED_DIR, else the repository's generated/."""
    return Path(os.environ.get("RABBIT_GENERATED_DIR", REPO_ROOT / "generated"))


def cache_dir() -> Path:
    """RABBIT_CACHE_DIR, else ~/.cache/rabbit (XDG_CACHE_HOME respected)."""
    if "RABBIT_CACHE_DIR" in os.environ:
        return Path(os.environ["RABBIT_CACHE_DIR"])
    base = os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache"
    return Path(base) / "rabbit"
