"""Track routes: shipped circuits, detail geometry, uploads (validation, size, safe storage)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _api_client import field_errors, make_app
from fastapi.testclient import TestClient


def circle_csv(radius_m=100.0, n=200, w_right=5.0, w_left=4.0) -> str:
    t = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    rows = [f"{radius_m * math.cos(a):.6f},{radius_m * math.sin(a):.6f},{w_right},{w_left}" for a in t]
    return "# x_m,y_m,w_tr_right_m,w_tr_left_m\n" + "\n".join(rows) + "\n"


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("tracks")


@pytest.fixture(scope="module")
def client(data_dir):
    with TestClient(make_app(data_dir)) as c:
        yield c


def test_lists_the_five_shipped_circuits_with_their_real_lengths(client):
    tracks = {t["id"]: t for t in client.get("/api/tracks").json()}
    assert {"spielberg", "monza", "silverstone", "budapest", "zandvoort"} <= set(tracks)
    # Published lap lengths: Red Bull Ring 4.318 km, Monza 5.793 km (within the centreline's 2 %).
    assert tracks["spielberg"]["length_m"] == pytest.approx(4318.0, rel=0.02)
    assert tracks["monza"]["length_m"] == pytest.approx(5793.0, rel=0.02)
    assert all(t["source"] == "shipped" for t in tracks.values())


def test_track_detail_edges_sit_at_the_stated_widths(client):
    d = client.get("/api/tracks/spielberg").json()
    x, y = np.asarray(d["x_m"]), np.asarray(d["y_m"])
    left, right = np.asarray(d["left_edge"]), np.asarray(d["right_edge"])
    assert len(x) == d["n_points"] == len(left) == len(right)
    np.testing.assert_allclose(np.hypot(left[:, 0] - x, left[:, 1] - y), d["w_left_m"], rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(np.hypot(right[:, 0] - x, right[:, 1] - y), d["w_right_m"], rtol=1e-6, atol=1e-6)
    assert d["s_m"][0] == 0.0 and d["s_m"][-1] < d["length_m"]
    # how near the inside edge comes to the Frenet frame's singularity: Remus
    assert 0.6 < d["frenet_pinch"] < 0.75 and 1380.0 < d["frenet_pinch_s_m"] < 1420.0


@pytest.mark.parametrize("track_id, status", [("nowhere", 404), ("..%2F..%2Fetc%2Fpasswd", 422), ("UPPER", 422)])
def test_unknown_or_unsafe_track_ids(client, track_id, status):
    r = client.get(f"/api/tracks/{track_id}")
    assert r.status_code in (status, 404), r.text
    assert r.status_code != 200


def test_upload_is_validated_stored_under_a_server_name_and_listed(client, data_dir):
    files = {"file": ("../../../../tmp/evil.csv", circle_csv(), "text/csv")}
    r = client.post("/api/tracks", files=files, data={"name": "Ring 100"})
    assert r.status_code == 201, r.text
    d = r.json()
    assert d["source"] == "uploaded" and d["name"] == "Ring 100"
    # A circle of radius 100 m: the lap is 2 pi 100 m.
    assert d["length_m"] == pytest.approx(2 * math.pi * 100.0, rel=2e-3)
    stored = sorted(p.name for p in (data_dir / "tracks").iterdir())
    assert f"{d['id']}.csv" in stored and not any("evil" in n for n in stored)
    assert d["id"] in {t["id"] for t in client.get("/api/tracks").json()}
    again = client.get(f"/api/tracks/{d['id']}").json()
    assert again["length_m"] == pytest.approx(d["length_m"])


@pytest.mark.parametrize(
    "content, status, words",
    [
        ("x,y\n1,2\n", 422, "column"),
        ("1,2,3,4\n5,6,7,8\n", 422, "too few"),
        (b"\xff\xfe\x00bad", 422, "UTF-8"),
        ("0,0,5,5\n" * 30_000, 413, "200000 bytes"),
    ],
)
def test_bad_uploads_are_rejected_and_not_stored(client, data_dir, content, status, words):
    before = set((data_dir / "tracks").glob("*")) if (data_dir / "tracks").exists() else set()
    r = client.post("/api/tracks", files={"file": ("t.csv", content, "text/csv")})
    assert r.status_code == status, r.text
    assert words in " ".join(field_errors(r).values())
    after = set((data_dir / "tracks").glob("*")) if (data_dir / "tracks").exists() else set()
    assert after == before


def test_upload_without_a_file_is_422(client):
    r = client.post("/api/tracks", data={"name": "x"})
    assert r.status_code == 422 and "file" in field_errors(r)
