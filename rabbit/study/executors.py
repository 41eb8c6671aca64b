"""Where a study's trials run: a local process pool (the default) or a Dask distributed
cluster. Both run `rabbit.study.kinds.run_trial(module, params, index, seed)` on each trial
index and yield the rows as they complete (in any order); the rows do not depend on the
worker, so the study sorts them by trial index afterwards.

The pool uses the "spawn" start method (fresh interpreters: no state inherited from the
parent); its workers ignore Ctrl-C, which the parent handles, and die with it (Linux:
PR_SET_PDEATHSIG); a stopped study terminates them instead of waiting for their trials.
On Dask, as on the pool, a few trials per worker thread are in flight at a time (not all of
them at once), and a trial lost with a dying worker is resubmitted (its row is the same).
Every worker process, of the pool or of Dask, loads the gait family, knob map, reachable
range and C core on its first trial and keeps them (the kind's `warm`, once per process; caches in
rabbit.study.closed_loop).
"""

from __future__ import annotations

import logging
import multiprocessing
import os
import uuid
from collections.abc import Iterator
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Any

from .. import _signals
from .._cli import InputError
from .kinds import init_worker, run_trial

log = logging.getLogger("rabbit")


def stop_workers(ex: ProcessPoolExecutor) -> None:
    """Terminate the pool's worker processes now (a stopped study does not wait for the
    trials that are running; their rows would be dropped anyway)."""
    for proc in list((getattr(ex, "_processes", None) or {}).values()):
        if proc.is_alive():
            proc.terminate()
    for proc in list((getattr(ex, "_processes", None) or {}).values()):
        proc.join(timeout=5)
        if proc.is_alive():
            proc.kill()


class Pool:
    """A local pool of `workers` processes (default: os.cpu_count())."""

    def __init__(self, workers: int | None = None):
        self.workers = int(workers) if workers is not None else (os.cpu_count() or 1)

    def describe(self) -> dict:
        return {"type": "process pool", "workers": self.workers}

    def rows(self, module: str, params: Any, seed: int, indices: list[int]) -> Iterator[dict]:
        n = max(1, min(self.workers, len(indices)))
        futures: set = set()
        with _signals.deferred():  # a signal inside the pool's locks would hang its threads
            ex = ProcessPoolExecutor(
                max_workers=n,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=init_worker,
            )
        todo = iter(indices)

        def top_up() -> None:  # a few trials per worker in flight, not all of them at once
            with _signals.deferred():
                while len(futures) < IN_FLIGHT * n:
                    i = next(todo, None)
                    if i is None:
                        return
                    futures.add(ex.submit(run_trial, module, params, i, seed))

        try:
            top_up()
            while futures:
                with _signals.deferred():  # a signal is raised within POLL seconds
                    done, futures = wait(futures, timeout=POLL, return_when=FIRST_COMPLETED)
                top_up()
                for f in done:
                    yield f.result()
        except BaseException:  # Ctrl-C, SIGTERM, a failed trial, the generator closed early
            stop_workers(ex)
            raise
        finally:
            with _signals.deferred():
                ex.shutdown(wait=True, cancel_futures=True)


IN_FLIGHT = 4
"""Trials submitted ahead per worker (memory and a signal's delay stay bounded)."""

POLL = 0.25
"""[s] How often the pool's parent checks for a signal while it waits for trials."""


RESUBMIT = 3
"""How often a trial lost with its Dask worker is resubmitted before the study fails."""


def _lost(future) -> bool:
    """Whether a finished Dask future lost its trial with a worker (not a trial's error)."""
    from distributed.scheduler import KilledWorker

    if future.status == "lost":
        return True
    return future.status == "error" and isinstance(future.exception(), KilledWorker)


CONNECT_TIMEOUT = 10.0
"""[s] A --scheduler address must answer Dask's handshake within this time (a port that
accepts and says nothing, or another service, would otherwise hang the client for ever)."""


