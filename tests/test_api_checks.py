"""Trajectory checks as an API job: POST /api/jobs/check judges an uploaded file (its text in a JSON
body) with core.trajectory_verdict and answers the report's JSON and Markdown. Known answer: a
straight at 30 m/s braking at 12 m/s^2 (beyond the berline's 7.3 m/s^2 straight-line braking at
mu = 1) from s = 300 m to 6 m/s is infeasible on braking, in the braking piece only, not on
cornering; the same straight braking at 5 m/s^2 is feasible. Bad files are a 422 naming the line
and column before anything is queued; an oversized one a 413.

Cost: about 5 s (the fast check only: the drive-it check has its own tests in test_trajectory_check).
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from _api_client import field_errors, make_app
from fastapi.testclient import TestClient

V0, V1, S_BRAKE = 30.0, 6.0, 300.0


@pytest.fixture()
def client(tmp_path):
    with TestClient(make_app(tmp_path), base_url="http://localhost") as c:
        yield c


def braking_straight_csv(decel_mps2: float, step_m: float = 1.0) -> str:
    """Time series t_s,x_m,y_m,vx_mps of a straight along +x: V0 until S_BRAKE, braking at
    ``decel_mps2`` to V1, then V1 for 60 m."""
    s_end_brake = S_BRAKE + (V0**2 - V1**2) / (2 * decel_mps2)
    s = np.arange(0.0, s_end_brake + 60.0, step_m)
    v = np.where(s < S_BRAKE, V0, np.sqrt(np.maximum(V0**2 - 2 * decel_mps2 * (s - S_BRAKE), V1**2)))
    t = np.concatenate([[0.0], np.cumsum(2 * np.diff(s) / (v[1:] + v[:-1]))])
    rows = [f"{a:.6f},{b:.6f},0.0,{c:.6f}" for a, b, c in zip(t, s, v, strict=True)]
    return "t_s,x_m,y_m,vx_mps\n" + "\n".join(rows) + "\n"


def _finished(client, job_id, timeout_s=120.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        body = client.get(f"/api/jobs/{job_id}").json()
        if body["status"] not in ("queued", "running"):
            return body
        time.sleep(0.05)
    raise AssertionError(f"job {job_id} did not finish in {timeout_s} s")


def _check(client, text, **options):
    r = client.post("/api/jobs/check", json={"text": text, "filename": "straight.csv", "simulate": False, **options})
    assert r.status_code == 202, r.text
    job = _finished(client, r.json()["id"])
    assert job["status"] == "succeeded", job["error"]
    return job


def test_braking_beyond_the_car_is_infeasible_there_and_only_on_braking(client):
    job = _check(client, braking_straight_csv(12.0))
    rep = job["result"]
    assert rep["feasible"] is False and rep["source"]["format"] == "timeseries"
    assert rep["braking_mps2"] < 12.0  # the car's own straight-line braking at mu = 1
    (seg,) = rep["segments"]
    s_end_brake = S_BRAKE + (V0**2 - V1**2) / (2 * 12.0)
    # the piece over 100 % is the braking piece (the path is smoothed over 8 m at its ends)
    assert abs(seg["start_s_m"] - S_BRAKE) < 10.0 and abs(seg["end_s_m"] - s_end_brake) < 10.0
    assert seg["constraint"] == "braking" and seg["peak_usage"] > 0.9 * 12.0 / rep["braking_mps2"]
    worst = rep["worst_point"]
    assert S_BRAKE - 10.0 < worst["s_m"] < s_end_brake + 10.0
    assert worst["ax_mps2"] == pytest.approx(-12.0, abs=1.0) and abs(worst["ay_mps2"]) < 0.1
    # no cornering asked anywhere: the lateral constraints stay far from their limit
    p = rep["points"]
    assert np.max(np.abs(p["ay_mps2"])) < 0.1
    assert "NOT FEASIBLE" in rep["markdown"]
    assert f"from {seg['start_s_m']:.1f} to {seg['end_s_m']:.1f} m" in rep["markdown"]
    # the viewer's registry holds the checked trajectory
    entry = client.app.state.runtime.racelines.for_job(job["id"])
    assert entry is not None and entry.kind == "check" and entry.result["feasible"] is False


def test_gentle_braking_is_feasible(client):
    rep = _check(client, braking_straight_csv(5.0))["result"]
    assert rep["feasible"] is True and rep["segments"] == [] and rep["max_usage"] < 1.0


def test_bad_files_are_refused_before_queueing(client):
    text = braking_straight_csv(5.0).splitlines()
    text[20] = text[20].replace(",0.0,", ",nope,")
    r = client.post("/api/jobs/check", json={"text": "\n".join(text), "simulate": False})
    assert r.status_code == 422, r.text
    message = " ".join(field_errors(r).values()) + " ".join(str(k) for k in field_errors(r))
    assert "line 21" in message and "y_m" in message
    too_big = "x" * 300_000  # over the test server's 200 kB bound
    r = client.post("/api/jobs/check", json={"text": too_big})
    assert r.status_code == 413, r.text
    assert client.get("/api/jobs").json() == []  # nothing was queued
