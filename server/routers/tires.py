"""Tires: the shipped Pacejka property files and uploaded ``.tir`` files (MF 5.2, 6.1, 6.2).

An upload is parsed and checked by ``storage.tir`` (a missing coefficient or a tire with no peak
is a 422 naming SECTION.KEY), stored as sent under a server-generated id ('t-' + 12 hex digits),
and then usable as a request's ``tire`` (or a vehicle object's ``"tire"``).
"""

from __future__ import annotations

from fastapi import APIRouter, File, Form, Path, UploadFile
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response

from nearlimits.core import NearLimitsError, TireParams
from nearlimits.core.tire import peak_lateral_force_n, peak_longitudinal_force_n
from nearlimits.storage.vehicles import TIRE_ID_PATTERN, Entry, VehicleStore

from .. import schemas
from ..deps import RuntimeDep
from ..errors import ApiError
from ..uploads import client_filename, read_upload, store_upload

router = APIRouter(prefix="/api/tires", tags=["tires"])


def _summary(entry: Entry, tire: TireParams) -> dict:
    fz = tire.fz_nominal_n
    return dict(
        id=entry.id,
        name=entry.name,
        source=entry.source,
        fz_nominal_n=fz,
        unloaded_radius_m=tire.unloaded_radius_m,
        peak_mu_x=peak_longitudinal_force_n(fz, 1.0, tire) / fz,
        peak_mu_y=peak_lateral_force_n(fz, 1.0, tire) / fz,
    )


def _detail(entry: Entry, tire: TireParams) -> schemas.TireDetail:
    info = entry.info
    return schemas.TireDetail(
        **_summary(entry, tire),
        params=tire.to_dict(),
        fittyp=info.get("fittyp"),
        tyreside=info.get("tyreside"),
        unused=list(info.get("unused") or []),
        notes=list(info.get("notes") or []),
    )


def _entry(store: VehicleStore, tire_id: str) -> Entry:
    try:
        return store.find_tire(tire_id)
    except NearLimitsError as exc:
        raise ApiError(404, "tire_id", str(exc)) from None


@router.get("", response_model=list[schemas.TireSummary], summary="The shipped and the uploaded tires")
async def list_tires(runtime: RuntimeDep) -> list[schemas.TireSummary]:
    out = []
    for entry in runtime.vehicles.entries("tire"):
        try:
            tire = await run_in_threadpool(runtime.vehicles.tire, entry.id)
        except NearLimitsError:
            continue  # a stored file another process is deleting right now
        out.append(schemas.TireSummary(**_summary(entry, tire)))
    return out


@router.post(
    "/upload",
    response_model=schemas.TireDetail,
    status_code=201,
    summary="Upload a Pacejka property file (.tir, MF 5.2 / 6.1 / 6.2)",
    responses={413: {"model": schemas.ErrorResponse}, 507: {"model": schemas.ErrorResponse}},
)
async def upload_tire(
    runtime: RuntimeDep,
    file: UploadFile = File(..., description="The .tir text; the server picks the stored file name"),
    name: str | None = Form(None, max_length=64, description="Display name (default: the file's stem)"),
) -> schemas.TireDetail:
    data = await read_upload(file, runtime.limits.max_upload_bytes)
    filename = client_filename(file, "tire.tir")
    entry, tire = await store_upload(runtime.vehicles.add_tire, data, filename, name or None)
    return _detail(entry, tire)


@router.get(
    "/{tire_id}",
    response_model=schemas.TireDetail,
    summary="One tire with all its coefficients",
    responses={404: {"model": schemas.ErrorResponse}},
)
async def get_tire(runtime: RuntimeDep, tire_id: str = Path(..., pattern=TIRE_ID_PATTERN)) -> schemas.TireDetail:
    entry = _entry(runtime.vehicles, tire_id)
    return _detail(entry, await run_in_threadpool(runtime.vehicles.tire, entry.id))


@router.delete(
    "/{tire_id}",
    status_code=204,
    summary="Delete an uploaded tire (shipped ones stay; vehicles uploaded with it keep their copy)",
    responses={404: {"model": schemas.ErrorResponse}, 403: {"model": schemas.ErrorResponse}},
)
async def delete_tire(runtime: RuntimeDep, tire_id: str = Path(..., pattern=TIRE_ID_PATTERN)) -> Response:
    entry = _entry(runtime.vehicles, tire_id)
    if entry.source != "uploaded":
        raise ApiError(403, "tire_id", f"{tire_id!r} is shipped; only uploaded tires can be deleted")
    await run_in_threadpool(runtime.vehicles.delete, entry)
    return Response(status_code=204)
