"""Vehicle presets and validation of custom vehicles."""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Body, Path

from nearlimits.core import PRESETS, VehicleParams
from nearlimits.services.inputs import resolve_vehicle

from .. import schemas
from ..errors import ApiError

router = APIRouter(prefix="/api/vehicles", tags=["vehicles"])


def _detail(v: VehicleParams) -> schemas.VehicleDetail:
    return schemas.VehicleDetail(
        name=v.name,
        params=v.to_dict(),
        wheelbase_m=v.wheelbase_m,
        static_wheel_loads_n=list(v.static_wheel_loads_n),
        control_lower=list(v.control_lower),
        control_upper=list(v.control_upper),
        drive=v.drive,
    )


@router.get("", response_model=list[schemas.VehicleSummary], summary="List the vehicle presets")
async def list_vehicles() -> list[schemas.VehicleSummary]:
    out = []
    for name in sorted(PRESETS):
        v = PRESETS[name]()
        out.append(schemas.VehicleSummary(name=name, mass_kg=v.mass_kg, wheelbase_m=v.wheelbase_m, drive=v.drive))
    return out


@router.get(
    "/{name}",
    response_model=schemas.VehicleDetail,
    summary="One preset with all its parameters",
    responses={404: {"model": schemas.ErrorResponse}},
)
async def get_vehicle(
    name: str = Path(..., pattern=schemas.NAME_PATTERN, description="Preset name"),
) -> schemas.VehicleDetail:
    if name not in PRESETS:
        raise ApiError(404, "name", f"unknown vehicle preset {name!r}; available: {', '.join(sorted(PRESETS))}")
    return _detail(PRESETS[name]())


@router.post(
    "/validate",
    response_model=schemas.VehicleDetail,
    summary="Validate a custom vehicle (missing fields take the berline's values)",
)
async def validate_vehicle(
    vehicle: dict[str, Any] = Body(..., description="VehicleParams fields, SI units (steer_max_deg accepted)"),
) -> schemas.VehicleDetail:
    return _detail(resolve_vehicle(vehicle))
