"""What a hostile or careless client found (issue 13 item 6), one test per finding, on the API
layer: the numerics are stand-ins (``fake_sampler``) unless the physics decides the answer."""

from __future__ import annotations

import asyncio
import json
import logging
import math
import os
import time

import httpx
import numpy as np
import pytest
from _api_client import fake_sampler, field_errors, make_app
from fastapi.testclient import TestClient
from starlette.websockets import WebSocketDisconnect

from nearlimits.server.app import create_app
from nearlimits.server.settings import Settings


def circle_csv(radius_m: float, n: int, w: float = 5.0) -> str:
    t = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    return "\n".join(f"{radius_m * math.cos(a):.3f},{radius_m * math.sin(a):.3f},{w},{w}" for a in t) + "\n"


def upload(client, text: str, **headers):
    return client.post("/api/tracks", files={"file": ("t.csv", text.encode(), "text/csv")}, headers=headers)


@pytest.fixture()
def client(tmp_path):
    with TestClient(make_app(tmp_path, functions={"sampler": fake_sampler})) as c:
        yield c


# ------------------------------------------------------------------ track uploads
def test_a_dozen_points_on_a_50_km_circle_is_refused_before_resampling(client, monkeypatch):
    import nearlimits.core.track as core_track

    parsed = []
    monkeypatch.setattr(core_track, "parse_tum_csv", lambda *a, **k: parsed.append(a) or pytest.fail("resampled"))
    text = circle_csv(50_000.0, 12)
    assert len(text) < 400  # the 390-byte upload that became 3 x 10^5 points
    r = upload(client, text)
    assert r.status_code == 422 and not parsed  # refused from the raw extent, the core never saw it
    msg = field_errors(r)["file"]
    perimeter_m = 2 * 12 * 50_000.0 * math.sin(math.pi / 12)  # the closed 12-gon, as uploaded
    assert "30000 m" in msg and "NEARLIMITS_MAX_TRACK_LENGTH_M" in msg and f"got {perimeter_m:.0f} m" in msg


def test_point_count_is_bounded_as_uploaded_and_after_resampling(tmp_path):
    with TestClient(make_app(tmp_path, max_track_points=300)) as c:
        r = upload(c, circle_csv(100.0, 400))
        assert r.status_code == 422 and "at most 300 points" in field_errors(r)["file"]
        # 200 points on a 500 m radius: 3.1 km of centreline resamples to more than 300 points.
        r = upload(c, circle_csv(500.0, 200))
        assert r.status_code == 422 and "resamples to" in field_errors(r)["file"]
        assert upload(c, circle_csv(40.0, 200)).status_code == 201  # 251 m: within both bounds


def test_uploaded_track_can_be_deleted_and_shipped_ones_cannot(client):
    track_id = upload(client, circle_csv(100.0, 200)).json()["id"]
    assert client.delete(f"/api/tracks/{track_id}").status_code == 204
    assert client.get(f"/api/tracks/{track_id}").status_code == 404
    assert track_id not in {t["id"] for t in client.get("/api/tracks").json()}
    r = client.delete("/api/tracks/spielberg")
    assert r.status_code == 422 and "shipped" in field_errors(r)["track"]
    assert client.get("/api/tracks/spielberg").status_code == 200


def test_uploads_cannot_fill_the_disk(client):
    client.app.state.runtime.tracks.max_uploads = 2
    first = [upload(client, circle_csv(100.0 + k, 100)).status_code for k in range(2)]
    r = upload(client, circle_csv(130.0, 100))
    assert first == [201, 201] and r.status_code == 507 and "limit 2" in field_errors(r)["file"]
    client.delete(f"/api/tracks/{client.get('/api/tracks').json()[-1]['id']}")
    assert upload(client, circle_csv(130.0, 100)).status_code == 201  # room again after a delete


def test_parsed_tracks_are_an_lru_keyed_by_content(tmp_path):
    from nearlimits.storage.tracks import PARSED_CACHE_ENTRIES, TrackStore

    store = TrackStore(tmp_path)
    ids = [store.add(circle_csv(60.0 + k, 100), "ring")[0] for k in range(PARSED_CACHE_ENTRIES + 4)]
    for i in ids:
        store.load(i)
    assert len(store._parsed) == PARSED_CACHE_ENTRIES
    twin = store.add(circle_csv(60.0, 100), "ring")[0]  # the same bytes as the first upload
    assert store.load(twin) is store.load(ids[0])


