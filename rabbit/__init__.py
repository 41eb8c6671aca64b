"""rabbit: compiled hybrid dynamics and hierarchical speed control of the biped RABBIT."""

from rabbit_codegen.model_files import load_model_file as load_model_params
from rabbit_codegen.params import ModelFileError as ModelFileError
from rabbit_codegen.params import ModelParams as ModelParams

from ._cli import InputError as InputError
from ._library import StaleGeneratedCodeError as StaleGeneratedCodeError
from ._native import BuildError as BuildError
from .model import ImpactResult as ImpactResult
from .model import Model as Model

_LAZY = {
    "Gait": ("rabbit.gait", "Gait"),
    "GaitFamily": ("rabbit.gait.family", "GaitFamily"),
    "load_gait": ("rabbit.gait", "load_gait"),
    "Scenario": ("rabbit.scenario", "Scenario"),
    "load_scenario": ("rabbit.scenario", "load_scenario"),
    "Walker": ("rabbit.walk", "Walker"),
}
"""Public names imported on first use, so that `import rabbit` stays light (no SciPy)."""


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'rabbit' has no attribute {name!r}")


__all__ = [
    "BuildError",
    "Gait",
    "GaitFamily",
    "ImpactResult",
    "InputError",
    "Model",
    "ModelFileError",
    "ModelParams",
    "Scenario",
    "StaleGeneratedCodeError",
    "Walker",
    "load_gait",
    "load_model_params",
    "load_scenario",
]
