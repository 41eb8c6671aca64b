"""A run's folder, written atomically: `stage(out)` makes a temporary folder beside it, the
files (and figures) go there, and `commit(stage, out)` replaces `out` only then; a run that
fails or is interrupted leaves an earlier `out` untouched and its files in `out.partial/`
(`commit_partial`)."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

from .files import write_files
from .summary import RunResults


def _tmp_name(out: Path, tag: str) -> Path:
    return out.parent / f".{out.name}.{tag}-{os.getpid()}"


def stage(out: Path) -> Path:
    """A new empty folder beside `out` to write a run into (see commit)."""
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = _tmp_name(out, "tmp")
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    return tmp


def _replace(src: Path, dst: Path) -> None:
    """Put folder src at dst, removing what was at dst (only once src is in place)."""
    old = None
    if dst.exists() or dst.is_symlink():
        old = _tmp_name(dst, "old")
        if old.exists():
            shutil.rmtree(old)
        dst.rename(old)
    src.rename(dst)
    if old is not None:
        shutil.rmtree(old, ignore_errors=True)


def commit(tmp: Path, out: Path) -> None:
    """Replace `out` by the complete run in `tmp`; a stale `out.partial` goes too."""
    out = Path(out)
    _replace(tmp, out)
    shutil.rmtree(partial_dir(out), ignore_errors=True)


def partial_dir(out: Path) -> Path:
    out = Path(out)
    return out.with_name(out.name + ".partial")


def commit_partial(tmp: Path, out: Path) -> Path:
    """Move an incomplete run in `tmp` to out.partial/ (out is left as it was)."""
    dst = partial_dir(out)
    _replace(tmp, dst)
    return dst


def discard(tmp: Path) -> None:
    shutil.rmtree(tmp, ignore_errors=True)


def staged_files(res: RunResults, out: Path | str, extra: dict | None = None):
    """(staging folder, summary): the run's files written into a new folder beside `out`
    (removed again if writing fails); commit() or commit_partial() it afterwards."""
    tmp = stage(Path(out))
    try:
        return tmp, write_files(res, tmp, extra)
    except BaseException:
        discard(tmp)
        raise


def write_all(res: RunResults, out: Path | str, extra: dict | None = None) -> dict:
    """steps.csv, trajectory.npz, summary.json, columns.json into `out`, atomically (the
    folder is replaced only when every file is written); returns the summary."""
    tmp, summary = staged_files(res, out, extra)
    commit(tmp, Path(out))
    return summary