def test_symlinks_in_the_upload_folder_are_not_followed(client, tmp_path):
    outside = tmp_path / "outside.csv"
    outside.write_text(circle_csv(80.0, 100))
    uploads = tmp_path / "tracks"
    uploads.mkdir(exist_ok=True)
    os.symlink(outside, uploads / "u-0123456789ab.csv")
    assert "u-0123456789ab" not in {t["id"] for t in client.get("/api/tracks").json()}
    assert client.get("/api/tracks/u-0123456789ab").status_code == 404


def test_one_unreadable_upload_does_not_fail_the_list(client, tmp_path):
    good = upload(client, circle_csv(100.0, 200)).json()["id"]
    (tmp_path / "tracks" / "u-00000000dead.csv").write_bytes(b"\xff\xfe not a csv \x00")
    r = client.get("/api/tracks")
    assert r.status_code == 200
    rows = {t["id"]: t for t in r.json()}
    assert rows["u-00000000dead"]["length_m"] is None
    assert rows[good]["length_m"] == pytest.approx(2 * math.pi * 100.0, rel=1e-3)
    assert rows["spielberg"]["length_m"] > 4000.0
    assert client.get("/api/tracks/u-00000000dead").status_code == 422


def test_listing_reads_each_metadata_file_once(client, monkeypatch):
    for k in range(5):
        upload(client, circle_csv(90.0 + k, 100))
    client.get("/api/tracks")
    reads = []
    real = json.loads
    monkeypatch.setattr("nearlimits.storage.tracks.json.loads", lambda s, *a, **k: reads.append(1) or real(s))
    r = client.get("/api/tracks")
    monkeypatch.undo()  # json.loads is the json module's: the response is parsed after this
    assert r.status_code == 200 and len(r.json()) >= 5
    assert reads == []


def test_a_large_track_answer_is_built_off_the_event_loop(tmp_path, monkeypatch):
    """While one client's large track detail is encoded (made slow here: 1 s), health answers at once."""
    from nearlimits.server.routers import tracks as tracks_router

    real = tracks_router._detail
    monkeypatch.setattr(tracks_router, "_detail", lambda *a: (time.sleep(1.0), real(*a))[1])
    app = make_app(tmp_path)

    async def scenario():
        transport = httpx.ASGITransport(app=app)
        async with httpx.AsyncClient(transport=transport, base_url="http://testserver") as c:
            slow = asyncio.ensure_future(c.get("/api/tracks/spielberg"))
            await asyncio.sleep(0.2)  # the slow answer is being built
            health = await c.get("/api/health")
            overtaken = not slow.done()  # on a blocked loop health would wait for the detail
            return (await slow).status_code, health.status_code, overtaken

    with TestClient(app):  # the lifespan (runtime started)
        detail, health, overtaken = asyncio.run(scenario())
    assert detail == 200 and health == 200 and overtaken


def test_cross_site_upload_is_refused_and_curl_is_not(client):
    text = circle_csv(100.0, 200)
    r = upload(client, text, origin="http://evil.example")
    assert r.status_code == 403 and "cross-site" in field_errors(r)["origin"]
    assert upload(client, text, **{"sec-fetch-site": "cross-site"}).status_code == 403
    assert upload(client, text, origin="http://testserver").status_code == 201  # this server's own page
    assert upload(client, text).status_code == 201  # curl: no Origin, no Sec-Fetch-Site


# ------------------------------------------------------------------ bodies, errors, hosts
def test_body_size_is_limited_before_parsing(tmp_path):
    with TestClient(make_app(tmp_path, max_body_bytes=20_000)) as c:
        big = json.dumps({"vx": 10.0, "vehicle": {"name": "x" * 50_000}})
        r = c.post("/api/envelope", content=big, headers={"content-type": "application/json"})
        assert r.status_code == 413 and "20000 bytes" in field_errors(r)["body"]

        def chunks():  # no Content-Length: counted as it streams
            for _ in range(10):
                yield b" " * 5_000

        r = c.post("/api/envelope", content=chunks(), headers={"content-type": "application/json"})
        assert r.status_code == 413 and "NEARLIMITS_MAX_BODY_BYTES" in field_errors(r)["body"]
        assert c.get("/api/health").status_code == 200


