"""Vehicle parameters: the paper's numbers, validation naming the field, JSON round trip."""

import json
import math

import pytest

from nearlimits.core import ParameterError, VehicleParams, berline, preset
from nearlimits.storage import load_vehicle, save_vehicle


def test_berline_holds_the_papers_numbers():
    car = berline()
    assert (car.mass_kg, car.lf_m, car.lr_m, car.half_track_m) == (1820.0, 1.17, 1.77, 0.81)
    assert car.drive == "front"
    assert car.control_lower == pytest.approx((-1500.0, -1500.0, -math.radians(30.0)))
    assert car.control_upper == pytest.approx((1250.0, 0.0, math.radians(30.0)))
    # r_w reproduces the paper's a_X^max(0) = 4.3 m/s^2 from T_max, less rolling resistance.
    a_max = 2 * car.torque_front_max_nm / (car.wheel_radius_m * car.mass_kg) - car.tire.qsy1 * 9.81
    assert a_max == pytest.approx(4.3, abs=0.05)


def test_json_round_trip(tmp_path):
    car = berline().replace(name="light", mass_kg=1200.0, cog_height_m=0.45)
    path = save_vehicle(car, tmp_path / "car.json")
    assert load_vehicle(path) == car


def test_steer_in_degrees_at_the_edge():
    car = VehicleParams.from_dict({"steer_max_deg": 25.0})
    assert car.steer_max_rad == pytest.approx(math.radians(25.0))


@pytest.mark.parametrize(
    "changes,field",
    [
        ({"mass_kg": -5.0}, "mass_kg"),
        ({"mass_kg": "heavy"}, "mass_kg"),
        ({"lf_m": float("nan")}, "lf_m"),
        ({"torque_front_max_nm": -10.0}, "torque_front_max_nm"),
        ({"steer_max_deg": 90.0}, "steer_max_deg"),
        ({"wheel_radius": 0.3}, "wheel_radius"),
        ({"tire": {"pDx1": 0.0}}, "tire.pDx1"),
        ({"tire": {"pKx1": 2.151e7}}, "tire.pKx1"),
        ({"tire": {"pKx3": 1000.0}}, "tire.pKx3"),
        ({"wheel_inertia_kgm2": 0.0}, "wheel_inertia_kgm2"),
        ({"yaw_inertia_kgm2": -1.0}, "yaw_inertia_kgm2"),
        ({"suspension_stiffness_npm": 0.0}, "suspension_stiffness_npm"),
        ({"suspension_damping_nspm": -1.0}, "suspension_damping_nspm"),
        # 20 t on the book tire: 59 kN per front wheel, 15 x its FNOMIN of 4 kN.
        ({"mass_kg": 20000.0}, "tire.fz_nominal_n"),
    ],
)
def test_bad_values_name_the_field_and_range(changes, field):
    with pytest.raises(ParameterError) as info:
        VehicleParams.from_dict(changes)
    assert info.value.field == field
    assert field in str(info.value)


def test_bad_files_are_clear_errors(tmp_path):
    from nearlimits.core import NearLimitsError

    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(NearLimitsError, match="not valid JSON"):
        load_vehicle(bad)
    with pytest.raises(NearLimitsError, match="does not exist"):
        load_vehicle(tmp_path / "missing.json")
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps({"mass_kg": 1e9}))
    with pytest.raises(ParameterError, match=r"wrong.json: mass_kg: must be in \[50, 50000\] kg"):
        load_vehicle(wrong)
    with pytest.raises(ParameterError, match="available: berline"):
        preset("tractor")
