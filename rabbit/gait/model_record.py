"""The model a gait file was optimized for, and the check that refuses it on another one.

A gait file records {"name", "hash", "source"}: hash is rabbit_codegen.model_files.model_hash,
a sha256 of the physical parameters, so a URDF and the TOML it matches are the same robot
and a comment edit is no new robot.
"""

from __future__ import annotations

from pathlib import Path

from rabbit_codegen.model_files import load_model_file, model_hash
from rabbit_codegen.params import ModelParams


class GaitModelError(ValueError):
    """A gait file optimized for one model, used with another."""


def model_record(model: str | Path | ModelParams) -> dict:
    """{"name", "hash", "source"} of a model (name, path or parameters)."""
    p = model if isinstance(model, ModelParams) else load_model_file(model)
    return {"name": p.name, "hash": model_hash(p), "source": str(model)}


def check_gait_model(meta: dict, p: ModelParams, what: str) -> None:
    """Raise GaitModelError when `meta` records a model other than p."""
    rec = meta.get("model")
    if not isinstance(rec, dict) or "hash" not in rec:
        return
    if rec["hash"] != model_hash(p):
        raise GaitModelError(
            f"{what} was optimized for model '{rec.get('name')}' (hash {rec['hash'][:12]}), "
            f"not for '{p.name}' ({model_hash(p)[:12]}, {p.source}): optimize one for it "
            f"(python -m rabbit.gait optimize --model ... --gait family --out FILE.json) "
            "or give the matching --model"
        )
