"""rabbit: compiled hybrid dynamics and hierarchical speed control of the biped RABBIT."""

from codegen.params import ModelFileError as ModelFileError
from codegen.params import ModelParams as ModelParams
from codegen.params import load_model as load_model_params

from ._cli import InputError as InputError
from ._library import StaleGeneratedCodeError as StaleGeneratedCodeError
from ._native import BuildError as BuildError
from .model import ImpactResult as ImpactResult
from .model import Model as Model

__all__ = [
    "BuildError",
    "ImpactResult",
    "InputError",
    "Model",
    "ModelFileError",
    "ModelParams",
    "StaleGeneratedCodeError",
    "load_model_params",
]
