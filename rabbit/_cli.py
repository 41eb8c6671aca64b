"""The one error path of the command lines (rabbit.simulate, rabbit.gait).

A bad argument, file or value ends the command with exit status 2 and one line on stderr,
`error: <argument or file>: <problem>; <what to do>`; no traceback unless --debug is given.
Any other exception (a bug) gives one line and exit status 1; Ctrl-C gives 130, SIGTERM
143 (rabbit._signals: both stop the run the same way, keeping partial results).
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path


class InputError(ValueError):
    """A bad command-line argument, file or value (exit status 2)."""


EXIT_INTERNAL = 1
EXIT_INPUT = 2
EXIT_INTERRUPT = 130


def _input_errors() -> tuple[type[BaseException], ...]:
    from rabbit_codegen.params import ModelFileError

    from ._library import MissingCasadiError, StaleGeneratedCodeError
    from ._native import BuildError, CacheError
    from .gait import InvalidGaitError, UnknownGaitError
    from .gait.model_record import GaitModelError
    from .scenario import ScenarioError

    return (
        InputError,
        ScenarioError,
        UnknownGaitError,
        InvalidGaitError,
        GaitModelError,
        ModelFileError,
        StaleGeneratedCodeError,
        MissingCasadiError,
        BuildError,
        CacheError,
    )


def one_line(exc: BaseException) -> str:
    """The message of `exc` on one line (a KeyError's str() adds quotes: use its argument)."""
    from ._library import StaleGeneratedCodeError
    from ._native import BuildError

    text = str(exc.args[0]) if exc.args else str(exc) or type(exc).__name__
    lines = [line.strip() for line in text.splitlines() if line.strip()]
    if isinstance(exc, BuildError):
        first = lines[0] if lines else "the C compiler failed"
        extra = len(lines) - 1
        more = f" ({extra} more lines of compiler output with --debug)" if extra else ""
        return (
            f"building the generated C failed: {first}{more}; check the compiler "
            "($RABBIT_CC / $CC) or run `make generate`"
        )
    line = " ".join(lines)
    if isinstance(exc, StaleGeneratedCodeError) and "make generate" not in line:
        line += "; run `make generate`"
    return line


def os_error_line(exc: OSError) -> str:
    where = exc.filename if exc.filename is not None else "file"
    return f"{where}: {exc.strerror or exc}; check the path and its permissions"


def _log_to_stderr() -> None:
    """The library reports long steps (generating, compiling) through logging.getLogger
    ("rabbit") at INFO; a command shows them on stderr (stdout stays for results, e.g. JSON)."""
    import logging

    log = logging.getLogger("rabbit")
    if not log.handlers:
        handler = logging.StreamHandler(sys.stderr)
        handler.setFormatter(logging.Formatter("rabbit: %(message)s"))
        log.addHandler(handler)
        log.setLevel(logging.INFO)


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A library's warning (numpy's RuntimeWarning, ...) as one line on stderr, `rabbit:
    warning: CATEGORY: message (file:line)`, instead of Python's two (message, source)."""
    text = " ".join(str(message).split())
    print(
        f"rabbit: warning: {category.__name__}: {text} ({Path(filename).name}:{lineno})",
        file=sys.stderr if file is None else file,
    )


def run(body, debug: bool) -> int:
    """Run body() -> exit status under the one error path."""
    import warnings

    from . import _signals

    _log_to_stderr()
    shown, warnings.showwarning = warnings.showwarning, _show_warning
    handlers = _signals.install()
    try:
        return body()
    except KeyboardInterrupt as exc:
        if debug:
            raise
        if not getattr(exc, "rabbit_reported", False):
            print(f"rabbit: {_signals.reason()}", file=sys.stderr)
        return _signals.exit_status()
    except _input_errors() as exc:
        if debug:
            raise
        print(f"error: {one_line(exc)}", file=sys.stderr)
        return EXIT_INPUT
    except OSError as exc:
        if debug:
            raise
        print(f"error: {os_error_line(exc)}", file=sys.stderr)
        return EXIT_INPUT
    except Exception as exc:
        if debug:
            raise
        print(
            f"error: internal error ({type(exc).__name__}: {one_line(exc)}); rerun with --debug "
            "for the traceback and report it",
            file=sys.stderr,
        )
        return EXIT_INTERNAL
    finally:
        _signals.restore(handlers)
        warnings.showwarning = shown


