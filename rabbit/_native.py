"""Compile the generated C and the closed-loop core into one shared library, cached by
content hash.

The library is the generated kernels of one model (a generated folder, verified by its
manifest) plus the hand-written closed-loop core (`_paths.core_dir()`, one copy for every
model: editing it rebuilds the library and needs no regeneration). It is rebuilt only when
the C sources, the compiler or the flags change; builds are
written to a temporary file and renamed into place, so concurrent processes never see a
half-written library. Each build also writes a sidecar (`<library>.sha256`: size and sha256,
written atomically after the library) and every load checks it first (`verified`): a
truncated, damaged or foreign file is rebuilt, never handed to dlopen (which could end the
process with SIGBUS). Symbols are bound inside the library (-Wl,-Bsymbolic) so that a
generated name can never resolve to a libc function.
"""

from __future__ import annotations

import hashlib
import json
import logging
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from . import _paths

log = logging.getLogger("rabbit")

CFLAGS = ("-O2", "-fPIC", "-std=c99", "-shared") + (
    ("-Wl,-Bsymbolic",) if sys.platform.startswith("linux") else ()
)
"""-Wl,-Bsymbolic is a GNU/ELF linker option: on Linux only (macOS's ld has no such flag;
its two-level namespace already binds a library's own symbols)."""


class BuildError(RuntimeError):
    """The C compiler failed; the message carries its full output."""


def find_compiler() -> str | None:
    """$RABBIT_CC, else $CC, else cc/gcc/clang on PATH; None when there is none."""
    for candidate in (os.environ.get("RABBIT_CC"), os.environ.get("CC"), "cc", "gcc", "clang"):
        if candidate:
            found = shutil.which(candidate)
            if found:
                return found
            if candidate == os.environ.get("RABBIT_CC"):
                return None
    return None


CORE_GLOB = "rabbit_*"
"""The closed-loop core's files in the core folder (.c units, .h headers)."""


def core_sources(core: Path | None = None) -> list[Path]:
    """The closed-loop core's C units."""
    return sorted((core or _paths.core_dir()).glob(f"{CORE_GLOB}.c"))


def generated_files(gen_dir: Path, suffix: str) -> list[Path]:
    """The generated files of gen_dir ending in suffix: those its manifest lists (a stray
    file, e.g. a stale copy left in a build folder, is never compiled), else rabbit_*."""
    manifest = gen_dir / "manifest.json"
    if manifest.is_file():
        names = json.loads(manifest.read_text()).get("files", {})
        return sorted(gen_dir / n for n in names if n.endswith(suffix))
    return sorted(gen_dir.glob(f"rabbit_*{suffix}"))


def sources(gen_dir: Path, core: Path | None = None) -> list[Path]:
    """The generated kernels of gen_dir, then the closed-loop core's units."""
    return generated_files(gen_dir, ".c") + core_sources(core)


def library_hash(gen_dir: Path, compiler: str, core: Path | None = None) -> str:
    core = core or _paths.core_dir()
    h = hashlib.sha256()
    h.update(compiler.encode() + b"\0" + " ".join(CFLAGS).encode() + b"\0")
    headers = generated_files(gen_dir, ".h") + sorted(core.glob(f"{CORE_GLOB}.h"))
    for path in sources(gen_dir, core) + headers:
        h.update(path.name.encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:24]


def build_library(gen_dir: Path, cache: Path, compiler: str, *, verbose: bool = True) -> Path:
    """Path of the shared library for gen_dir's C, compiling it if it is not cached."""
    core = _paths.core_dir()
    if not generated_files(gen_dir, ".c"):
        raise BuildError(f"no rabbit_*.c files in {gen_dir}: run `make generate`")
    if not core_sources(core):
        raise BuildError(f"no closed-loop core ({CORE_GLOB}.c) in {core}")
    srcs = sources(gen_dir, core)
    target_dir = cache / "lib" / library_hash(gen_dir, compiler, core)
    suffix = ".dylib" if sys.platform == "darwin" else ".so"
    target = target_dir / f"librabbit{suffix}"
    for _attempt in range(REBUILDS + 1):
        problem = verify(target)
        if problem is None:
            return target
        if target.exists() or sidecar(target).exists():
            log.warning("the cached library %s %s: rebuilding it", target, problem)
        elif verbose:
            log.info("compiling generated C from %s (once; cached in %s)", gen_dir, target_dir)
        includes = [f"-I{gen_dir}", f"-I{core}"]  # the core includes the generated rabbit.h
        proc = compile_into(target, [compiler, *CFLAGS, *includes], [*map(str, srcs), "-lm"])
        if proc.returncode != 0:
            raise BuildError(
                f"compiling the generated C failed (exit {proc.returncode}):\n  "
                f"{' '.join(proc.args)}\n{proc.stdout}{proc.stderr}"
            )
    raise CacheError(
        f"the cached library {target} {verify(target)} even after {REBUILDS} rebuilds "
        "(another process rewriting it?); remove that folder or set RABBIT_CACHE_DIR elsewhere"
    )


REBUILDS = 2
"""A cached library that fails its check is rebuilt at most this many times per load."""


class CacheError(RuntimeError):
    """A cached library still fails its size/sha256 check after being rebuilt."""


def sidecar(target: Path) -> Path:
    """The record of a cached build: `<target>.sha256`, JSON {"size": N, "sha256": HEX}."""
    return target.with_name(target.name + ".sha256")


def file_digest(path: Path) -> tuple[int, str]:
    h = hashlib.sha256()
    size = 0
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            size += len(block)
            h.update(block)
    return size, h.hexdigest()


_VERIFIED: dict[Path, tuple] = {}
"""Libraries verified by this process, by path: (inode, size, mtime) at that time."""


def verify(target: Path) -> str | None:
    """None when `target` exists and matches its sidecar (size and sha256); otherwise what
    is wrong, as words that follow the file name ("is missing", "is damaged ...")."""
    try:
        st = target.stat()
    except FileNotFoundError:
        return "is missing"
    stamp = (st.st_ino, st.st_size, st.st_mtime_ns)
    if _VERIFIED.get(target) == stamp:
        return None
    try:
        record = json.loads(sidecar(target).read_text())
        size, digest = int(record["size"]), str(record["sha256"])
    except FileNotFoundError:
        return "has no size/sha256 record (an older cache or a foreign file)"
    except (ValueError, KeyError, TypeError):
        return "has an unreadable size/sha256 record"
    if st.st_size != size:
        return f"is damaged (size {st.st_size} bytes, built {size})"
    if file_digest(target)[1] != digest:
        return "is damaged (its sha256 differs from the build's)"
    _VERIFIED[target] = stamp
    return None


def compile_into(target: Path, head: list[str], tail: list[str]) -> subprocess.CompletedProcess:
    """Run `head -o TMP tail` with TMP beside target, then rename TMP to target: concurrent
    processes never see a half-written file (a failed build leaves nothing). The sidecar
    (size and sha256 of what was built, `verify`) is written the same way, after it."""
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(suffix=target.suffix, dir=target.parent)
    os.close(fd)
    proc = subprocess.run([*head, "-o", tmp, *tail], capture_output=True, text=True)
    if proc.returncode != 0:
        Path(tmp).unlink(missing_ok=True)
        return proc
    size, digest = file_digest(Path(tmp))
    fd, record = tempfile.mkstemp(suffix=".sha256", dir=target.parent)
    with os.fdopen(fd, "w") as f:
        json.dump({"size": size, "sha256": digest}, f)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, target)
    os.replace(record, sidecar(target))
    return proc
