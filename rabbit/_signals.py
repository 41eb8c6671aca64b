"""Signals of the command lines: SIGTERM stops a run as Ctrl-C (SIGINT) does.

`install()` (called by rabbit._cli.run) makes SIGTERM raise KeyboardInterrupt in the main
thread as SIGINT does (outside `deferred()` blocks), so a terminated simulation or study
keeps what it computed in DIR.partial/ exactly as an interrupted one does; the command then
exits with 143 (128 + SIGTERM) instead of 130 (128 + SIGINT). `reason()` names the signal
for summary.json's `partial`.

Pool workers die with their parent: `die_with_parent()` (a pool initializer) asks Linux to
send them SIGKILL when the parent exits (prctl PR_SET_PDEATHSIG), also when the parent is
killed without a chance to clean up; elsewhere it does nothing and the parent's own
shutdown of the pool serves.
"""

from __future__ import annotations

import signal
import sys
import threading

EXIT_SIGINT = 128 + signal.SIGINT
EXIT_SIGTERM = 128 + signal.SIGTERM

_received: list[int] = []
_deferring: list[bool] = []
_pending: list[int] = []


def _on_signal(signum, frame):
    if signum == signal.SIGTERM:
        _received.append(signum)
    if _deferring:  # inside deferred(): raised when it ends
        _pending.append(signum)
        return
    raise KeyboardInterrupt(reason())


def install() -> dict:
    """SIGTERM and SIGINT raise KeyboardInterrupt, except inside `deferred()` (main thread
    only; elsewhere nothing changes). Returns the previous handlers (for `restore`)."""
    if threading.current_thread() is not threading.main_thread():
        return {}
    return {sig: signal.signal(sig, _on_signal) for sig in (signal.SIGTERM, signal.SIGINT)}


def restore(previous: dict) -> None:
    """Put back the handlers that install() replaced (a library caller keeps its own)."""
    for sig, handler in previous.items():
        if handler is not None:
            signal.signal(sig, handler)


class deferred:
    """A block that a signal does not interrupt halfway (e.g. the locks of a process pool
    while it submits, which an interrupted thread would keep for ever): a SIGINT or SIGTERM
    received inside raises KeyboardInterrupt when the block ends. Without install() the
    block changes nothing."""

    def __enter__(self):
        _deferring.append(True)
        return self

    def __exit__(self, kind, exc, tb):
        _deferring.pop()
        if _pending and not _deferring:
            _pending.clear()
            if kind is None:
                raise KeyboardInterrupt(reason())
        return False


def terminated() -> bool:
    """Whether this process has received SIGTERM (since install())."""
    return bool(_received)


def reason() -> str:
    """What stopped the run, for messages and summary.json's `partial`."""
    return "terminated (SIGTERM)" if terminated() else "interrupted (Ctrl-C)"


def exit_status() -> int:
    """143 after SIGTERM, else 130 (Ctrl-C)."""
    return EXIT_SIGTERM if terminated() else EXIT_SIGINT


PR_SET_PDEATHSIG = 1


def die_with_parent(sig: int = signal.SIGKILL) -> bool:
    """Ask the kernel to send `sig` to this process when its parent exits (Linux); True when
    it is set."""
    if not sys.platform.startswith("linux"):
        return False
    import ctypes
    import multiprocessing
    import os

    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) != 0:
            return False
    except (OSError, AttributeError):
        return False
    # the parent may have exited before prctl: then this process was re-parented already
    parent = multiprocessing.parent_process()
    if parent is not None and os.getppid() != parent.pid:
        os._exit(1)
    return True
