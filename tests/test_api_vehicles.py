"""Vehicle and tire files through the API: upload, list, use for an envelope, bad files, delete.

One module app on a temporary data folder; three 2000-sample envelopes (the berline, and the berline
on CommonRoad's tire, uploaded as a .tir): about 20 s on 2 shared cores.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from _api_client import field_errors, make_app
from fastapi.testclient import TestClient

from nearlimits.core import TireParams
from nearlimits.core.vehicle import berline, bmw_320i, commonroad_tire
from nearlimits.services.inputs import resolve_vehicle
from nearlimits.storage import data_path

CR_TIR = data_path("tires", "commonroad-adams.tir").read_bytes()
CR_YAML = data_path("vehicles", "commonroad", "parameters_vehicle2.yaml").read_bytes()


@pytest.fixture(scope="module")
def data_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("vehicles")


@pytest.fixture(scope="module")
def client(data_dir):
    with TestClient(make_app(data_dir)) as c:
        yield c


@pytest.fixture(scope="module")
def uploaded(client):
    """(tire id, vehicle id): CommonRoad's tire as a .tir, and a berline JSON that names it."""
    r = client.post("/api/tires/upload", files={"file": ("../../outside/adams.tir", CR_TIR, "text/plain")})
    assert r.status_code == 201, r.text
    tire_id = r.json()["id"]
    body = json.dumps({"name": "berline on adams", "tire": tire_id}).encode()
    r = client.post("/api/vehicles/upload", files={"file": ("berline-adams.json", body, "application/json")})
    assert r.status_code == 201, r.text
    return tire_id, r.json()["id"]


def test_uploaded_tire_is_the_file_and_stored_under_a_server_name(client, data_dir, uploaded):
    tire_id, _ = uploaded
    d = client.get(f"/api/tires/{tire_id}").json()
    assert d["source"] == "uploaded" and d["name"] == "adams" and d["fittyp"] == 61
    assert TireParams.from_dict(d["params"]) == commonroad_tire()
    # CommonRoad's tire: load-independent mu_y = p_dy1 = 1.0489, mu_x = p_dx1 = 1.1739.
    assert d["peak_mu_y"] == pytest.approx(1.0489) and d["peak_mu_x"] == pytest.approx(1.1739)
    assert (data_dir / "vehicles" / f"{tire_id}.tir").read_bytes() == CR_TIR
    assert not any(p.name == "adams.tir" for p in data_dir.rglob("*"))
    listed = {t["id"]: t for t in client.get("/api/tires").json()}
    assert {"commonroad-adams", "pacejka-2006-205-60r15", tire_id} <= set(listed)
    assert listed["pacejka-2006-205-60r15"]["source"] == "shipped"


def test_uploaded_vehicles_are_listed_beside_the_presets(client, uploaded):
    _, vehicle_id = uploaded
    r = client.post("/api/vehicles/upload", files={"file": ("parameters_vehicle2.yaml", CR_YAML, "text/yaml")})
    assert r.status_code == 201, r.text
    yaml_car = r.json()
    assert yaml_car["format"] == "commonroad" and "l" in yaml_car["unused"] and yaml_car["drive"] == "rear"
    assert yaml_car["params"] == bmw_320i().replace(name="parameters_vehicle2").to_dict()
    listed = {v["id"]: v for v in client.get("/api/vehicles").json()}
    assert listed["berline"]["source"] == "preset" and listed["bmw_320i"]["source"] == "preset"
    assert listed[vehicle_id]["source"] == "uploaded" and listed[vehicle_id]["name"] == "berline on adams"
    assert listed[yaml_car["id"]]["mass_kg"] == pytest.approx(1093.2952334674046)
    d = client.get(f"/api/vehicles/{vehicle_id}").json()
    assert d["format"] == "json" and d["params"]["tire"] == commonroad_tire().to_dict()
    assert d["params"]["mass_kg"] == berline().mass_kg


ENVELOPE_SAMPLES = 256
"""test_tir's cloud size at the same 20 m/s, the sampler's smallest batch: the book and the
CommonRoad tire's programs (one per tire structure) are compiled once for both files, and fastest.
The same controls drive both tires, so the widening shows as clearly as in a large cloud: max
|a_Y| 1.18x and the fitted beta 1.19-1.20x at 256 samples (seeds 0-2), 1.17x and 1.19x at 2000."""


def _max_abs_ay(client, vehicle) -> float:
    body = {"vx": 20.0, "samples": ENVELOPE_SAMPLES, "seed": 0, "vehicle": vehicle, "include_points": True}
    r = client.post("/api/envelope", json=body)
    assert r.status_code == 200, r.text
    return float(np.abs(np.asarray(r.json()["accelerations"])[:, 1]).max())


