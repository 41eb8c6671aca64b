"""Top level of code generation: model file -> every generated module -> files on disk."""

from __future__ import annotations

from pathlib import Path

from .controller import build_control_module
from .gait_functions import build_gait_module
from .model_functions import build_model_module
from .params import load_model
from .plant_functions import build_plant_module
from .write import REPO_ROOT, GeneratedFiles, render, write

DEFAULT_OUT = REPO_ROOT / "generated"


def build_modules(model: str | Path):
    p = load_model(model)
    modules = [build_model_module(p), build_gait_module(p), build_control_module(p)]
    return [*modules, build_plant_module(p)], p


def generate(model: str | Path = "rabbit", out_dir: Path = DEFAULT_OUT) -> GeneratedFiles:
    """Generate all C for `model` into `out_dir`; byte-identical for identical inputs."""
    modules, p = build_modules(model)
    return write(render(modules, p), Path(out_dir))
