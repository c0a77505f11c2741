"""Vehicles: the presets, uploaded vehicle files (our JSON or a CommonRoad YAML), and validation.

An upload is validated by the core (an impossible parameter set is a 422 naming the key), stored
by ``runtime.vehicles`` under a server-generated id ('v-' + 12 hex digits) and then usable as the
``vehicle`` of any request. Cross-site posts are refused in front of every route (``middleware.Guard``).
"""

from __future__ import annotations

from typing import Any

from fastapi import APIRouter, Body, File, Form, Path, UploadFile
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response

from nearlimits.core import NearLimitsError, VehicleParams
from nearlimits.services.inputs import resolve_vehicle
from nearlimits.storage.vehicles import Entry, VehicleStore

from .. import schemas
from ..deps import RuntimeDep
from ..errors import ApiError
from ..uploads import client_filename, read_upload, store_upload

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


def _file_detail(entry: Entry, v: VehicleParams) -> schemas.VehicleFileDetail:
    info = entry.info
    return schemas.VehicleFileDetail(
        **_detail(v).model_dump(),
        id=entry.id,
        source=entry.source,
        format=info.get("format", "preset") if entry.source == "uploaded" else "preset",
        unused=list(info.get("unused") or []),
        notes=list(info.get("notes") or []),
    )


def find_entry(store: VehicleStore, name: str) -> Entry:
    """The store's entry of a vehicle id, or the API's 404 naming it."""
    try:
        return store.find_vehicle(name)
    except NearLimitsError as exc:
        raise ApiError(404, "name", str(exc)) from None


@router.get("", response_model=list[schemas.VehicleListItem], summary="The presets and the uploaded vehicles")
async def list_vehicles(runtime: RuntimeDep) -> list[schemas.VehicleListItem]:
    out = []
    for entry in runtime.vehicles.entries("vehicle"):
        try:
            v = await run_in_threadpool(runtime.vehicles.vehicle, entry.id)
        except NearLimitsError:
            continue  # a stored file another process is deleting right now
        out.append(
            schemas.VehicleListItem(
                id=entry.id,
                name=v.name,
                source=entry.source,
                mass_kg=v.mass_kg,
                wheelbase_m=v.wheelbase_m,
                drive=v.drive,
            )
        )
    return out


@router.post(
    "/upload",
    response_model=schemas.VehicleFileDetail,
    status_code=201,
    summary="Upload a vehicle: our JSON (VehicleParams fields; 'tire' may be a tire id) or a CommonRoad YAML",
    responses={413: {"model": schemas.ErrorResponse}, 507: {"model": schemas.ErrorResponse}},
)
async def upload_vehicle(
    runtime: RuntimeDep,
    file: UploadFile = File(..., description="UTF-8 JSON or CommonRoad parameters_vehicle<N>.yaml"),
    name: str | None = Form(None, max_length=64, description="Display name (default: the file's name field or stem)"),
) -> schemas.VehicleFileDetail:
    data = await read_upload(file, runtime.limits.max_upload_bytes)
    filename = client_filename(file, "vehicle.json")
    entry, vehicle = await store_upload(runtime.vehicles.add_vehicle, data, filename, name or None)
    return _file_detail(entry, vehicle)


@router.get(
    "/{name}",
    response_model=schemas.VehicleFileDetail,
    summary="One preset or uploaded vehicle with all its parameters",
    responses={404: {"model": schemas.ErrorResponse}},
)
async def get_vehicle(
    runtime: RuntimeDep,
    name: str = Path(..., pattern=schemas.NAME_PATTERN, description="Preset name or uploaded vehicle id"),
) -> schemas.VehicleFileDetail:
    entry = find_entry(runtime.vehicles, name)
    return _file_detail(entry, await run_in_threadpool(runtime.vehicles.vehicle, entry.id))


@router.delete(
    "/{name}",
    status_code=204,
    summary="Delete an uploaded vehicle (presets stay)",
    responses={404: {"model": schemas.ErrorResponse}, 403: {"model": schemas.ErrorResponse}},
)
async def delete_vehicle(
    runtime: RuntimeDep, name: str = Path(..., pattern=schemas.NAME_PATTERN, description="Uploaded vehicle id")
) -> Response:
    entry = find_entry(runtime.vehicles, name)
    if entry.source != "uploaded":
        raise ApiError(403, "name", f"{name!r} is a preset; only uploaded vehicles can be deleted")
    await run_in_threadpool(runtime.vehicles.delete, entry)
    return Response(status_code=204)


@router.post(
    "/validate",
    response_model=schemas.VehicleDetail,
    summary="Validate a custom vehicle (missing fields take the berline's values)",
)
async def validate_vehicle(
    runtime: RuntimeDep,
    vehicle: dict[str, Any] = Body(..., description="VehicleParams fields, SI units (steer_max_deg accepted)"),
) -> schemas.VehicleDetail:
    return _detail(resolve_vehicle(vehicle, runtime.vehicles))
