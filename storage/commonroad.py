"""CommonRoad vehicle-model parameter sets (``parameters_vehicle<N>.yaml``) as ``VehicleParams``.

CommonRoad (Althoff & Würsching, "CommonRoad: Vehicle Models", 2020; package
``commonroad-vehicle-models``, BSD-3-Clause, TU Munich) describes a car by its multi-body model's
parameters. Each of our fields is derived as follows (CommonRoad name on the right):

- mass_kg = m; lf_m = a; lr_m = b (CoM to the axles); cog_height_m = h_cg.
- half_track_m = (T_f + T_r) / 4: our model has one track width, the mean of front and rear.
- wheel_radius_m = R_w; wheel_inertia_kgm2 = I_y_w.
- yaw_inertia_kgm2 = I_z; roll_inertia_kgm2 = I_Phi_s; pitch_inertia_kgm2 = I_y_s (the sprung
  mass's, which CommonRoad's single-track models also use for the whole car).
- suspension_stiffness_npm = (K_sf + K_sr) / 2, suspension_damping_nspm = (K_sdf + K_sdr) / 2: one
  corner spring and damper, the mean of front and rear.
- Torques: CommonRoad's multi-body model turns its acceleration input u into a total wheel torque
  m R_w u, u in [-a_max, a_max] (longitudinal.a_max), and gives each front wheel T_sb / 2 of a
  braking and T_se / 2 of a driving torque, each rear wheel (1 - T_sb) / 2 and (1 - T_se) / 2.
  So torque_front_min_nm = -T_sb m R_w a_max / 2, torque_rear_min_nm = -(1 - T_sb) m R_w a_max / 2,
  torque_front_max_nm = T_se m R_w a_max / 2, torque_rear_max_nm = (1 - T_se) m R_w a_max / 2.
  CommonRoad's power limit above v_switch (u <= a_max v_switch / v) has no counterpart: our torque
  bounds do not depend on speed.
- steer_max_rad = min(steering.max, -steering.min, 60 deg) (our model's largest steering bound).
- drag_area_m2 = 0: CommonRoad's models have no aerodynamic drag.
- tire_half_width_m: not in the set; 0.1 m (a 205 mm tread) unless given.
- tire: the ``tire`` block (the .tir names in lower case) through :func:`tire_from_commonroad`.

Unused (listed by the import): the body size l, w; the unsprung masses and inertias; roll-axis
heights; anti-roll and compliance terms; steering rates; jerk and speed limits.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from nearlimits.core import NearLimitsError, ParameterError, TireParams, VehicleParams

from .files import read_text

MAX_YAML_BYTES = 200_000
"""Largest parameter file read, bytes (CommonRoad's are about 5 kB)."""

FNOMIN_N = 4000.0
"""FNOMIN given to a CommonRoad tire. Its force model has no load dependence, so FNOMIN only
sets the scale of the (near-linear) cornering-stiffness law below."""

PKY2_LINEAR = 100.0
"""pKy2 that makes the MF's sin(atan(F_z / (pKy2 F_z0))) linear in F_z: CommonRoad's K_y = p_ky1 F_z
is met to a relative 4.5e-4 for loads up to 3 FNOMIN (x / sqrt(1 + x^2) with x <= 0.03)."""

# CommonRoad tire key -> our field, same meaning (zero camber).
_SAME = {
    "p_cx1": "pCx1",
    "p_dx1": "pDx1",
    "p_ex1": "pEx1",
    "p_kx1": "pKx1",
    "p_hx1": "pHx1",
    "p_vx1": "pVx1",
    "r_bx1": "rBx1",
    "r_bx2": "rBx2",
    "r_cx1": "rCx1",
    "r_ex1": "rEx1",
    "r_hx1": "rHx1",
    "p_cy1": "pCy1",
    "p_dy1": "pDy1",
    "p_dy3": "pDy3",
    "p_ey1": "pEy1",
    "r_by1": "rBy1",
    "r_by2": "rBy2",
    "r_by3": "rBy3",
    "r_cy1": "rCy1",
    "r_ey1": "rEy1",
    "r_hy1": "rHy1",
    "r_vy1": "rVy1",
    "r_vy4": "rVy4",
    "r_vy5": "rVy5",
    "r_vy6": "rVy6",
}
# CommonRoad multiplies its lateral shifts by sign(camber): at zero camber they vanish. p_dx3, r_vy3:
# camber terms of a form our (zero-camber) model lacks.
_CAMBER_GATED = ("p_hy1", "p_hy3", "p_vy1", "p_vy3", "p_dx3", "r_vy3")

_VEHICLE_KEYS = (
    "m",
    "a",
    "b",
    "h_cg",
    "T_f",
    "T_r",
    "R_w",
    "I_y_w",
    "I_z",
    "I_Phi_s",
    "I_y_s",
    "K_sf",
    "K_sr",
    "K_sdf",
    "K_sdr",
    "T_sb",
    "T_se",
)


def parse_simple_yaml(text: str, source: str = "yaml") -> dict[str, Any]:
    """The subset of YAML CommonRoad's parameter files use: nested ``key: value`` maps by indentation,
    numbers and plain strings, ``#`` comments. Anything else (lists, flow style, anchors) is an error
    naming the line; PyYAML is not a dependency of nearlimits."""
    root: dict[str, Any] = {}
    stack: list[tuple[int, dict]] = [(-1, root)]
    for number, line in enumerate(text.splitlines(), start=1):
        body = line.split("#", 1)[0].rstrip()
        if not body.strip():
            continue
        indent = len(body) - len(body.lstrip(" "))
        key, sep, raw = body.strip().partition(":")
        if not sep or not key or key.startswith(("-", "[", "{", "&", "*")):
            raise NearLimitsError(f"{source}: line {number}: expected 'key: value', got {body.strip()[:40]!r}")
        while indent <= stack[-1][0]:
            stack.pop()
        parent = stack[-1][1]
        if key in parent:
            raise ParameterError(key, f"{source}: line {number}: given twice")
        raw = raw.strip()
        if not raw:
            parent[key] = {}
            stack.append((indent, parent[key]))
            continue
        try:
            parent[key] = float(raw)
        except ValueError:
            parent[key] = raw.strip("'\"")
    return root


def _number(data: Mapping[str, Any], key: str, where: str = "") -> float:
    field = f"{where}{key}"
    if key not in data:
        raise ParameterError(field, "missing from the CommonRoad parameter set")
    value = data[key]
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(field, f"must be a finite number, got {value!r}")
    return float(value)


def tire_from_commonroad(block: Mapping[str, Any], unloaded_radius_m: float) -> tuple[TireParams, tuple[str, ...]]:
    """TireParams reproducing CommonRoad's tire model (``vehiclemodels.utils.tire_model``) at zero
    camber, and the keys of ``block`` it does not use.

    CommonRoad's Magic Formula is load-independent: mu = p_d1, K_x = p_kx1 F_z, K_y = p_ky1 F_z, no
    curvature or shift terms beyond those it lists. So every load-dependence coefficient (pDx2, pKx2,
    pKx3, pEx2, ...) is 0, scalings are 1, qsy1 = 0 (no rolling resistance), and the cornering
    stiffness law is made linear with pKy4 = 1, pKy2 = :data:`PKY2_LINEAR`, pKy1 = p_ky1 pKy2.
    Differences kept on purpose: CommonRoad adds S_vx = F_z p_vx1 inside the sine (a slip-angle
    offset in N); here it is the MF's vertical shift, outside.
    """
    if not isinstance(block, Mapping):
        raise ParameterError("tire", "must be a mapping of CommonRoad tire coefficients (p_cx1 ...)")
    zeros = {f.name: 0.0 for f in dataclasses.fields(TireParams) if f.name[0] in "pqr" and f.name != "pKy4"}
    values: dict[str, float] = {**zeros, "pKy4": 1.0}
    for key, field in _SAME.items():
        values[field] = _number(block, key, "tire.")
    values["pKy2"] = PKY2_LINEAR
    values["pKy1"] = _number(block, "p_ky1", "tire.") * PKY2_LINEAR
    known = set(_SAME) | {"p_ky1"} | set(_CAMBER_GATED)
    unknown = sorted(set(block) - known)
    if unknown:
        raise ParameterError(
            f"tire.{unknown[0]}", "unknown CommonRoad tire coefficient (known: " + ", ".join(sorted(known)) + ")"
        )
    try:
        tire = TireParams(fz_nominal_n=FNOMIN_N, unloaded_radius_m=unloaded_radius_m, **values)
    except ParameterError as exc:
        cr = {v: k for k, v in _SAME.items()} | {"pKy1": "p_ky1"}
        raise ParameterError(f"tire.{cr.get(exc.field.removeprefix('tire.'), exc.field)}", exc.reason) from None
    return tire, tuple(f"tire.{k}" for k in _CAMBER_GATED if k in block)


def vehicle_from_commonroad(
    data: Mapping[str, Any], name: str, tire_half_width_m: float = 0.1
) -> tuple[VehicleParams, tuple[str, ...]]:
    """A VehicleParams from a parsed CommonRoad parameter set (see the module docstring for each
    field's derivation), and the keys it does not use. Errors name the CommonRoad key."""
    if not isinstance(data, Mapping):
        raise ParameterError("vehicle", "must be a mapping of CommonRoad parameters")
    g = {key: _number(data, key) for key in _VEHICLE_KEYS}
    for key in ("T_sb", "T_se"):
        if not 0.0 <= g[key] <= 1.0:
            raise ParameterError(key, f"torque split must be in [0, 1], got {g[key]:g}")
    longitudinal = data.get("longitudinal", {})
    steering = data.get("steering", {})
    a_max = _number(longitudinal, "a_max", "longitudinal.")
    if not 0.5 <= a_max <= 30.0:
        raise ParameterError("longitudinal.a_max", f"must be in [0.5, 30] m/s^2, got {a_max:g}")
    steer = min(_number(steering, "max", "steering."), -_number(steering, "min", "steering."), math.radians(60.0))
    torque = g["m"] * g["R_w"] * a_max  # total wheel torque at |u| = a_max, N m
    tire, unused_tire = tire_from_commonroad(data.get("tire", {}), unloaded_radius_m=g["R_w"])
    fields = dict(
        name=name,
        mass_kg=g["m"],
        lf_m=g["a"],
        lr_m=g["b"],
        half_track_m=(g["T_f"] + g["T_r"]) / 4.0,
        tire_half_width_m=tire_half_width_m,
        cog_height_m=g["h_cg"],
        wheel_radius_m=g["R_w"],
        wheel_inertia_kgm2=g["I_y_w"],
        yaw_inertia_kgm2=g["I_z"],
        roll_inertia_kgm2=g["I_Phi_s"],
        pitch_inertia_kgm2=g["I_y_s"],
        suspension_stiffness_npm=(g["K_sf"] + g["K_sr"]) / 2.0,
        suspension_damping_nspm=(g["K_sdf"] + g["K_sdr"]) / 2.0,
        drag_area_m2=0.0,
        air_density_kgpm3=1.2,
        torque_front_min_nm=-g["T_sb"] * torque / 2.0,
        torque_front_max_nm=g["T_se"] * torque / 2.0,
        torque_rear_min_nm=-(1.0 - g["T_sb"]) * torque / 2.0,
        torque_rear_max_nm=(1.0 - g["T_se"]) * torque / 2.0,
        steer_max_rad=steer,
        mirror_right_tires=True,
        tire=tire,
    )
    source_key = {
        "mass_kg": "m",
        "lf_m": "a",
        "lr_m": "b",
        "half_track_m": "T_f",
        "cog_height_m": "h_cg",
        "wheel_radius_m": "R_w",
        "wheel_inertia_kgm2": "I_y_w",
        "yaw_inertia_kgm2": "I_z",
        "roll_inertia_kgm2": "I_Phi_s",
        "pitch_inertia_kgm2": "I_y_s",
        "suspension_stiffness_npm": "K_sf",
        "suspension_damping_nspm": "K_sdf",
        "torque_front_max_nm": "T_se",
        "steer_max_rad": "steering.max",
    }
    try:
        vehicle = VehicleParams(**fields)
    except ParameterError as exc:
        raise ParameterError(source_key.get(exc.field, exc.field), f"(as our {exc.field}) {exc.reason}") from None
    used = set(_VEHICLE_KEYS) | {"longitudinal", "steering", "tire"}
    unused = [k for k in data if k not in used]
    unused += [f"longitudinal.{k}" for k in longitudinal if k != "a_max"]
    unused += [f"steering.{k}" for k in steering if k not in ("min", "max")]
    return vehicle, tuple(unused) + unused_tire


def read_commonroad(
    path: str | os.PathLike, name: str | None = None, tire_path: str | os.PathLike | None = None
) -> tuple[VehicleParams, tuple[str, ...]]:
    """Read a CommonRoad ``parameters_vehicle<N>.yaml`` (see :func:`vehicle_from_commonroad`); the
    vehicle is named ``name`` or the file's stem.

    CommonRoad keeps the tire in a separate ``parameters_tire.yaml`` that it merges into every car:
    without a ``tire`` block, the file ``tire_path`` (default: ``parameters_tire.yaml`` beside the
    vehicle file) supplies it, as CommonRoad's ``setup_vehicle_parameters`` does.
    """
    p = Path(path)
    data = _read_yaml(p, "CommonRoad vehicle")
    if "tire" not in data:
        tp = Path(tire_path) if tire_path is not None else p.with_name("parameters_tire.yaml")
        tire = _read_yaml(tp, "CommonRoad tire")
        data["tire"] = tire.get("tire", tire)
    try:
        return vehicle_from_commonroad(data, name or p.stem[:64])
    except ParameterError as exc:
        raise ParameterError(f"{p.name}: {exc.field}", exc.reason) from None


def _read_yaml(p: Path, what: str) -> dict[str, Any]:
    try:
        size = p.stat().st_size
    except OSError:
        size = 0  # read_text reports the missing or unreadable file
    if size > MAX_YAML_BYTES:
        raise NearLimitsError(f"{what} file {str(p)!r} is larger than {MAX_YAML_BYTES} bytes")
    return parse_simple_yaml(read_text(p, what), p.name)


__all__ = [
    "FNOMIN_N",
    "MAX_YAML_BYTES",
    "PKY2_LINEAR",
    "parse_simple_yaml",
    "read_commonroad",
    "tire_from_commonroad",
    "vehicle_from_commonroad",
]
