"""CommonRoad vehicle-model parameter sets: the shipped BMW 320i import, its derivations, its tire
against CommonRoad's own tire formulas, and errors that name the CommonRoad key."""

import math

import numpy as np
import pytest

from nearlimits.core import GRAVITY_MPS2, ParameterError, VehicleParams, magic_formula_forces, preset
from nearlimits.core.vehicle import bmw_320i, commonroad_tire
from nearlimits.storage.commonroad import (
    PKY2_LINEAR,
    parse_simple_yaml,
    read_commonroad,
    tire_from_commonroad,
    vehicle_from_commonroad,
)
from nearlimits.storage.files import data_path, read_json
from nearlimits.storage.tir import read_tir

CR_DIR = data_path("vehicles", "commonroad")
YAML = CR_DIR / "parameters_vehicle2.yaml"


def _raw():
    data = parse_simple_yaml(YAML.read_text())
    data["tire"] = parse_simple_yaml((CR_DIR / "parameters_tire.yaml").read_text())["tire"]
    return data


def test_preset_factory_equals_the_import_of_the_shipped_yaml_and_json():
    car, unused = read_commonroad(YAML, "bmw_320i")
    assert car == bmw_320i() == preset("bmw_320i")
    assert VehicleParams.from_dict(read_json(data_path("vehicles", "bmw_320i.json"), "vehicle")) == car
    assert read_tir(data_path("tires", "commonroad-adams.tir")).tire == commonroad_tire() == car.tire
    assert {"l", "w", "K_zt", "longitudinal.v_switch", "tire.p_hy1"} <= set(unused)


def test_derived_fields_follow_commonroads_definitions():
    raw = _raw()
    car, _ = vehicle_from_commonroad(raw, "bmw")
    assert car.half_track_m == pytest.approx((1.38684 + 1.36398) / 4.0)
    # CommonRoad's multi-body model: total wheel torque m R_w u, |u| <= a_max; front brake share T_sb.
    total = raw["m"] * raw["R_w"] * raw["longitudinal"]["a_max"]
    assert 2.0 * (car.torque_front_min_nm + car.torque_rear_min_nm) == pytest.approx(-total)
    assert car.torque_front_min_nm / (car.torque_front_min_nm + car.torque_rear_min_nm) == pytest.approx(0.66)
    assert car.drive == "rear" and 2.0 * car.torque_rear_max_nm == pytest.approx(total)  # T_se = 0
    # Static loads carry the car's weight, more on the front (b > a).
    loads = car.static_wheel_loads_n
    assert sum(loads) == pytest.approx(raw["m"] * GRAVITY_MPS2) and loads[0] > loads[2]
    assert car.steer_max_rad == pytest.approx(math.radians(60.0))  # 1.066 rad clipped to our bound


def _cr_lateral(alpha, fz, p):
    """CommonRoad's formula_lateral at zero camber (vehiclemodels.utils.tire_model, BSD-3)."""
    b = fz * p["p_ky1"] / (p["p_cy1"] * p["p_dy1"] * fz)
    x = b * alpha
    return p["p_dy1"] * fz * np.sin(p["p_cy1"] * np.arctan(x - p["p_ey1"] * (x - np.arctan(x))))


def _cr_longitudinal(kappa, fz, p):
    """CommonRoad's formula_longitudinal (its kappa is minus the MF's), with S_vx outside the sine."""
    b = fz * p["p_kx1"] / (p["p_cx1"] * p["p_dx1"] * fz)
    x = b * (kappa + p["p_hx1"])
    return p["p_dx1"] * fz * np.sin(p["p_cx1"] * np.arctan(x - p["p_ex1"] * (x - np.arctan(x)))) + fz * p["p_vx1"]


def test_tire_reproduces_commonroads_pure_slip_forces():
    p = _raw()["tire"]
    tire, _ = tire_from_commonroad(p, 0.344)
    slip = np.linspace(-0.3, 0.3, 121)
    for fz in (1000.0, 4000.0, 9000.0):
        _, fy = magic_formula_forces(0.0, slip, fz, 1.0, tire)
        fx, _ = magic_formula_forces(slip, 0.0, fz, 1.0, tire)
        # The linear cornering-stiffness law is met to x^2 / 2 with x = F_z / (pKy2 F_z0).
        x = fz / (PKY2_LINEAR * tire.fz_nominal_n)
        np.testing.assert_allclose(np.asarray(fy), _cr_lateral(slip, fz, p), rtol=x * x, atol=1e-9 * fz)
        np.testing.assert_allclose(np.asarray(fx), _cr_longitudinal(slip, fz, p), rtol=1e-12, atol=1e-9 * fz)


def test_missing_or_bad_keys_name_the_commonroad_key(tmp_path):
    raw = _raw()
    del raw["I_z"]
    with pytest.raises(ParameterError) as err:
        vehicle_from_commonroad(raw, "x")
    assert err.value.field == "I_z"
    raw = _raw()
    raw["tire"]["p_dx1"] = -1.0
    with pytest.raises(ParameterError) as err:
        vehicle_from_commonroad(raw, "x")
    assert err.value.field == "tire.p_dx1"
    raw = _raw()
    raw["I_z"] = 0.0  # zero yaw inertia
    with pytest.raises(ParameterError) as err:
        vehicle_from_commonroad(raw, "x")
    assert err.value.field == "I_z" and "kg m^2" in str(err.value)
    raw = _raw()
    raw["T_sb"] = 1.4
    with pytest.raises(ParameterError, match="T_sb"):
        vehicle_from_commonroad(raw, "x")
    bad = tmp_path / "parameters_vehicle9.yaml"
    bad.write_text(YAML.read_text().replace("m: 1093.2952334674046", "m: heavy"))
    with pytest.raises(ParameterError, match=r"parameters_vehicle9\.yaml: m"):
        read_commonroad(bad, tire_path=CR_DIR / "parameters_tire.yaml")


def test_yaml_subset_parser_nests_by_indentation_and_refuses_what_it_cannot_read():
    parsed = parse_simple_yaml("a: 1  # c\nb:\n  c: 2.5e+3\n  d: text\ne: 3\n")
    assert parsed == {"a": 1.0, "b": {"c": 2500.0, "d": "text"}, "e": 3.0}
    from nearlimits.core import NearLimitsError

    with pytest.raises(NearLimitsError, match="line 2"):
        parse_simple_yaml("a: 1\n- 2\n")
