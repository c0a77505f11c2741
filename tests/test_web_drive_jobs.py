"""The viewer on the services: its Drive button is a job of the Runtime's manager (listed by
GET /api/jobs, cancellable, refused with the API's 429 message when the queue is full), a drive
finished through the API appears in the viewer's replay list with the track it drove, and an
uploaded circuit is offered in the viewer's track list.

A real Runtime and API; the closed loop is a stand-in (a circle driven at constant speed) so a
drive takes milliseconds. Cost: about 5 s.
"""

from __future__ import annotations

import threading

import numpy as np
import pytest
from _api_client import make_app
from _web_fakes import circle_replay, wait_until
from fastapi.testclient import TestClient

from nearlimits.storage import data_path
from nearlimits.web.circuit_view import CircuitPanel
from nearlimits.web.replays import ReplayStore

R, V = 40.0, 12.0


class FakeClosedLoop:
    """closed_loop.drive's signature; each call waits for ``release`` (or its cancel) then returns a
    circle driven at V on a circle of radius R, tagged with the track's name."""

    def __init__(self):
        self.release = threading.Event()
        self.calls = []

    def __call__(self, track, planner="2di", progress=None, cancel=None, max_time_s=None, **_):
        self.calls.append((track.name, planner, max_time_s))
        progress(0.5)
        while not self.release.wait(0.01):
            if cancel():
                break
        replay = dict(circle_replay(R, V, duration_s=5.0, planner=planner), track=track.name)

        class Result:
            metrics = {"planner": planner, "distance_m": V * 5.0}

        Result.replay = replay
        return Result()


@pytest.fixture()
def served(tmp_path):
    fake = FakeClosedLoop()
    app = make_app(tmp_path, functions={"closed_loop": fake}, max_pending_jobs=1)
    with TestClient(app) as client:
        yield client, app.state.runtime, fake


def _panel(viser_server, runtime, root):
    store = ReplayStore(runtime.replays, track_loader=runtime.tracks.resolve)
    return CircuitPanel(viser_server.gui, viser_server.scene, store, runtime=runtime, root=root), store


def _listed(client) -> dict:
    return {j["id"]: j for j in client.get("/api/jobs").json()}


def test_drive_button_is_a_job_the_api_lists_and_its_replay_is_shown(served, viser_server):
    client, runtime, fake = served
    panel, store = _panel(viser_server, runtime, "/test_drive_a")
    try:
        panel.planner.value = "kinematic"
        panel.drive_time.value = 15.0
        job = panel.drive()  # what the button's on_click runs
        assert job is not None and panel.drive_button.disabled
        assert wait_until(lambda: _listed(client).get(job.id, {}).get("status") == "running")
        listed = _listed(client)[job.id]
        assert listed["kind"] == "drive" and listed["progress"] == 0.5
        # The queue holds one unfinished job on this server: a second click gets the API's 429 message.
        assert (
            panel.drive() is None and "jobs:" in panel.drive_status.content and "limit 1" in panel.drive_status.content
        )
        assert client.post("/api/jobs/drive", json={"distance_m": 50.0}).status_code == 429
        fake.release.set()
        assert wait_until(lambda: client.get(f"/api/jobs/{job.id}").json()["status"] == "succeeded")
        assert fake.calls == [("Spielberg", "kinematic", 15.0)]
        name = "kinematic on Spielberg, 15 s"
        assert wait_until(lambda: panel.replay_a.value == name and not panel.drive_button.disabled)
        assert name in store.names() and [e.name for e in runtime.replays.for_job(job.id)] == [name]
        # The replay plays what the job drove: a circle at V has a_y = V^2 / R.
        assert np.median(store.get(name).ay_mps2) == pytest.approx(V**2 / R, rel=1e-6)
        assert store.track_of(store.get(name)) is runtime.tracks.load("spielberg")
    finally:
        panel.close()
        panel.join()
        store.close()


def test_a_drive_from_the_viewer_is_cancelled_through_the_api(served, viser_server):
    client, runtime, fake = served
    panel, store = _panel(viser_server, runtime, "/test_drive_b")
    try:
        panel.planner.value = "both"
        job = panel.drive()
        assert job.kind == "compare"
        assert wait_until(lambda: job.status == "running")
        assert client.delete(f"/api/jobs/{job.id}").json()["status"] in ("running", "cancelled")
        assert wait_until(lambda: panel.drive_status.content == "Drive cancelled.")
        assert job.status == "cancelled" and runtime.replays.for_job(job.id) == []
    finally:
        panel.close()
        panel.join()
        store.close()


def test_a_drive_finished_through_the_api_appears_in_the_viewer(served, viser_server):
    client, runtime, fake = served
    panel, store = _panel(viser_server, runtime, "/test_drive_c")
    try:
        fake.release.set()
        r = client.post("/api/jobs/drive", json={"track": "monza", "planner": "2di", "distance_m": 60.0})
        assert r.status_code == 202
        assert wait_until(lambda: client.get(r.json()["url"]).json()["status"] == "succeeded")
        name = "2di on Monza"
        assert wait_until(lambda: name in panel.replay_a.options)
        assert store.track_of(store.get(name)).name == "Monza"
        # A tab opened later finds it too (the registry is the Runtime's, not the tab's).
        later, later_store = _panel(viser_server, runtime, "/test_drive_d")
        try:
            assert name in later.replay_a.options
        finally:
            later.close()
            later.join()
            later_store.close()
    finally:
        panel.close()
        panel.join()
        store.close()


def test_an_uploaded_track_is_offered_in_the_viewer(served, viser_server):
    client, runtime, fake = served
    panel, store = _panel(viser_server, runtime, "/test_drive_e")
    try:
        csv = data_path("tracks", "Monza.csv").read_text(encoding="utf-8")
        r = client.post("/api/tracks", files={"file": ("mine.csv", csv, "text/csv")}, data={"name": "My Monza"})
        assert r.status_code == 201, r.text
        label = f"My Monza (uploaded, {r.json()['id']})"
        assert label in panel.track.options
        fake.release.set()
        panel.track.value = label
        panel.planner.value = "2DI"
        job = panel.drive()
        assert wait_until(lambda: job.status == "succeeded")
        assert fake.calls[-1][0] == "My Monza"
    finally:
        panel.close()
        panel.join()
        store.close()
