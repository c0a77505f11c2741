"""Vehicle parameters: one immutable, validated type and the paper's ``berline`` preset.

Every field is SI (kg, m, N m, rad, ...). The angle fields are radians; a JSON file may give the
steering bound as ``steer_max_deg`` instead (the user-facing edge), which is converted here.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

from ._errors import ParameterError, check_number
from .tire import TireParams

GRAVITY_MPS2 = 9.81
"""Standard gravity used throughout, m/s^2."""
MAX_LOAD_PER_NOMINAL = 4.0
"""Heaviest static wheel load accepted, in units of the tire's FNOMIN (the berline: 1.34). Far beyond
the load range a coefficient set is fitted over, exp(pKx3 dfz) grows without bound."""


@dataclasses.dataclass(frozen=True)
class VehicleParams:
    """A 4-wheel car for the 9-DoF model. Wheel order everywhere: FL, FR, RL, RR."""

    name: str = "custom"
    """Identifier shown in the dashboard and results."""
    mass_kg: float = 1820.0
    """M_T: total mass, kg."""
    lf_m: float = 1.17
    """l_f: CoM to front axle, m."""
    lr_m: float = 1.77
    """l_r: CoM to rear axle, m."""
    half_track_m: float = 0.81
    """l_w: half the track width (same front and rear), m."""
    tire_half_width_m: float = 0.1
    """Half the tire's tread width, m (0.1: a 205 mm tire). The car's footprint, which the planners
    keep inside the track and the closed loop checks, reaches half_track_m + this to each side."""
    cog_height_m: float = 0.55
    """Z: CoM height above the ground, m."""
    wheel_radius_m: float = 0.313
    """r_w: effective rolling radius, m."""
    wheel_inertia_kgm2: float = 1.0
    """I_r: spin inertia of one wheel (with its share of the driveline), kg m^2."""
    yaw_inertia_kgm2: float = 3769.0
    """I_z: yaw inertia about the CoM, kg m^2."""
    roll_inertia_kgm2: float = 600.0
    """I_x: roll inertia of the body about the CoM, kg m^2."""
    pitch_inertia_kgm2: float = 3300.0
    """I_y: pitch inertia of the body about the CoM, kg m^2."""
    suspension_stiffness_npm: float = 30000.0
    """k_s: stiffness of one corner's suspension at the wheel, N/m."""
    suspension_damping_nspm: float = 2500.0
    """d_s: damping of one corner's suspension at the wheel, N s/m."""
    drag_area_m2: float = 0.8
    """C_d A: aerodynamic drag coefficient times frontal area, m^2."""
    air_density_kgpm3: float = 1.2
    """rho: air density, kg/m^3."""
    torque_front_min_nm: float = -1500.0
    """T_min for each front wheel (braking, < 0), N m."""
    torque_front_max_nm: float = 1250.0
    """T_max for each front wheel (engine share, >= 0), N m."""
    torque_rear_min_nm: float = -1500.0
    """T_min for each rear wheel (braking, < 0), N m."""
    torque_rear_max_nm: float = 0.0
    """Largest drive torque for each rear wheel, N m (0: front-wheel drive)."""
    steer_max_rad: float = math.radians(30.0)
    """delta_max = -delta_min: steering bound of the front wheels, rad."""
    mirror_right_tires: bool = True
    """Mount the right-hand tires mirrored (their lateral shifts flip sign), as on a real car."""
    tire: TireParams = dataclasses.field(default_factory=TireParams)
    """Magic Formula coefficients, the same tire at every corner."""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not 0 < len(self.name) <= 64:
            raise ParameterError("name", "must be a string of 1 to 64 characters")
        check_number("mass_kg", self.mass_kg, 50.0, 50000.0, "kg")
        check_number("lf_m", self.lf_m, 0.1, 10.0, "m")
        check_number("lr_m", self.lr_m, 0.1, 10.0, "m")
        check_number("half_track_m", self.half_track_m, 0.1, 3.0, "m")
        check_number("tire_half_width_m", self.tire_half_width_m, 0.02, 0.5, "m")
        check_number("cog_height_m", self.cog_height_m, 0.05, 3.0, "m")
        check_number("wheel_radius_m", self.wheel_radius_m, 0.1, 2.0, "m")
        check_number("wheel_inertia_kgm2", self.wheel_inertia_kgm2, 0.05, 100.0, "kg m^2")
        check_number("yaw_inertia_kgm2", self.yaw_inertia_kgm2, 10.0, 1e6, "kg m^2")
        check_number("roll_inertia_kgm2", self.roll_inertia_kgm2, 5.0, 1e6, "kg m^2")
        check_number("pitch_inertia_kgm2", self.pitch_inertia_kgm2, 10.0, 1e6, "kg m^2")
        check_number("suspension_stiffness_npm", self.suspension_stiffness_npm, 1e3, 1e7, "N/m")
        check_number("suspension_damping_nspm", self.suspension_damping_nspm, 10.0, 1e6, "N s/m")
        check_number("drag_area_m2", self.drag_area_m2, 0.0, 20.0, "m^2")
        check_number("air_density_kgpm3", self.air_density_kgpm3, 0.0, 2.0, "kg/m^3")
        check_number("torque_front_min_nm", self.torque_front_min_nm, -1e5, 0.0, "N m")
        check_number("torque_front_max_nm", self.torque_front_max_nm, 0.0, 1e5, "N m")
        check_number("torque_rear_min_nm", self.torque_rear_min_nm, -1e5, 0.0, "N m")
        check_number("torque_rear_max_nm", self.torque_rear_max_nm, 0.0, 1e5, "N m")
        check_number("steer_max_rad", self.steer_max_rad, math.radians(1.0), math.radians(60.0), "rad")
        if self.torque_front_max_nm == 0.0 and self.torque_rear_max_nm == 0.0:
            raise ParameterError("torque_front_max_nm", "at least one axle must be driven (T_max > 0)")
        if not isinstance(self.mirror_right_tires, bool):
            raise ParameterError("mirror_right_tires", "must be true or false")
        if not isinstance(self.tire, TireParams):
            raise ParameterError("tire", "must be TireParams")
        load = max(self.static_wheel_loads_n)
        if load > MAX_LOAD_PER_NOMINAL * self.tire.fz_nominal_n:
            raise ParameterError(
                "tire.fz_nominal_n",
                f"the heaviest static wheel load, {load:.0f} N, must be at most {MAX_LOAD_PER_NOMINAL:g} x the "
                f"tire's nominal load FNOMIN = {self.tire.fz_nominal_n:g} N (the Magic Formula is fitted "
                f"around FNOMIN): give a tire rated for this car (fz_nominal_n >= {load / MAX_LOAD_PER_NOMINAL:.0f} N)",
            )

    # ---- derived quantities ----
    @property
    def wheelbase_m(self) -> float:
        """L = l_f + l_r, m."""
        return self.lf_m + self.lr_m

    @property
    def drive(self) -> str:
        """'front', 'rear' or 'all': which axles have a positive drive torque bound."""
        front, rear = self.torque_front_max_nm > 0.0, self.torque_rear_max_nm > 0.0
        return "all" if front and rear else ("front" if front else "rear")

    @property
    def static_wheel_loads_n(self) -> tuple[float, float, float, float]:
        """Static normal loads (FL, FR, RL, RR), N: M g l_r / (2L) front, M g l_f / (2L) rear."""
        w = self.mass_kg * GRAVITY_MPS2 / (2.0 * self.wheelbase_m)
        front, rear = w * self.lr_m, w * self.lf_m
        return (front, front, rear, rear)

    @property
    def control_lower(self) -> tuple[float, float, float]:
        """Lower corner of U: (T_f N m, T_r N m, delta rad)."""
        return (self.torque_front_min_nm, self.torque_rear_min_nm, -self.steer_max_rad)

    @property
    def control_upper(self) -> tuple[float, float, float]:
        """Upper corner of U: (T_f N m, T_r N m, delta rad)."""
        return (self.torque_front_max_nm, self.torque_rear_max_nm, self.steer_max_rad)

    def replace(self, **changes: Any) -> VehicleParams:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)

    # ---- (de)serialisation: plain dicts, the JSON layer lives in server/ ----
    def to_dict(self) -> dict[str, Any]:
        """JSON-ready mapping; :meth:`from_dict` reads it back to an equal vehicle."""
        data = dataclasses.asdict(self)
        data["tire"] = self.tire.to_dict()
        return data

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> VehicleParams:
        """Validated vehicle from a mapping; missing fields take the berline's values.

        ``steer_max_deg`` (degrees) is accepted in place of ``steer_max_rad``. Unknown keys are an
        error naming the key, so a typo never silently falls back to a default.
        """
        if not isinstance(data, Mapping):
            raise ParameterError("vehicle", f"must be a JSON object, got {type(data).__name__}")
        values = dict(data)
        if "steer_max_deg" in values:
            if "steer_max_rad" in values:
                raise ParameterError("steer_max_deg", "give steer_max_deg or steer_max_rad, not both")
            deg = values.pop("steer_max_deg")
            check_number("steer_max_deg", deg, 1.0, 60.0, "deg")
            values["steer_max_rad"] = math.radians(deg)
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(values) - names)
        if unknown:
            raise ParameterError(
                unknown[0], f"unknown vehicle field (known: {', '.join(sorted(names))}, steer_max_deg)"
            )
        if "tire" in values:
            values["tire"] = (
                values["tire"] if isinstance(values["tire"], TireParams) else TireParams.from_dict(values["tire"])
            )
        base = berline()
        return dataclasses.replace(base, **values) if values else base