def _probe(address: str, timeout: float) -> None:
    """Connect to `address` and read its Dask handshake within `timeout` seconds, or raise
    InputError (one line)."""
    import asyncio

    from distributed.comm import connect

    async def handshake():
        comm = await connect(address, timeout=0.9 * timeout)  # refused: OSError first
        await comm.close()

    try:
        asyncio.run(asyncio.wait_for(handshake(), timeout))
    except (asyncio.TimeoutError, TimeoutError):
        raise InputError(
            f"--scheduler {address}: no Dask scheduler answered within {timeout:g} s (is "
            "something else listening there?); start one (dask scheduler; dask worker "
            "ADDRESS) or check the address"
        ) from None
    except (OSError, ValueError, TypeError, EOFError) as exc:
        raise InputError(
            f"--scheduler {address}: cannot reach the Dask scheduler ({exc}); start it "
            "(dask scheduler; dask worker ADDRESS) or check the address"
        ) from None
    except Exception as exc:  # garbage from another service: distributed's own errors
        raise InputError(
            f"--scheduler {address}: not a Dask scheduler ({type(exc).__name__}: {exc}); "
            "check the address"
        ) from None


class Dask:
    """The workers of a running Dask distributed scheduler at `address` (tcp://HOST:PORT)."""

    def __init__(self, address: str, timeout: float | None = None):
        timeout = CONNECT_TIMEOUT if timeout is None else float(timeout)
        try:
            from distributed import Client
        except ImportError:
            raise InputError(
                f"--scheduler {address}: Dask distributed is not installed; install it with "
                "pip install 'rabbit-biped[cluster]' (dask[distributed]) or use --workers"
            ) from None
        if "://" not in address and ":" not in address:
            raise InputError(
                f"--scheduler {address}: not a scheduler address; give tcp://HOST:PORT"
            )
        self.address = address
        _probe(address, timeout)
        try:
            self.client = Client(address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(
                f"--scheduler {address}: cannot reach the Dask scheduler ({exc}); start it "
                "(dask scheduler; dask worker ADDRESS) or check the address"
            ) from None

    def _workers(self) -> dict:
        try:  # n_workers: newer distributed lists only 5 workers by default
            info = self.client.scheduler_info(n_workers=-1)
        except TypeError:
            info = self.client.scheduler_info()
        return info.get("workers", {})

    def describe(self) -> dict:
        workers = self._workers()
        return {
            "type": "dask",
            "scheduler": self.address,
            "workers": len(workers),
            "threads": sum(int(w.get("nthreads", 0)) for w in workers.values()),
        }

    def rows(self, module: str, params: Any, seed: int, indices: list[int]) -> Iterator[dict]:
        """The rows as they complete, with at most IN_FLIGHT trials per worker thread
        submitted at a time (as the pool). A trial lost with its worker (the scheduler gave
        up on it: KilledWorker) is resubmitted, up to RESUBMIT times; its row is the same,
        since a row depends on (params, index, seed) alone. `self.lost` counts them."""
        from distributed import as_completed as dask_completed

        token = uuid.uuid4().hex[:12]
        threads = sum(int(w.get("nthreads", 0)) for w in self._workers().values())
        limit = IN_FLIGHT * max(1, threads)
        todo, tries, pending = iter(indices), {}, {}
        self.lost = 0

        def submit(i: int):
            tries[i] = tries.get(i, 0) + 1
            key = f"rabbit-study-{token}-{i}-{tries[i]}"
            future = self.client.submit(run_trial, module, params, i, seed, key=key, pure=False)
            pending[future] = i
            return future

        def top_up(done) -> None:
            while len(pending) < limit and (i := next(todo, None)) is not None:
                done.add(submit(i))

        done = dask_completed([], loop=self.client.loop)
        try:
            top_up(done)
            for future in done:
                i = pending.pop(future)
                if _lost(future):
                    if tries[i] > RESUBMIT:
                        raise RuntimeError(
                            f"trial {i} was lost with its worker {tries[i]} times; "
                            "check the cluster's workers (memory, crashes)"
                        )
                    self.lost += 1
                    log.warning("trial %d lost with its Dask worker; resubmitted", i)
                    done.add(submit(i))
                    continue
                top_up(done)
                yield future.result()  # a trial's own exception is raised here
        finally:
            self.client.cancel(list(pending))

    def close(self) -> None:
        self.client.close()
