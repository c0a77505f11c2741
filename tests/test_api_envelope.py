"""POST /api/envelope: physical facts of the returned cloud, formats, cache, and every 4xx."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from _api_client import SMALL, field_errors, make_app
from fastapi.testclient import TestClient

from nearlimits.core import GRAVITY_MPS2, berline

BASE = {"vx": 20.0, "samples": SMALL, "seed": 3}


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    with TestClient(make_app(tmp_path_factory.mktemp("env"))) as c:
        yield c


@pytest.fixture(scope="module")
def cloud(client):
    r = client.post("/api/envelope", json=BASE)
    assert r.status_code == 200, r.text
    return r.json()


def test_cloud_obeys_the_cars_limits(cloud):
    a = np.asarray(cloud["accelerations"])
    assert a.shape == (SMALL, 3) and np.all(np.isfinite(a))
    car = berline()
    # Driving: at most the front drive torque over the wheel radius (drag only subtracts).
    assert a[:, 0].max() <= 2 * car.torque_front_max_nm / car.wheel_radius_m / car.mass_kg
    # From zero side-slip only the front axle builds lateral force within 0.1 s: well below mu g.
    assert np.abs(a[:, 1]).max() < 0.8 * GRAVITY_MPS2
    # Braking combined with steering reaches beyond the front brakes alone, but not past ~1.1 g.
    assert (
        -1.1 * GRAVITY_MPS2 < a[:, 0].min() < -2 * abs(car.torque_front_min_nm) / car.wheel_radius_m / car.mass_kg * 0.9
    )


def test_summary_and_hull_describe_the_same_points(cloud):
    a = np.asarray(cloud["accelerations"])
    s = cloud["summary"]
    assert s["n"] == SMALL and s["cached"] is False and s["elapsed_s"] > 0
    assert s["ax_range_mps2"] == pytest.approx([a[:, 0].min(), a[:, 0].max()])
    assert s["max_abs_ay_mps2"] == pytest.approx(np.abs(a[:, 1]).max())
    v = np.asarray(cloud["hull"]["vertices"])
    f = np.asarray(cloud["hull"]["faces"])
    assert len(v) >= 4 and f.shape[1] == 3 and f.max() < len(v)
    # Hull vertices are sampled points, and the hull spans the cloud's a_X range.
    dist = np.min(np.linalg.norm(a[None, :, :] - v[:, None, :], axis=2), axis=1)
    assert dist.max() < 1e-9
    assert v[:, 0].min() == pytest.approx(a[:, 0].min()) and v[:, 0].max() == pytest.approx(a[:, 0].max())


def test_lower_friction_shrinks_the_lateral_reach(client, cloud):
    low = client.post("/api/envelope", json={**BASE, "mu": 0.3, "include_points": False}).json()
    assert low["accelerations"] is None
    assert low["summary"]["max_abs_ay_mps2"] < 0.5 * cloud["summary"]["max_abs_ay_mps2"]
    assert low["summary"]["max_abs_ay_mps2"] < 0.3 * GRAVITY_MPS2 * 1.1


def test_identical_request_is_served_from_the_cache(client, cloud):
    again = client.post("/api/envelope", json=BASE).json()
    assert again["summary"]["cached"] is True
    assert again["accelerations"] == cloud["accelerations"]
    # The same vehicle given inline is the same request.
    inline = client.post("/api/envelope", json={**BASE, "vehicle": berline().to_dict()}).json()
    assert inline["summary"]["cached"] is True


def test_seed_changes_the_draw_and_is_reproducible(client, cloud):
    other = client.post("/api/envelope", json={**BASE, "seed": 4}).json()
    assert other["accelerations"] != cloud["accelerations"]
    client.app.state.runtime.cache.clear()
    fresh = client.post("/api/envelope", json=BASE).json()
    assert fresh["summary"]["cached"] is False and fresh["accelerations"] == cloud["accelerations"]


@pytest.mark.parametrize("how", ["query", "accept"])
def test_npz_response_holds_the_same_points(client, cloud, how):
    if how == "query":
        r = client.post("/api/envelope?format=npz", json=BASE)
    else:
        r = client.post("/api/envelope", json=BASE, headers={"accept": "application/octet-stream"})
    assert r.status_code == 200 and r.headers["content-type"] == "application/octet-stream"
    z = np.load(io.BytesIO(r.content), allow_pickle=False)
    assert z["accel"].shape == (SMALL, 3) and z["accel"].dtype == np.float32
    np.testing.assert_allclose(z["accel"], np.asarray(cloud["accelerations"]), rtol=1e-6, atol=1e-6)
    meta = json.loads(str(z["meta_json"]))
    assert meta["vx"] == 20.0 and meta["summary"]["n"] == SMALL
    assert z["controls"].shape == (SMALL, 3) and z["hull_faces"].shape[1] == 3


@pytest.mark.parametrize(
    "body, field, words",
    [
        ({"vx": 20.0, "samples": 10**6}, "samples", "200000"),
        ({"vx": 20.0, "samples": 30_000}, "samples", "20000"),  # this server's NEARLIMITS_MAX_SAMPLES
        ({"vx": 20.0, "samples": 6_000}, "samples", "format=npz"),  # beyond json_max_samples (5000 here)
        ({"vx": 20.0, "vy": 25.0}, "vy", "<= vx"),
        ({"vx": 0.1}, "vx", "0.5"),
        ({"vx": 20.0, "mu": 3.0}, "mu", "1.5"),
        ({"vx": 20.0, "horizon_s": 2.0}, "horizon_s", "0.5"),
        ({"samples": 100}, "vx", "required"),
        ({"vx": 20.0, "speed": 3}, "speed", "not permitted"),
        ({"vx": 20.0, "samples": SMALL, "vehicle": "tractor"}, "vehicle", "unknown preset"),
        ({"vx": 20.0, "samples": SMALL, "vehicle": {"mass_kg": 1e9}}, "vehicle.mass_kg", "50000"),
        ({"vx": "fast"}, "vx", "number"),
    ],
)
def test_bad_input_is_422_naming_field_and_bound(client, body, field, words):
    r = client.post("/api/envelope", json=body)
    assert r.status_code == 422, r.text
    errors = field_errors(r)
    assert field in errors, errors
    assert words in errors[field]


def test_sample_counts_beyond_the_json_limit_come_as_npz(tmp_path):
    with TestClient(make_app(tmp_path, json_max_samples=100)) as c:
        assert c.post("/api/envelope", json=BASE).status_code == 422
        r = c.post("/api/envelope?format=npz", json=BASE)
        assert r.status_code == 200
        assert np.load(io.BytesIO(r.content))["accel"].shape == (SMALL, 3)