def berline() -> VehicleParams:
    """The paper's sedan ("berline"), with a reasoned value for each parameter the paper omits.

    Stated by the paper: M = 1820 kg, l_f = 1.17 m, l_r = 1.77 m, l_w = 0.81 m, front-wheel drive,
    T_f in [-1500, 1250] N m, T_r in [-1500, 0] N m, delta in [-30, 30] deg.

    Chosen here (the paper gives none of them):
    - r_w = 0.313 m: the unloaded radius of the 205/60R15 book tire; with T_max it gives
      2 T_max / (r_w M) = 4.39 m/s^2, less rolling resistance (0.1 m/s^2) = the paper's a_X^max(0) = 4.3.
    - I_r = 1.0 kg m^2: a 15" wheel and tire (~0.8) plus brake disc and driveline share; it keeps
      the wheel-spin mode within RK4's stability region at 1 ms down to about 5 m/s.
    - I_z = M l_f l_r = 3769 kg m^2: the usual radius-of-gyration estimate; it sets a_psi's scale.
    - I_x = 600 and I_y = 3300 kg m^2: body inertias of a 1.8 t sedan (radii of gyration 0.57 m and
      1.35 m); Z = 0.55 m: a sedan's CoM height.
    - k_s = 30 kN/m, d_s = 2.5 kN s/m per corner: heave frequency sqrt(4 k_s / M) / 2 pi = 1.3 Hz and
      roll damping ratio 0.48, in the usual ride range.
    - C_d A = 0.8 m^2, rho = 1.2 kg/m^3: the -0.009 v slope of a_X^max asks for 0.7-0.9 m^2.
    """
    return VehicleParams(
        name="berline",
        mass_kg=1820.0,
        lf_m=1.17,
        lr_m=1.77,
        half_track_m=0.81,
        cog_height_m=0.55,
        wheel_radius_m=0.313,
        wheel_inertia_kgm2=1.0,
        yaw_inertia_kgm2=1820.0 * 1.17 * 1.77,
        roll_inertia_kgm2=600.0,
        pitch_inertia_kgm2=3300.0,
        suspension_stiffness_npm=30000.0,
        suspension_damping_nspm=2500.0,
        drag_area_m2=0.8,
        air_density_kgpm3=1.2,
        torque_front_min_nm=-1500.0,
        torque_front_max_nm=1250.0,
        torque_rear_min_nm=-1500.0,
        torque_rear_max_nm=0.0,
        steer_max_rad=math.radians(30.0),
        mirror_right_tires=True,
        tire=TireParams(),
    )