RESULT_MARKERS = ("summary.json", "steps.csv")
"""A folder holding one of these is a result folder, which a new run may replace."""


def out_dir(path: str | Path, arg: str = "--out", *, replaced: bool = False) -> Path:
    """An output folder that can be created: not a file, with a writable parent.

    replaced: the folder will be replaced whole (a run's result folder), so it must be
    new, empty or an earlier result folder, and must not hold the current folder.
    """
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise InputError(f"{arg} {p}: is a file, not a folder; give a folder path")
    if replaced and p.is_dir():
        here = Path.cwd().resolve()
        if p.resolve() == here or p.resolve() in here.parents:
            raise InputError(
                f"{arg} {p}: holds the current folder, and a run replaces its folder whole; "
                "give a new subfolder, e.g. --out out/run"
            )
        if any(p.iterdir()) and not any((p / m).is_file() for m in RESULT_MARKERS):
            raise InputError(
                f"{arg} {p}: exists and is not a result folder (no summary.json), and a run "
                "replaces its folder whole; give a new or empty folder"
            )
    parent = p.resolve().parent
    probe = parent
    while not probe.exists():
        probe = probe.parent
    if not probe.is_dir():
        raise InputError(f"{arg} {p}: {probe} is not a folder; give a folder path")
    try:
        parent.mkdir(parents=True, exist_ok=True)
        os.rmdir(tempfile.mkdtemp(prefix=f".{p.name}.probe-", dir=parent))
    except OSError as exc:
        raise InputError(
            f"{arg} {p}: cannot write in {parent} ({exc.strerror or exc}); choose a writable place"
        ) from None
    return p


def refuse_inside(path: str | Path | None, out: Path, arg: str) -> None:
    """InputError when file `path` lies inside the result folder `out` (or out.partial/),
    which the run replaces whole: the file would be lost with the old folder."""
    if path is None:
        return
    where = Path(path).resolve()
    for folder in (out, out.with_name(out.name + ".partial")):
        if folder.resolve() in where.parents:
            raise InputError(
                f"{arg} {path}: is inside the result folder {folder}, which the run replaces "
                f"whole (the file would be lost); write it elsewhere, e.g. {arg} "
                f"{out.parent / Path(path).name}"
            )


def out_file(path: str | Path, arg: str = "--out") -> Path:
    """An output file that can be written: not a folder, in an existing writable folder."""
    p = Path(path)
    if p.is_dir():
        raise InputError(f"{arg} {p}: is a folder; give a file path")
    parent = p.resolve().parent
    if not parent.is_dir():
        probe = parent
        while not probe.exists() and probe != probe.parent:
            probe = probe.parent
        if probe.exists() and not probe.is_dir():
            raise InputError(f"{arg} {p}: {probe} is a file, not a folder; give a file path")
        raise InputError(f"{arg} {p}: the folder {parent} does not exist; create it first")
    try:
        with tempfile.TemporaryFile(dir=parent):
            pass
    except OSError as exc:
        raise InputError(
            f"{arg} {p}: cannot write in {parent} ({exc.strerror or exc}); choose a writable place"
        ) from None
    return p


class Parser(argparse.ArgumentParser):
    """argparse with a one-line usage error (exit status 2)."""

    def error(self, message: str):
        self.exit(EXIT_INPUT, f"error: {self.prog}: {message}; see {self.prog} --help\n")


def check_animation_steps(steps: tuple[int, int] | None, n_steps: int) -> None:
    """--animate-steps FIRST LAST against a run of n_steps steps (before simulating)."""
    if steps is None:
        return
    first, last = steps
    if first > last:
        raise InputError(
            f"--animate-steps {first} {last}: FIRST is after LAST; give FIRST <= LAST, "
            f"e.g. --animate-steps {last} {first}"
        )
    if first < 0 or last > n_steps - 1:
        raise InputError(
            f"--animate-steps {first} {last}: outside the run's steps 0..{n_steps - 1}; "
            f"choose steps in 0..{n_steps - 1} (or change --steps)"
        )
