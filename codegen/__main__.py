"""python -m rabbit_codegen [--model NAME|FILE] [--out DIR]: regenerate the C code.

FILE: a .toml model file or a .urdf walker (translated to its model file in the cache)."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .generate import DEFAULT_OUT, generate
from .model_files import resolve_model_file
from .params import ModelFileError


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m rabbit_codegen", description=__doc__)
    parser.add_argument(
        "--model", default="rabbit", help="built-in model name, .toml or .urdf path"
    )
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help="output directory")
    parser.add_argument("--debug", action="store_true", help="tracebacks for errors")
    args = parser.parse_args(argv)
    if args.out.exists() and not args.out.is_dir():
        print(
            f"error: --out {args.out}: is a file, not a folder; give a folder path", file=sys.stderr
        )
        return 2
    start = time.perf_counter()
    try:
        result = generate(resolve_model_file(args.model), args.out)
    except ModelFileError as exc:
        if args.debug:
            raise
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:
        if args.debug:
            raise
        where = exc.filename or args.out
        print(
            f"error: --out {args.out}: cannot write {where} ({exc.strerror or exc}); "
            "choose a writable folder",
            file=sys.stderr,
        )
        return 2
    total = sum(f.stat().st_size for f in result.files)
    print(
        f"wrote {len(result.files)} files ({total / 1024:.0f} KiB) to {result.out_dir} "
        f"in {time.perf_counter() - start:.1f} s"
    )
    return 0


if __name__ == "__main__":
    sys.exit(main())