def commonroad_tire() -> TireParams:
    """CommonRoad's tire (``parameters_tire.yaml``, "from ADAMS handbook") as converted by
    ``storage.commonroad.tire_from_commonroad``: its load-independent Magic Formula at zero camber.

    Source: commonroad-vehicle-models 3.0.2, BSD-3-Clause, (c) 2020 Technical University of Munich,
    Professorship of Cyber-Physical Systems (nearlimits/data/vehicles/commonroad/). Terms CommonRoad
    omits (load dependence, shifts gated by camber, rolling resistance) are 0; K_y = p_ky1 F_z is
    met with pKy4 = 1, pKy2 = 100, pKy1 = 100 p_ky1. tests/test_commonroad.py checks this equals
    the import of the shipped YAML.
    """
    coefficients = {f.name: 0.0 for f in dataclasses.fields(TireParams) if f.name[0] in "pqr"}
    coefficients.update(
        pCx1=1.6411,
        pDx1=1.1739,
        pEx1=0.46403,
        pKx1=22.303,
        pHx1=0.0012297,
        pVx1=-8.8098e-06,
        rBx1=13.276,
        rBx2=-13.778,
        rCx1=1.2568,
        rEx1=0.65225,
        rHx1=0.0050722,
        pCy1=1.3507,
        pDy1=1.0489,
        pDy3=-2.8821,
        pEy1=-0.0074722,
        pKy1=-21.92 * 100.0,
        pKy2=100.0,
        pKy4=1.0,
        rBy1=7.1433,
        rBy2=9.1916,
        rBy3=-0.027856,
        rCy1=1.0719,
        rEy1=-0.27572,
        rHy1=5.7448e-06,
        rVy1=-0.027825,
        rVy4=12.12,
        rVy5=1.9,
        rVy6=-10.704,
    )
    return TireParams(fz_nominal_n=4000.0, unloaded_radius_m=0.344, **coefficients)


