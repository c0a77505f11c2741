"""Approximation routes: the paper's constants, quality figures of an approximation, fit jobs."""

from __future__ import annotations

import time

import pytest
from _api_client import SMALL, field_errors, make_app
from fastapi.testclient import TestClient

from nearlimits.core.approximation import paper_approximation

QUALITY = {"vx": 20.0, "samples": SMALL, "seed": 0}


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    with TestClient(make_app(tmp_path_factory.mktemp("approx"))) as c:
        yield c


def test_paper_constants_are_the_papers(client):
    p = client.get("/api/approximation/paper").json()
    assert p == paper_approximation().to_dict()
    assert (p["alpha"], p["beta"]) == (9.4, 9.0)
    assert p["ax_max"] == [4.3, -0.009]


def test_paper_approximation_covers_most_samples_a_shrunken_one_does_not(client):
    paper = client.post("/api/approximation/quality", json=QUALITY)
    assert paper.status_code == 200, paper.text
    q = paper.json()
    assert q["coverage"] > 0.95
    small = paper_approximation().to_dict() | {"alpha": 2.0, "beta": 2.0, "source": "shrunk"}
    s = client.post("/api/approximation/quality", json={**QUALITY, "approximation": small}).json()
    # A 2 m/s^2 ellipse cannot contain braking at -9 m/s^2 or cornering at 5 m/s^2.
    assert s["coverage"] < 0.5 * q["coverage"]
    again = client.post("/api/approximation/quality", json=QUALITY).json()
    assert again["cached"] is True and again["coverage"] == q["coverage"]


@pytest.mark.parametrize(
    "change, field",
    [
        ({"b": [15.3, 15.3, 9.9, 9.9, 5.1, -5.1]}, "approximation.b"),
        ({"A": [[1.0, 2.0]]}, "approximation.A"),
        ({"alpha": 0.0}, "approximation.alpha"),
        ({"ax_min": [5.0], "ax_max": [1.0]}, "approximation.ax_min_coeffs"),
    ],
)
def test_malformed_approximation_is_422_naming_the_field(client, change, field):
    approx = paper_approximation().to_dict() | change
    r = client.post("/api/approximation/quality", json={**QUALITY, "approximation": approx})
    assert r.status_code == 422, r.text
    assert any(k.startswith(field.split("_coeffs")[0]) for k in field_errors(r)), field_errors(r)


@pytest.mark.parametrize(
    "body, field",
    [
        ({"v_min": 30.0, "v_max": 10.0}, "v_max"),
        ({"speeds": 1}, "speeds"),
        ({"samples": 10**7}, "samples"),
        ({"samples": 50_000}, "samples"),
    ],
)
def test_fit_bounds(client, body, field):
    r = client.post("/api/approximation/fit", json=body)
    assert r.status_code == 422 and field in field_errors(r)


def test_fit_runs_as_a_job_and_a_queued_one_is_cancelled_before_it_starts(client):
    # Occupy both workers so that the fit waits in the queue (a real fit takes minutes).
    blockers = [client.post("/api/jobs/debug/sleep?seconds=30").json() for _ in range(2)]
    try:
        r = client.post("/api/approximation/fit", json={"samples": 200, "speeds": 3})
        assert r.status_code == 202, r.text
        job = r.json()
        assert job["kind"] == "fit" and job["url"] == f"/api/jobs/{job['id']}"
        assert client.get(job["url"]).json()["status"] == "queued"
        assert client.delete(job["url"]).json()["status"] == "cancelled"
    finally:
        for b in blockers:
            client.delete(b["url"])
    deadline = time.monotonic() + 10
    while client.get("/api/health").json()["jobs_running"] and time.monotonic() < deadline:
        time.sleep(0.05)
    status = client.get(job["url"]).json()
    assert status["status"] == "cancelled" and status["started_at"] is None
