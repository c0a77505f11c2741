"""Turning what a front end received (a preset name, an uploaded id, a JSON object) into validated core values.

Errors name the field as the request spelled it (``vehicle.mass_kg``, ``approximation.alpha_mps2``)
so the API's 422 and the viewer's message point at the right thing.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from nearlimits.core import NearLimitsError, ParameterError, TireParams, VehicleParams, preset
from nearlimits.core.approximation import ConvexApproximation, paper_approximation
from nearlimits.storage.formats import with_tire
from nearlimits.storage.vehicles import VehicleStore

SHIPPED = VehicleStore(None)
"""Presets and shipped tires, no uploads: what a vehicle or tire id means without a server's store."""


def _tire(spec: str | TireParams, store: VehicleStore, field: str) -> TireParams:
    if isinstance(spec, TireParams):
        return spec
    try:
        return store.tire(spec)
    except NearLimitsError as exc:
        raise ParameterError(field, str(exc).removeprefix("tire: ")) from None


def resolve_vehicle(
    spec: str | Mapping[str, Any] | VehicleParams | None,
    store: VehicleStore | None = None,
    tire: str | TireParams | None = None,
) -> VehicleParams:
    """The one way a front end's vehicle becomes validated VehicleParams.

    ``spec``: a preset name, an uploaded vehicle's id ('v-...', looked up in ``store``), an object
    of VehicleParams fields (missing: the berline's; its ``"tire"`` may be a tire id), a
    VehicleParams, or None (the berline). ``tire``: a tire id (a shipped .tir's or an upload's) or
    TireParams replacing the car's tires. Errors name 'vehicle', 'vehicle.<field>' or 'tire'.
    """
    store = SHIPPED if store is None else store
    vehicle = _vehicle(spec, store)
    if tire is None:
        return vehicle
    label = tire if isinstance(tire, str) else "custom tire"
    return with_tire(vehicle, _tire(tire, store, "tire"), label)


def _vehicle(spec, store: VehicleStore) -> VehicleParams:
    if spec is None:
        return preset("berline")
    if isinstance(spec, VehicleParams):
        return spec
    if isinstance(spec, str):
        try:
            return store.vehicle(spec)
        except NearLimitsError as exc:
            raise ParameterError("vehicle", str(exc).removeprefix("vehicle: ")) from None
    try:
        values = dict(spec)
        if isinstance(values.get("tire"), str):
            values["tire"] = _tire(values["tire"], store, "vehicle.tire")
        return VehicleParams.from_dict(values)
    except ParameterError as exc:
        field = exc.field if exc.field.startswith("vehicle") else f"vehicle.{exc.field}"
        raise ParameterError(field, exc.reason) from None
    except (TypeError, ValueError) as exc:
        if isinstance(exc, NearLimitsError):
            raise
        raise ParameterError("vehicle", f"malformed vehicle object: {exc}") from None


def resolve_approximation(spec: Mapping[str, Any] | ConvexApproximation | None) -> ConvexApproximation:
    """An object of ConvexApproximation fields, a ConvexApproximation, or None (the paper's)."""
    if spec is None:
        return paper_approximation()
    if isinstance(spec, ConvexApproximation):
        return spec
    try:
        return ConvexApproximation.from_dict(dict(spec))
    except ParameterError as exc:
        raise ParameterError(f"approximation.{exc.field}", exc.reason) from None


def jsonable(obj: Any) -> Any:
    """numpy -> lists and floats; non-finite floats -> None (JSON has no NaN); dataclasses -> dicts."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer, int)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return jsonable(dataclasses.asdict(obj))
    if obj is None or isinstance(obj, str):
        return obj
    return str(obj)
