"""Trajectory checks: a job judging anyone's trajectory against the 9-DoF car (``nearlimits check``
as an API job; docs/checking.md). The report (JSON with per-point arrays, and Markdown) is the
job's result: poll ``GET /api/jobs/{id}``.

The file comes as text inside a JSON body, never as a form: FastAPI refuses a body that is not
``application/json`` (422), and a page of another site cannot send that content type without the
browser's preflight, so no cross-site form can start a check.
"""

from __future__ import annotations

from fastapi import APIRouter
from fastapi.concurrency import run_in_threadpool

from nearlimits.services import checks as check_service
from nearlimits.services.inputs import resolve_approximation, resolve_vehicle

from .. import schemas
from ..deps import ClientDep, RuntimeDep
from ..errors import ApiError
from .racelines import created

router = APIRouter(tags=["checks"])


@router.post(
    "/api/jobs/check",
    response_model=schemas.JobCreated,
    status_code=202,
    responses={
        404: {"model": schemas.ErrorResponse},
        413: {"model": schemas.ErrorResponse},
        429: {"model": schemas.ErrorResponse},
    },
    summary="Check a trajectory (its text in the body) against the car's limits and drive it on the 9-DoF car",
)
async def check(req: schemas.CheckRequest, runtime: RuntimeDep, client: ClientDep) -> schemas.JobCreated:
    limit = runtime.limits.max_upload_bytes
    size = len(req.text.encode("utf-8"))
    if size > limit:
        raise ApiError(413, "text", f"must be at most {limit} bytes (NEARLIMITS_MAX_UPLOAD_BYTES), got {size}")
    vehicle = resolve_vehicle(req.vehicle, runtime.vehicles)
    approx = resolve_approximation(req.approximation.model_dump() if req.approximation is not None else None)
    track = None
    if req.track is not None:
        runtime.tracks.find(req.track)  # an unknown id is a 404 before anything is queued
        track = await run_in_threadpool(runtime.tracks.load, req.track)
    inputs = check_service.CheckInputs(
        text=req.text,
        vehicle=vehicle,
        approximation=approx,
        name=req.filename,
        mu=req.mu,
        track=track,
        simulate=req.simulate,
        hull=req.hull,
        qss_share=req.qss_share,
        closed=req.closed,
        max_bytes=limit,
    )
    prepared = await run_in_threadpool(check_service.prepare, inputs)  # a bad file: 422 naming column and row
    return created(check_service.submit(runtime, inputs, prepared, client=client, expires_idle=True))
