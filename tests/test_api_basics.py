"""Health, landing page, OpenAPI bounds, vehicles, and the error shape of every 4xx/5xx."""

from __future__ import annotations

import pytest
from _api_client import field_errors, make_app
from fastapi import APIRouter
from fastapi.testclient import TestClient

from nearlimits.core import GRAVITY_MPS2, berline


@pytest.fixture(scope="module")
def client(tmp_path_factory):
    with TestClient(make_app(tmp_path_factory.mktemp("api"))) as c:
        yield c


def test_health_reports_limits_and_capabilities(client):
    r = client.get("/api/health")
    assert r.status_code == 200
    h = r.json()
    assert h["status"] == "ok" and h["viewer"] is False
    assert h["limits"]["max_samples"] == 20_000 and h["limits"]["max_laps"] == 2
    assert h["capabilities"] == {"envelope": True, "tracks": True, "drive": True, "fitting": True}
    assert h["active_requests"] == 0 and h["jobs_running"] == 0


def test_landing_page_links_views_and_docs(client):
    r = client.get("/")
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    for link in ('href="/viewer/"', 'href="/docs"', 'href="/static/style.css"'):
        assert link in r.text
    assert client.get("/static/style.css").status_code == 200
    assert client.get("/docs").status_code == 200


def test_openapi_shows_every_bound(client):
    spec = client.get("/openapi.json").json()
    env = spec["components"]["schemas"]["EnvelopeRequest"]["properties"]
    assert env["samples"]["maximum"] == 200_000 and env["samples"]["minimum"] == 10
    assert env["mu"]["minimum"] == 0.05 and env["mu"]["maximum"] == 1.5
    assert env["horizon_s"]["maximum"] == 0.5
    drive = spec["components"]["schemas"]["DriveRequest"]["properties"]
    assert drive["laps"]["maximum"] == 10 and drive["obstacles"]["maxItems"] == 50
    # Request fields are named like the CLI flags.
    assert {"vx", "vy", "mu", "samples", "seed", "vehicle"} <= set(env)


def test_vehicle_presets_list_and_get(client):
    names = [v["name"] for v in client.get("/api/vehicles").json()]
    assert "berline" in names
    d = client.get("/api/vehicles/berline").json()
    assert d["params"]["mass_kg"] == 1820.0 and d["drive"] == "front"
    # Static loads carry the car's weight: front per wheel M g l_r / (2 L).
    assert sum(d["static_wheel_loads_n"]) == pytest.approx(1820.0 * GRAVITY_MPS2)
    assert d["static_wheel_loads_n"][0] == pytest.approx(1820.0 * GRAVITY_MPS2 * 1.77 / (2 * 2.94))


def test_vehicle_unknown_preset_is_404_naming_it(client):
    r = client.get("/api/vehicles/tractor")
    assert r.status_code == 404 and "tractor" in field_errors(r)["name"]


def test_vehicle_validate_normalises_and_fills_defaults(client):
    r = client.post("/api/vehicles/validate", json={"name": "heavy", "mass_kg": 2500.0, "steer_max_deg": 20.0})
    assert r.status_code == 200
    p = r.json()["params"]
    assert p["mass_kg"] == 2500.0 and p["lf_m"] == berline().lf_m
    assert p["steer_max_rad"] == pytest.approx(0.3490658503988659)


@pytest.mark.parametrize(
    "body, field, words",
    [
        ({"mass_kg": -5.0}, "vehicle.mass_kg", "[50, 50000]"),
        ({"mass_kgg": 1000.0}, "vehicle.mass_kgg", "unknown vehicle field"),
        ({"steer_max_deg": 90.0}, "vehicle.steer_max_deg", "60"),
        ({"torque_front_max_nm": 0.0}, "vehicle.torque_front_max_nm", "driven"),
    ],
)
def test_vehicle_validate_rejects_with_field_and_bound(client, body, field, words):
    r = client.post("/api/vehicles/validate", json=body)
    assert r.status_code == 422
    errors = field_errors(r)
    assert field in errors and words in errors[field]


def test_malformed_json_is_422_not_500(client):
    r = client.post("/api/vehicles/validate", content=b"{not json", headers={"content-type": "application/json"})
    assert r.status_code == 422
    r = client.post("/api/vehicles/validate", json=[1, 2])
    assert r.status_code == 422


def test_unknown_route_and_method_keep_the_error_shape(client):
    r = client.get("/api/nothing-here")
    assert r.status_code == 404 and field_errors(r) == {None: "Not Found"}
    r = client.delete("/api/vehicles")
    assert r.status_code == 405 and None in field_errors(r)


def test_debug_routes_are_hidden_and_off_by_default(tmp_path):
    app = make_app(tmp_path, enable_debug_routes=False)
    with TestClient(app) as c:
        assert c.post("/api/jobs/debug/fail").status_code == 404
    assert "/api/jobs/debug/fail" not in app.openapi()["paths"]


def test_a_real_bug_is_a_short_500_that_is_logged(tmp_path, caplog):
    app = make_app(tmp_path)
    router = APIRouter()

    @router.get("/api/boom")
    async def boom():
        raise KeyError("secret internals")

    app.include_router(router)
    with TestClient(app, raise_server_exceptions=False) as c:
        r = c.get("/api/boom")
    assert r.status_code == 500
    msg = field_errors(r)[None]
    assert "KeyError" in msg and "secret internals" not in msg
    assert any("unhandled error" in rec.message for rec in caplog.records)
