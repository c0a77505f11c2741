"""Vehicle files on disk: a JSON naming a tire file, CommonRoad YAML through ``load_vehicle``, ``--tire``,
and the vehicle store (ids, persistence, links). No sampling here: well under a second."""

from __future__ import annotations

import json
import os

import pytest

from nearlimits.core import NearLimitsError, ParameterError, TireParams
from nearlimits.core.tire import peak_lateral_force_n
from nearlimits.core.vehicle import berline, bmw_320i, commonroad_tire
from nearlimits.services.inputs import resolve_vehicle
from nearlimits.storage import data_path, load_vehicle, save_vehicle
from nearlimits.storage.tir import write_tir
from nearlimits.storage.vehicles import MAX_VEHICLE_BYTES, UnknownTire, UnknownVehicle, VehicleStore

CR_TIR = data_path("tires", "commonroad-adams.tir")
BOOK_TIR = data_path("tires", "pacejka-2006-205-60R15.tir")
CR_YAML = data_path("vehicles", "commonroad", "parameters_vehicle2.yaml")


def test_a_vehicle_json_naming_a_tire_file_loads_it_relative_to_its_own_folder(tmp_path, monkeypatch):
    folder = tmp_path / "cars"
    grippy = TireParams(lMuy=1.1)
    write_tir(folder / "tires" / "grippy.tir", grippy)
    (folder / "heavy.json").write_text(
        json.dumps({"name": "heavy", "mass_kg": 2200.0, "tire_file": "tires/grippy.tir"})
    )
    monkeypatch.chdir(tmp_path)  # the working directory is not the JSON's: the path must be the JSON's
    car = load_vehicle(folder / "heavy.json")
    assert car.name == "heavy" and car.mass_kg == 2200.0 and car.tire == grippy
    # Everything else is the berline's, and the tire is the file's, not the book's.
    assert car.replace(mass_kg=1820.0, tire=TireParams(), name="berline") == berline()


@pytest.mark.parametrize(
    "data, field",
    [
        ({"tire_file": "missing.tir"}, None),
        ({"tire_file": "t.tir", "tire": {}}, "tire_file"),
        ({"tire_file": 3}, "tire_file"),
        ({"yaw_inertia_kgm2": 0.0}, "yaw_inertia_kgm2"),
        ({"suspension_stiffness_npm": -3e4}, "suspension_stiffness_npm"),
        ({"tire": {"pDy1": 0.0}}, "tire.pDy1"),
    ],
)
def test_a_bad_vehicle_json_names_the_file_and_the_key(tmp_path, data, field):
    path = tmp_path / "car.json"
    path.write_text(json.dumps(data))
    with pytest.raises(NearLimitsError) as err:
        load_vehicle(path)
    if field is None:
        assert "missing.tir" in str(err.value) and "does not exist" in str(err.value)
    else:
        assert err.value.field == f"{path}: {field}"


def test_commonroad_yaml_loads_as_the_bmw_preset_and_tire_replaces_the_tires():
    assert load_vehicle(CR_YAML).replace(name="bmw_320i") == bmw_320i()
    car = load_vehicle("berline", CR_TIR)
    assert car.tire == commonroad_tire() and car.name == "berline + commonroad-adams"
    assert car.replace(tire=TireParams(), name="berline") == berline()
    # A JSON written by save_vehicle reads back equal, and --tire overrides its tire too.
    assert load_vehicle(BOOK_TIR.parent / ".." / "vehicles" / "bmw_320i.json", BOOK_TIR).tire == TireParams()


def test_save_vehicle_round_trip_keeps_an_imported_tire(tmp_path):
    car = load_vehicle(CR_YAML)
    assert load_vehicle(save_vehicle(car, tmp_path / "bmw.json")) == car


def test_store_keeps_uploads_under_generated_ids_across_instances(tmp_path):
    store = VehicleStore(tmp_path)
    tire_entry, tire = store.add_tire(CR_TIR.read_bytes(), "../../etc/evil.tir")
    assert tire == commonroad_tire() and tire_entry.id.startswith("t-") and len(tire_entry.id) == 14
    body = json.dumps({"name": "grippy berline", "tire": tire_entry.id}).encode()
    car_entry, car = store.add_vehicle(body, "car.json")
    assert car.tire == commonroad_tire() and car.name == "grippy berline"
    yaml_entry, bmw = store.add_vehicle(CR_YAML.read_bytes(), "parameters_vehicle2.yaml", name="bmw")
    assert bmw.replace(name="bmw_320i") == bmw_320i() and "tire" in yaml_entry.info["notes"][0]
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        [f"{tire_entry.id}.tir", f"{tire_entry.id}.json", f"{car_entry.id}.json", f"{yaml_entry.id}.json"]
    )
    again = VehicleStore(tmp_path)  # a fresh process on the same data folder
    assert again.vehicle(car_entry.id) == car and again.tire(tire_entry.id) == tire
    assert resolve_vehicle(car_entry.id, again) == car
    # The grippier tire: its lateral peak at the berline's static front load beats the book tire's.
    fz = berline().static_wheel_loads_n[0]
    assert peak_lateral_force_n(fz, 1.0, tire) > 1.05 * peak_lateral_force_n(fz, 1.0, TireParams())
    again.delete(again.find_tire(tire_entry.id))
    with pytest.raises(UnknownTire):
        again.tire(tire_entry.id)
    assert again.vehicle(car_entry.id).tire == tire  # the vehicle keeps its own copy


@pytest.mark.parametrize("bad_id", ["../berline", "v-ABCDEF012345", "v-0123", "BERLINE", "", "v-0123456789ab/../x"])
def test_store_refuses_ids_outside_the_pattern(tmp_path, bad_id):
    store = VehicleStore(tmp_path)
    with pytest.raises(UnknownVehicle):
        store.find_vehicle(bad_id)


def test_store_follows_no_links(tmp_path):
    outside = tmp_path / "outside.json"
    outside.write_text(json.dumps({"name": "planted", "vehicle": berline().to_dict()}))
    folder = tmp_path / "vehicles"
    folder.mkdir()
    os.symlink(outside, folder / "v-0123456789ab.json")
    store = VehicleStore(folder)
    assert [e.id for e in store.entries("vehicle")] == ["berline", "bmw_320i"]
    with pytest.raises(UnknownVehicle):
        store.vehicle("v-0123456789ab")


def test_store_bounds_and_rejects_impossible_uploads(tmp_path):
    store = VehicleStore(tmp_path)
    with pytest.raises(ParameterError) as err:
        store.add_vehicle(b" " * (MAX_VEHICLE_BYTES + 1), "big.json")
    assert err.value.field == "file"
    with pytest.raises(ParameterError) as err:
        store.add_vehicle(json.dumps({"yaw_inertia_kgm2": 0.0}).encode(), "zero.json")
    assert err.value.field == "yaw_inertia_kgm2"
    with pytest.raises(ParameterError) as err:
        store.add_vehicle(CR_YAML.read_bytes().replace(b"I_z: 1791", b"I_z: -1791"), "neg.yaml")
    assert err.value.field == "I_z"
    with pytest.raises(ParameterError) as err:
        store.add_vehicle(json.dumps({"tire_file": "/etc/passwd"}).encode(), "paths.json")
    assert err.value.field == "tire_file"
    assert list(tmp_path.iterdir()) == []  # nothing stored from a refused upload
