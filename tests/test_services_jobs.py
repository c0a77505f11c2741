"""The bounded pools of nearlimits.services.jobs themselves: results on disk, retention, cancellation
of request-scoped work when the client goes, and the work context's progress callback."""

from __future__ import annotations

import asyncio
import threading
import time

import pytest

from nearlimits.services import DriveInputs, Runtime
from nearlimits.services.jobs import Cancelled, ClientGone, JobManager, QueueFull, RequestPool, TimedOut, WorkContext
from nearlimits.storage import TrackStore, read_json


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


def _until(predicate, timeout_s=3.0) -> bool:
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if predicate():
            return True
        time.sleep(0.01)
    return False


def _busy(ctx):
    """Work that runs until it is stopped (reports progress, so cancellation reaches it)."""
    while True:
        time.sleep(0.01)
        ctx.progress(0.5)


def test_jobs_are_bounded_per_client():
    jm = JobManager(4, 100, 10, max_per_client=2)
    try:
        a = [jm.submit("x", _busy, client="10.0.0.1") for _ in range(2)]
        with pytest.raises(QueueFull, match="limit 2 per client, NEARLIMITS_MAX_JOBS_PER_CLIENT") as err:
            jm.submit("x", _busy, client="10.0.0.1")
        assert err.value.setting == "max_jobs_per_client"
        b = jm.submit("x", _busy, client="10.0.0.2")  # another client is not held back
        assert b.status in ("queued", "running")
        jm.cancel(a[0].id)
        assert _until(lambda: a[0].status == "cancelled")
        jm.submit("x", _busy, client="10.0.0.1")  # a slot of its own freed
    finally:
        jm.shutdown()


def test_a_job_past_its_wall_time_cap_fails_naming_the_cap():
    jm = JobManager(1, 4, 10, timeout_s=0.2)
    try:
        job = jm.submit("x", _busy)
        assert _until(lambda: job.status == "failed")
        assert "0.2 s" in job.error and "NEARLIMITS_JOB_TIMEOUT_S" in job.error
        assert job.finished_at - job.started_at < 1.0
    finally:
        jm.shutdown()


def test_jobs_nobody_polls_expire_and_polled_ones_do_not():
    jm = JobManager(3, 10, 10, idle_expiry_s=0.3)
    try:
        left = jm.submit("x", _busy, client="a", expires_idle=True)
        polled = jm.submit("x", _busy, client="b", expires_idle=True)
        viewer = jm.submit("x", _busy, client="viewer:1")  # the viewer follows its own jobs
        t0 = time.monotonic()
        while time.monotonic() - t0 < 1.5:
            jm.get(polled.id)
            time.sleep(0.05)
        assert left.status == "cancelled" and "not polled for 0.3 s" in left.error
        assert polled.status == "running" and viewer.status == "running"
    finally:
        jm.shutdown()


def test_a_result_that_cannot_be_written_is_kept_in_memory(tmp_path, caplog):
    blocked = tmp_path / "jobs"
    blocked.write_text("a file where the results folder should be")
    jm = JobManager(1, 4, 10, results_dir=blocked)
    try:
        job = jm.submit("x", lambda ctx: {"answer": 42})
        assert _until(lambda: job.status != "queued" and job.status != "running")
        assert job.status == "succeeded" and job.result == {"answer": 42} and job.error is None
        assert "kept in memory" in caplog.text
    finally:
        jm.shutdown()


def test_finished_jobs_are_kept_within_a_byte_budget(tmp_path):
    jm = JobManager(1, 100, 100, results_dir=tmp_path, max_kept_bytes=3_000)
    try:
        jobs = [jm.submit("x", lambda ctx: {"blob": "y" * 1_000}) for _ in range(8)]
        assert _until(lambda: all(j.status == "succeeded" for j in jobs))
        jm.submit("x", lambda ctx: 1)
        kept = [j for j in jobs if jm.get(j.id, touch=False) is not None]
        assert 1 <= len(kept) <= 2 and kept == jobs[-len(kept) :]  # the newest, within 3 kB
        assert {p.stem for p in tmp_path.glob("*.json")} >= {j.id for j in kept}
        assert not (tmp_path / f"{jobs[0].id}.json").exists()  # a forgotten job's file goes too
    finally:
        jm.shutdown()


def test_request_pool_is_bounded_in_all_and_per_client():
    pool = RequestPool(1, max_queued=3, max_per_client=2)
    release = threading.Event()

    def work(ctx):
        release.wait(5.0)
        return 1

    async def scenario():
        running = [asyncio.ensure_future(pool.run(work, client="a")) for _ in range(2)]
        await asyncio.sleep(0.05)
        with pytest.raises(QueueFull, match="NEARLIMITS_MAX_REQUESTS_PER_CLIENT"):
            await pool.run(work, client="a")
        running.append(asyncio.ensure_future(pool.run(work, client="b")))
        await asyncio.sleep(0.05)
        with pytest.raises(QueueFull, match="limit 3, NEARLIMITS_MAX_QUEUED_REQUESTS"):
            await pool.run(work, client="c")
        release.set()
        return await asyncio.gather(*running)

    try:
        assert asyncio.run(scenario()) == [1, 1, 1]
        assert _until(lambda: pool.active == 0)
    finally:
        pool.shutdown()


def test_request_past_its_wall_time_cap_is_stopped():
    pool = RequestPool(1, timeout_s=0.2)
    stopped = threading.Event()

    def work(ctx):
        try:
            _busy(ctx)
        except Cancelled:
            stopped.set()
            raise

    try:
        t0 = time.monotonic()
        with pytest.raises(TimedOut):
            asyncio.run(pool.run(work, poll_s=0.02))
        assert time.monotonic() - t0 < 1.0 and stopped.wait(2.0)
        assert _until(lambda: pool.active == 0)
    finally:
        pool.shutdown()


def test_viewer_drives_count_against_the_same_per_client_bound():
    calls = []

    def fake_loop(track, progress=None, cancel=None, **_):
        calls.append(track.name)
        while not cancel():
            time.sleep(0.01)
        raise Cancelled()

    runtime = Runtime.create(None, max_jobs_per_client=1, closed_loop=fake_loop)
    try:
        inputs = DriveInputs(track=TrackStore(None).load("spielberg"), max_time_s=5.0)
        runtime.submit_drive(inputs, "viewer:7")
        with pytest.raises(QueueFull, match="client viewer:7 has 1 jobs"):
            runtime.submit_compare(inputs, "viewer:7")
        runtime.submit_drive(inputs, "viewer:8")
        assert runtime.jobs.counts("viewer:7") in ((1, 0), (0, 1))
    finally:
        runtime.close()
