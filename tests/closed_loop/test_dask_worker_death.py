"""A Dask worker killed in the middle of a study (SIGKILL, on a distributed.LocalCluster of 2
worker processes on 127.0.0.1): the study still completes, and its trials.csv is identical
to the one of a run without the failure.

The scheduler is told to give up on a task at the first worker that dies running it
(allowed-failures = 0), so that the killed trial comes back as KilledWorker and
rabbit.study.executors.Dask must resubmit it itself (with the default, 3, the scheduler
would retry it on its own). Skipped when dask[distributed] is not installed.
"""

from __future__ import annotations

import os
import signal

import pytest

from rabbit.study import closed_loop, executors, runner

STUDY = dict(trials=10, seed=5, steps=12, progress=False, figures=False)


def test_a_killed_worker_loses_no_trial(tmp_path, monkeypatch):
    distributed = pytest.importorskip("distributed")
    import dask

    closed_loop.warm()
    with dask.config.set({"distributed.scheduler.allowed-failures": 0}):
        cluster = distributed.LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
        )
    seen: dict = {}
    rows = executors.Dask.rows

    def rows_with_a_death(self, *args):
        """After the first row: SIGKILL a worker that is running a trial."""
        it = rows(self, *args)
        yield next(it)
        busy = [w for w, keys in self.client.processing().items() if keys]
        pids = self.client.run(os.getpid, workers=busy[:1])
        for pid in pids.values():
            os.kill(pid, signal.SIGKILL)
        seen["killed"] = list(pids)
        yield from it
        seen["lost"] = self.lost

    try:
        address = cluster.scheduler_address
        plain = runner.run_study("push", out=tmp_path / "plain", scheduler=address, **STUDY)
        monkeypatch.setattr(executors.Dask, "rows", rows_with_a_death)
        killed = runner.run_study("push", out=tmp_path / "killed", scheduler=address, **STUDY)
    finally:
        cluster.close()
    assert len(seen["killed"]) == 1, seen  # one worker died, running a trial
    assert seen["lost"] >= 1, seen  # its trial was lost with it and resubmitted
    a = (tmp_path / "plain" / "trials.csv").read_text()
    b = (tmp_path / "killed" / "trials.csv").read_text()
    assert a == b and len(a.splitlines()) == STUDY["trials"] + 1
    for key in ("series", "paper_profile", "negative_profile"):
        assert plain[key] == killed[key]
