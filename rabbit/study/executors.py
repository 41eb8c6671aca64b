"""Where a study's trials run: a local process pool (the default) or a Dask distributed
cluster. Both run `rabbit.study.kinds.run_trial(module, params, index, seed)` on each trial
index and yield the rows as they complete (in any order); the rows do not depend on the
worker, so the study sorts them by trial index afterwards.

The pool uses the "spawn" start method (fresh interpreters: no state inherited from the
parent); its workers ignore Ctrl-C, which the parent handles. Every worker process, of the
pool or of Dask, loads the gait family, knob map, reachable range and C core on its first
trial and keeps them (the kind's `warm`, once per process; caches in
rabbit.study.closed_loop).
"""

from __future__ import annotations

import multiprocessing
import os
import uuid
from collections.abc import Iterator
from concurrent.futures import ProcessPoolExecutor, as_completed
from typing import Any

from .._cli import InputError
from .kinds import init_worker, run_trial


class Pool:
    """A local pool of `workers` processes (default: os.cpu_count())."""

    def __init__(self, workers: int | None = None):
        self.workers = int(workers) if workers is not None else (os.cpu_count() or 1)

    def describe(self) -> dict:
        return {"type": "process pool", "workers": self.workers}

    def rows(self, module: str, params: Any, seed: int, indices: list[int]) -> Iterator[dict]:
        n = max(1, min(self.workers, len(indices)))
        ex = ProcessPoolExecutor(
            max_workers=n,
            mp_context=multiprocessing.get_context("spawn"),
            initializer=init_worker,
        )
        futures = []
        try:
            futures = [ex.submit(run_trial, module, params, i, seed) for i in indices]
            for f in as_completed(futures):
                yield f.result()
        finally:
            ex.shutdown(wait=True, cancel_futures=True)


class Dask:
    """The workers of a running Dask distributed scheduler at `address` (tcp://HOST:PORT)."""

    def __init__(self, address: str, timeout: float = 20.0):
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
        try:
            self.client = Client(address, timeout=timeout, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(
                f"--scheduler {address}: cannot reach the Dask scheduler ({exc}); start it "
                "(dask scheduler; dask worker ADDRESS) or check the address"
            ) from None

    def describe(self) -> dict:
        try:  # n_workers: newer distributed lists only 5 workers by default
            info = self.client.scheduler_info(n_workers=-1)
        except TypeError:
            info = self.client.scheduler_info()
        workers = info.get("workers", {})
        return {
            "type": "dask",
            "scheduler": self.address,
            "workers": len(workers),
            "threads": sum(int(w.get("nthreads", 0)) for w in workers.values()),
        }

    def rows(self, module: str, params: Any, seed: int, indices: list[int]) -> Iterator[dict]:
        from distributed import as_completed as dask_completed

        token = uuid.uuid4().hex[:12]
        futures = [
            self.client.submit(
                run_trial, module, params, i, seed, key=f"rabbit-study-{token}-{i}", pure=False
            )
            for i in indices
        ]
        try:
            for future in dask_completed(futures, loop=self.client.loop):
                yield future.result()
        finally:
            self.client.cancel(futures)

    def close(self) -> None:
        self.client.close()