def test_error_messages_do_not_echo_a_huge_input(client):
    r = client.post("/api/envelope", json={"vx": 10.0, "samples": 100, "vehicle": "p" * 1_000_000})
    assert r.status_code == 422 and len(r.content) < 1_000
    assert "characters cut" in field_errors(r)["vehicle"]


def test_a_500_is_logged_once_in_the_api_shape(tmp_path, caplog):
    with TestClient(make_app(tmp_path), raise_server_exceptions=False) as c:
        with caplog.at_level(logging.ERROR):
            r = c.get("/api/jobs/debug/raise")
        assert r.status_code == 500 and "RuntimeError" in field_errors(r)[None]
        assert sum("deliberate error" in (rec.exc_text or str(rec.exc_info)) for rec in caplog.records) == 1
        assert c.get("/api/health").status_code == 200


def test_unknown_host_is_refused(tmp_path):
    settings = Settings(enable_viewer=False, data_dir=tmp_path, host="127.0.0.1")
    with TestClient(create_app(settings), base_url="http://localhost:8000") as c:
        assert c.get("/api/health").status_code == 200
        r = c.get("/api/health", headers={"host": "rebound.evil.example:8000"})
        assert r.status_code == 400 and "NEARLIMITS_ALLOWED_HOSTS" in field_errors(r)["host"]
        assert c.get("/api/health", headers={"host": "127.0.0.1:8000"}).status_code == 200


def test_websocket_from_another_origin_is_closed(client):
    with pytest.raises(WebSocketDisconnect) as err:
        with client.websocket_connect("/viewer", headers={"origin": "http://evil.example"}) as ws:
            ws.receive_text()
    assert err.value.code == 1008


# ------------------------------------------------------------------ request cost, schema bounds agree with core
@pytest.mark.parametrize(
    "tire, field", [({"pKx1": 2.151e7}, "vehicle.tire.pKx1"), ({"pKx3": 1000.0}, "vehicle.tire.pKx3")]
)
@pytest.mark.parametrize("route", ["/api/envelope", "/api/vehicles/validate"])
def test_tire_coefficients_out_of_physical_range_are_422_at_once(client, tire, field, route):
    """The coefficients that ran both cores for minutes (pKx1) or gave a 500 (pKx3) are refused."""
    body = {"vx": 0.5, "samples": 10, "vehicle": {"tire": tire}} if route == "/api/envelope" else {"tire": tire}
    r = client.post(route, json=body)
    assert r.status_code == 422 and field in field_errors(r)


def test_fit_needs_three_speeds(client):
    r = client.post("/api/approximation/fit", json={"samples": 200, "speeds": 2})
    assert r.status_code == 422 and "speeds" in field_errors(r)


@pytest.mark.parametrize("hz, ok", [(3.0, False), (7.0, False), (8.0, True), (20.0, True), (12.5, True)])
def test_replan_rate_must_divide_the_plant_rate(client, hz, ok):
    r = client.post("/api/jobs/drive", json={"replan_hz": hz, "distance_m": 10.0})
    if ok:
        assert r.status_code == 202, r.text
        client.delete(r.json()["url"])
    else:
        assert r.status_code == 422 and "1000 Hz" in field_errors(r)["replan_hz"]


# ------------------------------------------------------------------ the viewer's GUI values
@pytest.mark.parametrize(
    "value, expected",
    [(1e9, 100_000.0), (-5.0, 2_000.0), (float("nan"), 2_000.0), ("junk", 2_000.0), (7_100.0, 8_000.0)],
)
def test_viewer_slider_values_from_a_client_are_clamped_to_the_slider(value, expected):
    """A browser can send any value for a slider: the panel reads it within the slider's range and step."""
    from types import SimpleNamespace

    from nearlimits.web.envelope_view import clamped

    samples = SimpleNamespace(min=2_000, max=100_000, step=2_000, value=value)
    assert clamped(samples) == expected