def bmw_320i() -> VehicleParams:
    """CommonRoad's vehicle 2, a BMW 320i (``parameters_vehicle2.yaml``), with CommonRoad's tire.

    Source: commonroad-vehicle-models 3.0.2 (Althoff & Wuersching, "CommonRoad: Vehicle Models",
    2020, Tab. 6), BSD-3-Clause, (c) 2020 Technical University of Munich (the YAML and its licence:
    nearlimits/data/vehicles/commonroad/). Derived as ``storage.commonroad.vehicle_from_commonroad``
    says (tests/test_commonroad.py checks this factory equals that import): mean half track and
    corner suspension; torques from CommonRoad's T = m R_w u with |u| <= a_max = 11.5 m/s^2, split
    by T_sb = 0.66 (brakes, front share) and T_se = 0 (rear-wheel drive); no aerodynamic drag;
    steering clipped to our 60 deg bound (CommonRoad: 1.066 rad).
    """
    m, r_w, a_max, t_sb = 1093.2952334674046, 0.344, 11.5, 0.66
    torque = m * r_w * a_max
    return VehicleParams(
        name="bmw_320i",
        mass_kg=m,
        lf_m=1.1561957064,
        lr_m=1.4227170936,
        half_track_m=(1.38684 + 1.36398) / 4.0,
        tire_half_width_m=0.1,
        cog_height_m=0.5748689544000001,
        wheel_radius_m=r_w,
        wheel_inertia_kgm2=1.7,
        yaw_inertia_kgm2=1791.5995300122856,
        roll_inertia_kgm2=207.26524557936952,
        pitch_inertia_kgm2=1565.8178787125541,
        suspension_stiffness_npm=(24453.137879749014 + 19635.504745231297) / 2.0,
        suspension_damping_nspm=(1786.2441002440723 + 1649.0833034887382) / 2.0,
        drag_area_m2=0.0,
        air_density_kgpm3=1.2,
        torque_front_min_nm=-t_sb * torque / 2.0,
        torque_front_max_nm=0.0 * torque / 2.0,
        torque_rear_min_nm=-(1.0 - t_sb) * torque / 2.0,
        torque_rear_max_nm=(1.0 - 0.0) * torque / 2.0,
        steer_max_rad=math.radians(60.0),
        mirror_right_tires=True,
        tire=commonroad_tire(),
    )


PRESETS = {"berline": berline, "bmw_320i": bmw_320i}
"""Built-in vehicles by name."""


def preset(name: str) -> VehicleParams:
    """A built-in vehicle by name (see :data:`PRESETS`)."""
    try:
        return PRESETS[name]()
    except KeyError:
        raise ParameterError("vehicle", f"unknown preset {name!r}; available: {', '.join(sorted(PRESETS))}") from None
