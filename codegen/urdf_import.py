"""URDF import as a model file: python -m rabbit_codegen.urdf_import ROBOT.urdf OUT.toml

Writes the TOML model file a walker URDF translates to (rabbit_codegen.urdf reads it, with
the same rules and errors as `--model ROBOT.urdf`; rabbit_codegen.model_files.model_toml
writes it, every number exact). It is the file `--model ROBOT.urdf` caches, written where
you can edit it (e.g. `include_rotor_inertia = true`) and use as `--model OUT.toml`. The
reverse is rabbit_codegen.urdf_export.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .model_files import is_urdf, model_toml
from .params import ModelFileError, load_model
from .urdf import read_urdf


def _fail(text: str) -> int:
    print(f"error: {text}", file=sys.stderr)
    return 2


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="python -m rabbit_codegen.urdf_import",
        description="Write the TOML model file of a planar five-link walker URDF.",
    )
    parser.add_argument("urdf", type=Path, help="the walker's .urdf file")
    parser.add_argument("out", type=Path, help="the .toml model file to write")
    args = parser.parse_args(argv)
    src, out = args.urdf, args.out
    if not is_urdf(src):
        return _fail(f"{src}: not a .urdf file; give the walker's URDF")
    if not src.is_file():
        return _fail(f"{src}: no such file")
    if out.suffix != ".toml":
        return _fail(f"{out}: the model file must end in .toml (what --model reads)")
    try:
        text = model_toml(read_urdf(src), src.name)
    except ModelFileError as exc:
        return _fail(str(exc))
    except OSError as exc:
        return _fail(f"{src}: cannot read ({exc.strerror or exc})")
    try:
        out.write_text(text)
    except OSError as exc:
        return _fail(f"{out}: cannot write ({exc.strerror or exc})")
    p = load_model(out)  # the file reads back as a model file
    print(f"wrote {out} (model '{p.name}', from {src})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