def test_the_uploaded_grippier_tire_widens_the_envelope(client, uploaded):
    _, vehicle_id = uploaded
    params = client.get(f"/api/vehicles/{vehicle_id}").json()["params"]
    ay_book = _max_abs_ay(client, "berline")
    ay_adams = _max_abs_ay(client, vehicle_id)  # the upload's id, resolved on the server's store
    assert _max_abs_ay(client, params) == ay_adams  # the same car sent inline
    # Same controls (seed 0), a tire with mu_y 1.05 at every load against the book's 0.99 - 0.145 dfz
    # (0.96 at the berline's front load): a larger lateral envelope (docs/vehicles.md: +17 % at 10^4).
    print(f"max |a_Y| at 20 m/s, {ENVELOPE_SAMPLES} samples: book {ay_book:.3f}, CommonRoad {ay_adams:.3f} m/s^2")
    assert ay_adams > 1.08 * ay_book


def test_an_uploaded_id_resolves_on_the_servers_store(client, uploaded):
    tire_id, vehicle_id = uploaded
    store = client.app.state.runtime.vehicles
    car = resolve_vehicle(vehicle_id, store)
    assert car.tire == commonroad_tire() and car.name == "berline on adams"
    swapped = resolve_vehicle("bmw_320i", store, tire=tire_id)
    assert swapped.tire == commonroad_tire() and swapped.mass_kg == bmw_320i().mass_kg


@pytest.mark.parametrize(
    "route, filename, data, status, field",
    [
        ("tires", "no-pdy1.tir", CR_TIR.replace(b"PDY1", b"PXY9"), 422, "LATERAL_COEFFICIENTS.PDY1"),
        ("tires", "flat.tir", re.sub(rb"PDY1 *= *1.0489", b"PDY1 = 0", CR_TIR), 422, None),
        ("tires", "latin1.tir", b"\xff\xfe[MODEL]", 422, "file"),
        ("vehicles", "zero.json", b'{"yaw_inertia_kgm2": 0}', 422, "yaw_inertia_kgm2"),
        ("vehicles", "soft.json", b'{"suspension_stiffness_npm": -30000}', 422, "suspension_stiffness_npm"),
        ("vehicles", "peakless.json", b'{"tire": {"pCy1": 2.5}}', 422, "tire.pCy1"),
        ("vehicles", "typo.json", b'{"mass_kgg": 1500}', 422, "mass_kgg"),
        ("vehicles", "path.json", b'{"tire_file": "../../secret.tir"}', 422, "tire_file"),
        ("vehicles", "nojson.json", b"{not json", 422, "file"),
        ("vehicles", "cr.yaml", CR_YAML.replace(b"I_z: 1791", b"I_z: 0 #"), 422, "I_z"),
        ("vehicles", "huge.json", b" " * 200_001, 413, "file"),
    ],
)
def test_bad_files_are_4xx_naming_the_key_and_store_nothing(client, data_dir, route, filename, data, status, field):
    before = sorted(p.name for p in (data_dir / "vehicles").iterdir()) if (data_dir / "vehicles").is_dir() else []
    r = client.post(f"/api/{route}/upload", files={"file": (filename, data, "application/octet-stream")})
    assert r.status_code == status, r.text
    errors = field_errors(r)
    if field is None:  # the flat tire: its PDY1 line is there, with no friction peak
        assert "LATERAL_COEFFICIENTS.PDY1" in errors and "peak" in errors["LATERAL_COEFFICIENTS.PDY1"]
    else:
        assert field in errors, errors
    after = sorted(p.name for p in (data_dir / "vehicles").iterdir()) if (data_dir / "vehicles").is_dir() else []
    assert after == before


@pytest.mark.parametrize("path", ["/api/vehicles/v-0123456789ab", "/api/tires/t-0123456789ab", "/api/tires/nope"])
def test_unknown_ids_are_404(client, path):
    r = client.get(path)
    assert r.status_code == 404 and r.json()["detail"][0]["message"]


@pytest.mark.parametrize("path", ["/api/vehicles/..%2F..%2Fetc%2Fpasswd", "/api/tires/T-ABC", "/api/tires/a%2Fb"])
def test_unsafe_ids_never_reach_the_store(client, path):
    assert client.get(path).status_code in (404, 422)
    assert client.delete(path).status_code in (404, 405, 422)


def test_delete_removes_uploads_and_keeps_presets_and_shipped_tires(client, data_dir):
    r = client.post("/api/tires/upload", files={"file": ("gone.tir", CR_TIR, "text/plain")})
    tire_id = r.json()["id"]
    body = json.dumps({"mass_kg": 1500.0}).encode()
    vehicle_id = client.post("/api/vehicles/upload", files={"file": ("gone.json", body, "application/json")}).json()[
        "id"
    ]
    assert client.delete(f"/api/vehicles/{vehicle_id}").status_code == 204
    assert client.delete(f"/api/tires/{tire_id}").status_code == 204
    assert client.get(f"/api/vehicles/{vehicle_id}").status_code == 404
    assert client.get(f"/api/tires/{tire_id}").status_code == 404
    assert not list((data_dir / "vehicles").glob(f"{vehicle_id}*")) and not list(
        (data_dir / "vehicles").glob(f"{tire_id}*")
    )
    assert vehicle_id not in {v["id"] for v in client.get("/api/vehicles").json()}
    r = client.delete("/api/vehicles/berline")
    assert r.status_code == 403 and "preset" in field_errors(r)["name"]
    assert client.delete("/api/tires/commonroad-adams").status_code == 403
    assert client.get("/api/vehicles/berline").status_code == 200
