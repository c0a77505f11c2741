"""Race lines as an API job: POST /api/jobs/raceline computes the same line as ``nearlimits
raceline`` (the same service function), its TUM CSV downloads from GET /api/racelines/{id}.csv and
reads back with storage.trajectory, and the line is physical (inside the track with the car's
width and margin, faster than the centreline, its lateral acceleration within the friction-scaled
limit). Also: the finished line joins the Runtime's registry the viewer draws from.

A synthetic egg-shaped circuit (about 800 m) keeps the minimum-curvature QP under a second.
Cost: about 10 s.
"""

from __future__ import annotations

import json
import threading
import time

import numpy as np
import pytest
from _api_client import field_errors, make_app
from fastapi.testclient import TestClient

from nearlimits.core.approximation import paper_approximation
from nearlimits.core.raceline import line_half_width
from nearlimits.core.vehicle import berline
from nearlimits.storage import load_track
from nearlimits.storage.trajectory import parse_race_trajectory


def egg_csv(path):
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    x, y = 150 * np.cos(t), 80 * np.sin(t) * (1 + 0.3 * np.cos(2 * t))
    rows = [f"{a:.6f},{b:.6f},5.0,5.0" for a, b in zip(x, y, strict=True)]
    path.write_text("# x_m,y_m,w_tr_right_m,w_tr_left_m\n" + "\n".join(rows) + "\n")
    return path


@pytest.fixture()
def client(tmp_path):
    with TestClient(make_app(tmp_path), base_url="http://localhost") as c:
        yield c


def _finished(client, job_id, timeout_s=120.0):
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        body = client.get(f"/api/jobs/{job_id}").json()
        if body["status"] not in ("queued", "running"):
            return body
        time.sleep(0.05)
    raise AssertionError(f"job {job_id} did not finish in {timeout_s} s")


def _cli(tmp_path, track_file, out, mu):
    import typer
    from typer.testing import CliRunner

    from nearlimits.server.commands import raceline as raceline_command

    app = typer.Typer()

    @app.callback()
    def _root() -> None:
        """test app"""

    raceline_command.register(app)
    res = CliRunner().invoke(app, ["raceline", "--track", str(track_file), "--mu", str(mu), "--out", str(out)])
    assert res.exit_code == 0, res.output
    return json.loads(out.with_suffix(".json").read_text())


def test_raceline_job_is_the_command_line_s_line_and_its_csv_reads_back(client, tmp_path):
    track_file = egg_csv(tmp_path / "egg.csv")
    up = client.post("/api/tracks", files={"file": ("egg.csv", track_file.read_bytes(), "text/csv")})
    assert up.status_code == 201, up.text
    track_id = up.json()["id"]
    r = client.post("/api/jobs/raceline", json={"track": track_id, "method": "mincurv", "mu": 0.8})
    assert r.status_code == 202, r.text
    job = _finished(client, r.json()["id"])
    assert job["status"] == "succeeded", job["error"]
    res = job["result"]
    assert res["method"] == "mincurv" and res["mu"] == 0.8 and res["track_id"] == track_id

    # the command line, same file and inputs: the same line and lap
    summary = _cli(tmp_path, track_file, tmp_path / "cli" / "traj_race_cl.csv", 0.8)
    assert res["lap_time_s"] == pytest.approx(summary["lap_time_s"], rel=1e-9)
    assert np.allclose(res["points"]["v_mps"], summary["profile"]["v_mps"], rtol=1e-9)

    # the CSV download reads back as the job's profile; its own lap time is the job's
    csv = client.get(f"/api/racelines/{job['id']}.csv")
    assert csv.status_code == 200 and csv.headers["content-type"].startswith("text/csv")
    assert "attachment" in csv.headers["content-disposition"]
    traj = parse_race_trajectory(csv.text, "download")
    assert np.allclose(traj.x_m, res["points"]["x_m"], rtol=0, atol=1e-12)
    assert np.allclose(traj.psi_rad, res["points"]["psi_rad"], atol=1e-9)  # ENU after the north-zero file
    ds = np.diff(np.append(traj.s_m, traj.length_m))
    lap = np.sum(2 * ds / (traj.vx_mps + np.roll(traj.vx_mps, -1)))
    assert lap == pytest.approx(res["lap_time_s"], rel=1e-9)

    # physics: inside the track with the car's half width and margin, faster than the centreline,
    # no lateral acceleration above the approximation's beta scaled to mu = 0.8
    track = load_track(track_file)
    half = line_half_width(berline(), 0.15)
    n = np.asarray(res["points"]["n_m"])
    assert np.all(n <= track.width_left(res["points"]["track_s_m"]) - half + 1e-9)
    assert np.all(-n <= track.width_right(res["points"]["track_s_m"]) - half + 1e-9)
    assert res["lap_time_s"] < res["centreline_lap_time_s"]
    assert np.max(np.abs(res["points"]["ay_mps2"])) <= 0.8 * paper_approximation().beta_mps2 + 1e-9

    # the viewer's registry holds the finished line
    runtime = client.app.state.runtime
    entry = runtime.racelines.for_job(job["id"])
    assert entry is not None and entry.kind == "raceline" and entry.track is not None
    assert entry.result["lap_time_s"] == res["lap_time_s"]


def test_raceline_request_errors_name_the_field(client):
    r = client.post("/api/jobs/raceline", json={"method": "fastest"})
    assert r.status_code == 422 and "method" in field_errors(r)
    r = client.post("/api/jobs/raceline", json={"mu": 3.0})
    assert r.status_code == 422 and "mu" in field_errors(r)
    r = client.post("/api/jobs/raceline", json={"drive_curve": "sometimes"})
    assert r.status_code == 422 and "drive_curve" in field_errors(r)
    r = client.post("/api/jobs/raceline", json={"track": "nowhere"})
    assert r.status_code == 404 and "track" in field_errors(r)
    r = client.get(f"/api/racelines/{'0' * 32}.csv")
    assert r.status_code == 404 and "id" in field_errors(r)


def test_a_cancelled_raceline_job_stops_between_stages_and_keeps_nothing(tmp_path):
    app = make_app(tmp_path)
    started = threading.Event()

    def endless(inputs, ctx):  # compute_line's signature; a stage that never ends by itself
        started.set()
        while True:
            time.sleep(0.01)
            ctx.progress(0.5)  # raises Cancelled once the job is cancelled

    runtime = app.state.runtime
    runtime.racelines.line_function = endless
    with TestClient(app, base_url="http://localhost") as client:
        job_id = client.post("/api/jobs/raceline", json={"track": "spielberg"}).json()["id"]
        assert started.wait(30.0)
        assert client.delete(f"/api/jobs/{job_id}").status_code == 200
        assert _finished(client, job_id, 10.0)["status"] == "cancelled"
        assert runtime.racelines.entries() == []
        r = client.get(f"/api/racelines/{job_id}.csv")
        assert r.status_code == 409 and "cancelled" in field_errors(r)["id"]
