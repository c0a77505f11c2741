"""The bounded pools of nearlimits.services.jobs themselves: results on disk, retention, cancellation
of request-scoped work when the client goes, and the work context's progress callback."""

from __future__ import annotations

import asyncio
import threading
import time

import pytest

from nearlimits.services.jobs import Cancelled, ClientGone, JobManager, RequestPool, WorkContext
from nearlimits.storage import read_json


def test_job_results_are_written_under_data_dir(tmp_path):
    jm = JobManager(1, 4, 10, results_dir=tmp_path)
    job = jm.submit("x", lambda ctx: {"answer": 42, "job": ctx.job_id})
    for _ in range(200):
        if job.status == "succeeded":
            break
        time.sleep(0.01)
    assert read_json(tmp_path / f"{job.id}.json", "job") == {
        "id": job.id,
        "kind": "x",
        "result": {"answer": 42, "job": job.id},
    }
    assert [j.id for j in jm.list()] == [job.id]
    jm.shutdown()


def test_old_finished_jobs_are_forgotten(tmp_path):
    jm = JobManager(1, 100, 3)
    ids = [jm.submit("x", lambda ctx: 1).id for _ in range(6)]
    time.sleep(0.2)
    jm.submit("x", lambda ctx: 1)
    assert jm.get(ids[0]) is None and sum(jm.get(i) is not None for i in ids) <= 3
    jm.shutdown()


def test_progress_is_monotone_and_reported_and_cancel_stops_the_work():
    seen = []
    ctx = WorkContext(on_progress=seen.append)
    ctx.progress(0.3)
    ctx.progress(0.2)  # never goes back
    ctx.progress(float("nan"))
    assert seen == [0.3, 0.3, 0.3] and ctx.progress_fraction == 0.3
    ctx.cancel()
    with pytest.raises(Cancelled):
        ctx.progress(0.5)


def test_request_pool_cancels_work_when_the_client_goes():
    pool = RequestPool(1)
    stopped = threading.Event()

    def work(ctx):
        try:
            for _ in range(1000):
                time.sleep(0.01)
                ctx.progress(0.5)
        except Cancelled:
            stopped.set()
            raise

    calls = {"n": 0}

    async def gone():
        calls["n"] += 1
        return calls["n"] > 2

    with pytest.raises(ClientGone):
        asyncio.run(pool.run(work, gone, poll_s=0.02))
    assert stopped.wait(2.0)
    for _ in range(100):
        if pool.active == 0:
            break
        time.sleep(0.01)
    assert pool.active == 0
    pool.shutdown()
