"""Bounded work per client (issue 13 item 4) through the API: who a client is, 429 naming the
limit, the up-front cost refusal (413) and the job it advises, the wall-time cap (408)."""

from __future__ import annotations

import time

import pytest
from _api_client import fake_sampler, field_errors, make_app
from fastapi.testclient import TestClient

from nearlimits.core import preset
from nearlimits.core.envelope import sampling_substeps

_SLOW_DONE = []
"""Set by _slow_sampler when it runs to its end (it must not: the cap stops it)."""


def _slow_sampler(vehicle, vx_mps, progress=None, **kw):
    """Reports progress every 10 ms for 30 s unless stopped (cancellation reaches it)."""
    for k in range(3000):
        time.sleep(0.01)
        if progress is not None:
            progress(k / 3000)
    _SLOW_DONE.append(True)
    return fake_sampler(vehicle, vx_mps, **kw)


def _sleep(client, xff=None):
    return client.post("/api/jobs/debug/sleep?seconds=20", headers={"x-forwarded-for": xff} if xff else {})


def _cancel_all(client):
    for job in client.get("/api/jobs").json():
        client.delete(f"/api/jobs/{job['id']}")


def test_jobs_per_client_behind_a_trusted_proxy(tmp_path):
    app = make_app(tmp_path, trust_forwarded_for=True, max_jobs_per_client=2, max_pending_jobs=8)
    with TestClient(app) as c:
        try:
            assert [_sleep(c, "203.0.113.5").status_code for _ in range(2)] == [202, 202]
            r = _sleep(c, "203.0.113.5")
            assert r.status_code == 429 and r.headers["retry-after"]
            msg = field_errors(r)["max_jobs_per_client"]
            assert "client 203.0.113.5" in msg and "limit 2 per client" in msg
            assert "NEARLIMITS_MAX_JOBS_PER_CLIENT" in msg
            # The proxy appends the real address last: what the client wrote before it is not trusted.
            assert _sleep(c, "203.0.113.5, 198.51.100.7").status_code == 202
        finally:
            _cancel_all(c)


def test_forwarded_for_is_ignored_unless_trusted(tmp_path):
    with TestClient(make_app(tmp_path, max_jobs_per_client=1, max_pending_jobs=8)) as c:
        try:
            assert _sleep(c, "192.0.2.1").status_code == 202
            assert _sleep(c, "192.0.2.2").status_code == 429  # the same socket peer, whatever it claims
        finally:
            _cancel_all(c)


def test_an_envelope_estimated_beyond_the_cap_is_refused_up_front_and_runs_as_a_job(tmp_path):
    # 20 000 float64 samples from 0.5 m/s: samples x 100 steps x the sampler's sub-steps there,
    # at the documented throughput, is far beyond a 5 s cap.
    body = {"vx": 0.5, "samples": 20_000, "precision": "float64", "include_points": False}
    vehicle = preset("berline")
    assert sampling_substeps(vehicle, 0.5, 0.1, 1e-3) >= 4  # slow conditions need more sub-steps
    calls = []

    def counting_sampler(*args, **kw):
        calls.append(kw.get("n_samples"))
        return fake_sampler(*args, **kw)

    with TestClient(make_app(tmp_path, functions={"sampler": counting_sampler}, request_timeout_s=5.0)) as c:
        r = c.post("/api/envelope", json=body)
        assert r.status_code == 413 and calls == []  # refused before any sampling started
        msg = field_errors(r)["samples"]
        assert "5 s cap per request (NEARLIMITS_REQUEST_TIMEOUT_S)" in msg and "POST /api/jobs/envelope" in msg
        # The same cloud at 20 m/s (one sub-step) fits the cap; smaller requests are not refused.
        assert c.post("/api/envelope", json={**body, "vx": 20.0, "samples": 2_000}).status_code == 200
        assert calls == [2_000]  # (the counter sees the sampler when it does run)
        job = c.post("/api/jobs/envelope", json=body)
        assert job.status_code == 202
        for _ in range(200):
            s = c.get(job.json()["url"]).json()
            if s["status"] == "succeeded":
                break
            time.sleep(0.02)
        assert s["status"] == "succeeded" and s["result"]["summary"]["n"] == 20_000


def test_a_request_past_the_wall_time_cap_answers_408(tmp_path):
    app = make_app(tmp_path, functions={"sampler": _slow_sampler}, request_timeout_s=0.5)
    with TestClient(app) as c:
        r = c.post("/api/envelope", json={"vx": 20.0, "samples": 100})
        assert r.status_code == 408 and not _SLOW_DONE  # answered at the cap, not after the 30 s of work
        assert "0.5 s cap per request (NEARLIMITS_REQUEST_TIMEOUT_S)" in field_errors(r)[None]
        for _ in range(200):
            if c.get("/api/health").json()["active_requests"] == 0:
                break
            time.sleep(0.02)
        assert c.get("/api/health").json()["active_requests"] == 0  # the work stopped too


@pytest.mark.parametrize("route", ["/api/approximation/quality", "/api/envelope"])
def test_the_vehicle_name_is_a_label_not_part_of_the_cache_key(tmp_path, route):
    with TestClient(make_app(tmp_path, functions={"sampler": fake_sampler})) as c:
        body = {"vx": 20.0, "samples": 200, "vehicle": {"name": "first", "mass_kg": 1700.0}}
        a = c.post(route, json=body).json()
        b = c.post(route, json={**body, "vehicle": {"name": "second", "mass_kg": 1700.0}}).json()
        cached = b["cached"] if "cached" in b else b["summary"]["cached"]
        assert (a["vehicle"], b["vehicle"]) == ("first", "second") and cached is True
