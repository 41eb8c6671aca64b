"""Shared helper of the study tests that run on Dask (tests/closed_loop/test_study.py,
test_dask_worker_death.py): a local cluster of two single-threaded worker processes."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager


@contextmanager
def local_cluster() -> Iterator[object]:
    """A distributed.LocalCluster (2 worker processes, 1 thread each, no dashboard), closed
    on exit."""
    import distributed

    cluster = distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        host="127.0.0.1",
        dashboard_address=None,
    )
    try:
        yield cluster
    finally:
        cluster.close()
