"""A vehicle's numbers (and any frozen dataclass's) as inputs of a compiled program, not constants.

A frozen dataclass passed to ``jax.jit`` as a static argument is folded into the program, so a
1820.5 kg car, a renamed copy or another tire coefficient compiles anew (10-30 s on two cores).
Here an object is split into its *structure*, what the code branches on (:func:`compile_key` for
a vehicle), and a float vector of everything else (:func:`parameter_vector`); inside the traced
function :func:`traced_vehicle` rebuilds an object of the same class whose numeric fields are the
vector's traced entries. The model, the tire and the controller read it as they read the real
vehicle (properties included), so one program serves every vehicle of one structure.

The rebuilt object skips ``__post_init__`` (its fields are tracers; the concrete vehicle was
validated when it was made) and is unhashable (tracers are): it cannot become a static argument
or an ``lru_cache`` key by mistake.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from .tire import TireParams
from .vehicle import VehicleParams

STRUCTURAL_TIRE_FIELDS = ("pEx4", "pEy3", "pKy4", "rEx1", "rEx2", "rEy1", "rEy2")
"""Tire coefficients the Magic Formula code branches on (a zero term dropped, pKy4 == 2's exact
identity): they stay compile-time constants and enter the compile key."""
_VEHICLE_FIELDS = tuple(
    f.name for f in dataclasses.fields(VehicleParams) if f.name not in ("name", "mirror_right_tires", "tire")
)
_TIRE_FIELDS = tuple(f.name for f in dataclasses.fields(TireParams) if f.name not in STRUCTURAL_TIRE_FIELDS)


def compile_key(vehicle: VehicleParams) -> tuple:
    """What of a vehicle a compiled program depends on: only its structure (mirrored right tires,
    the :data:`STRUCTURAL_TIRE_FIELDS`). Every other parameter is an input of the program (see
    :func:`parameter_vector`) and the name is a label: a renamed, re-uploaded or 0.5 kg heavier
    copy of a vehicle reuses its programs."""
    return (bool(vehicle.mirror_right_tires),) + tuple(float(getattr(vehicle.tire, n)) for n in STRUCTURAL_TIRE_FIELDS)


def parameter_vector(vehicle: VehicleParams) -> np.ndarray:
    """The vehicle's numeric parameters (vehicle fields, then tire fields not in the key), float64."""
    return np.array(
        [getattr(vehicle, n) for n in _VEHICLE_FIELDS] + [getattr(vehicle.tire, n) for n in _TIRE_FIELDS],
        dtype=np.float64,
    )


def unchecked(cls: type, values: dict):
    """An instance of the frozen dataclass ``cls`` with these field values, without running its
    ``__init__`` / ``__post_init__`` (whose checks cannot read traced values)."""
    obj = object.__new__(cls)
    for name, value in values.items():
        object.__setattr__(obj, name, value)
    return obj


def traced_vehicle(key: tuple, vec) -> VehicleParams:
    """A VehicleParams whose numeric fields are the entries of the traced ``vec``
    (:func:`parameter_vector`'s order) and whose structure is ``key`` (:func:`compile_key`)."""
    n_v = len(_VEHICLE_FIELDS)
    tire = dict(zip(_TIRE_FIELDS, (vec[n_v + i] for i in range(len(_TIRE_FIELDS))), strict=True))
    tire.update(zip(STRUCTURAL_TIRE_FIELDS, key[1:], strict=True))
    car = dict(zip(_VEHICLE_FIELDS, (vec[i] for i in range(n_v)), strict=True))
    car.update(name="traced", mirror_right_tires=key[0], tire=unchecked(TireParams, tire))
    return unchecked(VehicleParams, car)


def dataclass_key(obj, static_fields: tuple[str, ...]) -> tuple:
    """The values of ``static_fields`` of a dataclass instance: the part that enters a compile key."""
    return tuple(getattr(obj, n) for n in static_fields)


def dataclass_vector(obj, static_fields: tuple[str, ...]) -> np.ndarray:
    """The other (numeric) fields of a flat dataclass instance, in field order, float64."""
    return np.array([getattr(obj, f.name) for f in dataclasses.fields(obj) if f.name not in static_fields], np.float64)


def traced_dataclass(cls: type, static_fields: tuple[str, ...], key: tuple, vec):
    """Inverse of :func:`dataclass_key` and :func:`dataclass_vector` inside a traced function."""
    numeric = [f.name for f in dataclasses.fields(cls) if f.name not in static_fields]
    values = dict(zip(numeric, (vec[i] for i in range(len(numeric))), strict=True))
    values.update(zip(static_fields, key, strict=True))
    return unchecked(cls, values)
