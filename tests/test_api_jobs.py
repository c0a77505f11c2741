"""Job routes and the worker pools: ids, progress, results, failures, cancellation, bounds."""

from __future__ import annotations

import time

import numpy as np
import pytest
from _api_client import field_errors, make_app
from fastapi.testclient import TestClient


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    with TestClient(make_app(tmp_path_factory.mktemp("jobs"))) as c:
        yield c


def wait_done(client, url, timeout_s=120.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        s = client.get(url).json()
        if s["status"] not in ("queued", "running"):
            return s
        time.sleep(0.1)
    raise AssertionError(f"job {url} still running after {timeout_s} s")


def wait_idle(client, timeout_s=10.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        h = client.get("/api/health").json()
        if h["jobs_running"] == 0 and h["jobs_queued"] == 0:
            return h
        time.sleep(0.05)
    raise AssertionError("jobs still running")


def test_a_job_that_raises_is_failed_with_its_message_and_the_server_lives_on(client):
    job = client.post("/api/jobs/debug/fail").json()
    s = wait_done(client, job["url"])
    assert s["status"] == "failed" and "deliberate failure" in s["error"] and s["result"] is None
    assert client.get("/api/health").json()["status"] == "ok"


def test_progress_then_result(client):
    job = client.post("/api/jobs/debug/sleep?seconds=0.6").json()
    seen = []
    s = client.get(job["url"]).json()
    while s["status"] in ("queued", "running"):
        seen.append(s["progress"])
        time.sleep(0.1)
        s = client.get(job["url"]).json()
    assert s["status"] == "succeeded" and s["result"] == {"slept_s": 0.6} and s["progress"] == 1.0
    assert seen == sorted(seen) and max(seen) > 0.0 and s["elapsed_s"] >= 0.6
    assert client.get(job["url"] + "?result=false").json()["result"] is None


def test_delete_stops_a_running_job(client):
    job = client.post("/api/jobs/debug/sleep?seconds=30").json()
    while client.get(job["url"]).json()["status"] == "queued":
        time.sleep(0.02)
    client.delete(job["url"])
    s = wait_done(client, job["url"], timeout_s=5)  # the job would sleep 30 s
    assert s["status"] == "cancelled"
    wait_idle(client)


def test_queue_is_bounded(client):
    jobs = [client.post("/api/jobs/debug/sleep?seconds=30") for _ in range(4)]
    try:
        assert all(r.status_code == 202 for r in jobs)
        r = client.post("/api/jobs/debug/sleep?seconds=30")
        assert r.status_code == 429 and "limit 4, NEARLIMITS_MAX_PENDING_JOBS" in field_errors(r)["max_pending_jobs"]
        assert client.get("/api/health").json()["jobs_queued"] == 2  # two workers
    finally:
        for j in jobs:
            client.delete(j.json()["url"])
    wait_idle(client)


@pytest.mark.parametrize("path, status", [("/api/jobs/" + "0" * 32, 404), ("/api/jobs/not-an-id", 422)])
def test_unknown_job_ids(client, path, status):
    assert client.get(path).status_code == status
    assert client.delete(path).status_code == status


@pytest.mark.parametrize(
    "body, status, field",
    [
        ({"laps": 3}, 422, "laps"),  # this server's max_laps is 2
        ({"laps": 11}, 422, "laps"),  # the schema's hard bound
        ({"planner": "rrt"}, 422, "planner"),
        ({"track": "../etc"}, 422, "track"),
        ({"track": "nowhere"}, 404, "track"),
        ({"obstacles": [{"s_m": 10.0, "radius_m": -1.0}]}, 422, "obstacles.0.radius_m"),
        ({"vehicle": {"lf_m": 0.0}}, 422, "vehicle.lf_m"),
        ({"approximation": {"alpha": 1.0}}, 422, "approximation.beta"),
    ],
)
def test_drive_request_bounds(client, body, status, field):
    r = client.post("/api/jobs/drive", json=body)
    assert r.status_code == status, r.text
    assert field in field_errors(r)


def test_drive_job_runs_the_closed_loop_and_returns_metrics_and_replay(client, tmp_path_factory):
    r = client.post(
        "/api/jobs/drive", json={"track": "spielberg", "planner": "2di", "distance_m": 20.0, "max_time_s": 3.0}
    )
    assert r.status_code == 202, r.text
    s = wait_done(client, r.json()["url"], timeout_s=300)
    assert s["status"] == "succeeded", s["error"]
    m, replay = s["result"]["metrics"], s["result"]["replay"]
    assert m["planner"] == "2di" and m["distance_m"] >= 20.0 and m["track_violations"] == 0
    t, vx = np.asarray(replay["t_s"]), np.asarray(replay["vx"])
    assert len(t) == len(replay["X"]) == len(vx) and np.all(np.diff(t) > 0)
    # The car really moved the reported distance: integrate the replay's speed.
    assert np.trapezoid(np.hypot(vx, replay["vy"]), t) == pytest.approx(m["distance_m"], rel=0.1)


def test_jobs_are_listed_with_kind_status_and_progress(client):
    done = client.post("/api/jobs/debug/sleep?seconds=0").json()
    wait_done(client, done["url"])
    running = client.post("/api/jobs/debug/sleep?seconds=30").json()
    try:
        listed = {j["id"]: j for j in client.get("/api/jobs").json()}
        assert listed[done["id"]]["status"] == "succeeded" and listed[done["id"]]["progress"] == 1.0
        assert listed[running["id"]]["kind"] == "debug-sleep" and listed[running["id"]]["status"] in (
            "queued",
            "running",
        )
        assert set(listed[done["id"]]) == {"id", "kind", "status", "progress", "created_at"}
    finally:
        client.delete(running["url"])
    wait_idle(client)


def test_compare_job_queues_and_cancels(client):
    blockers = [client.post("/api/jobs/debug/sleep?seconds=30").json() for _ in range(2)]
    try:
        r = client.post("/api/jobs/compare", json={"track": "monza", "distance_m": 50.0})
        assert r.status_code == 202 and r.json()["kind"] == "compare"
        assert client.delete(r.json()["url"]).json()["status"] == "cancelled"
    finally:
        for b in blockers:
            client.delete(b["url"])
    wait_idle(client)
