"""Background jobs: closed-loop drives and planner comparisons (POST -> id, GET -> progress/result).

``GET /api/jobs`` lists every kept job whatever submitted it: the API, or the viewer's Drive button.
"""

from __future__ import annotations

import time

from fastapi import APIRouter, Path, Query
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response

from nearlimits.core.planners import Obstacle
from nearlimits.services import DriveInputs, Job, Runtime
from nearlimits.services.inputs import resolve_approximation, resolve_vehicle

from .. import schemas
from ..deps import ClientDep, RuntimeDep, SettingsDep
from ..errors import ApiError
from .envelope import checked_query, envelope_content

router = APIRouter(prefix="/api/jobs", tags=["jobs"])
JOB_ID = r"^[0-9a-f]{32}$"


def _created(job: Job) -> schemas.JobCreated:
    return schemas.JobCreated(id=job.id, kind=job.kind, status=job.status, url=f"/api/jobs/{job.id}")


async def _inputs(runtime: Runtime, req: schemas.CompareRequest, planner: str = "2di") -> DriveInputs:
    """Validated inputs of a drive or compare request (the track is parsed here, off the event loop,
    so an unknown id or a bad field is a 404 / 422 before anything is queued)."""
    runtime.limits.check_laps(req.laps)
    vehicle = resolve_vehicle(req.vehicle, runtime.vehicles)
    approx = resolve_approximation(req.approximation.model_dump()) if req.approximation is not None else None
    runtime.tracks.find(req.track)
    return DriveInputs(
        track=await run_in_threadpool(runtime.tracks.load, req.track),
        planner=planner,
        vehicle=vehicle,
        laps=req.laps,
        obstacles=tuple(Obstacle(s_m=o.s_m, n_m=o.n_m, radius_m=o.radius_m) for o in req.obstacles),
        approximation=approx,
        replan_hz=req.replan_hz,
        max_time_s=req.max_time_s,
        distance_m=req.distance_m,
        mu=req.mu,
        viability=req.viability,
    )


_ERRORS = {404: {"model": schemas.ErrorResponse}, 429: {"model": schemas.ErrorResponse}}


@router.get("", response_model=list[schemas.JobSummary], summary="Every kept job (API and viewer), oldest first")
async def list_jobs(runtime: RuntimeDep) -> list[schemas.JobSummary]:
    return [
        schemas.JobSummary(id=j.id, kind=j.kind, status=j.status, progress=j.progress, created_at=j.created_at)
        for j in runtime.jobs.list()
    ]


@router.post(
    "/drive",
    response_model=schemas.JobCreated,
    status_code=202,
    responses=_ERRORS,
    summary="Drive laps of a circuit in closed loop (9-DoF plant, chosen MPC planner)",
)
async def drive(req: schemas.DriveRequest, runtime: RuntimeDep, client: ClientDep) -> schemas.JobCreated:
    return _created(runtime.submit_drive(await _inputs(runtime, req, req.planner), client, expires_idle=True))


@router.post(
    "/compare",
    response_model=schemas.JobCreated,
    status_code=202,
    responses=_ERRORS,
    summary="Drive the same laps with the 2DI and the kinematic planner",
)
async def compare(req: schemas.CompareRequest, runtime: RuntimeDep, client: ClientDep) -> schemas.JobCreated:
    return _created(runtime.submit_compare(await _inputs(runtime, req), client, expires_idle=True))


@router.post(
    "/envelope",
    response_model=schemas.JobCreated,
    status_code=202,
    responses=_ERRORS,
    summary="Sample an envelope as a job (for one too costly for a request; poll GET /api/jobs/{id})",
)
async def envelope_job(req: schemas.EnvelopeRequest, runtime: RuntimeDep, client: ClientDep) -> schemas.JobCreated:
    """The result is POST /api/envelope's JSON answer; points only up to the server's json_max_samples."""
    query = checked_query(runtime, req, want_npz=False, as_job=True)

    def work(ctx):
        result = runtime.envelopes.get(query, ctx.progress)
        return envelope_content(result, req, False, query.vehicle.name)

    return _created(runtime.jobs.submit("envelope", work, client, expires_idle=True))


def _job(runtime: Runtime, job_id: str) -> Job:
    job = runtime.jobs.get(job_id)
    if job is None:
        raise ApiError(404, "id", f"no job {job_id!r} (finished jobs are kept for a while, then forgotten)")
    return job


@router.get(
    "/{job_id}",
    response_model=schemas.JobStatus,
    responses={404: {"model": schemas.ErrorResponse}},
    summary="Status, progress and (once succeeded) the result of a job (polling keeps it alive)",
)
async def get_job(
    runtime: RuntimeDep,
    job_id: str = Path(..., pattern=JOB_ID),
    result: bool = Query(True, description="Include the result (false: status only)"),
) -> schemas.JobStatus:
    job = _job(runtime, job_id)
    if result and job.result_bytes > 1_000_000:
        # A large result (a replay of many laps) is encoded off the event loop, without the model.
        text = await run_in_threadpool(lambda: schemas.JobStatus(**job.as_dict(with_result=True)).model_dump_json())
        return Response(text, media_type="application/json")
    return schemas.JobStatus(**job.as_dict(with_result=result))


@router.delete(
    "/{job_id}",
    response_model=schemas.JobStatus,
    responses={404: {"model": schemas.ErrorResponse}},
    summary="Cancel a job (a running one stops at its next replan)",
)
async def cancel_job(runtime: RuntimeDep, job_id: str = Path(..., pattern=JOB_ID)) -> schemas.JobStatus:
    _job(runtime, job_id)
    return schemas.JobStatus(**runtime.jobs.cancel(job_id).as_dict(with_result=False))


# Hidden jobs for tests and bench/load_test.py (NEARLIMITS_ENABLE_DEBUG_ROUTES=true only).
def _debug(runtime: Runtime, settings) -> Runtime:
    if not settings.enable_debug_routes:
        raise ApiError(404, None, "Not Found")
    return runtime


@router.post("/debug/sleep", include_in_schema=False, status_code=202)
async def debug_sleep(
    runtime: RuntimeDep, settings: SettingsDep, client: ClientDep, seconds: float = Query(1.0, ge=0.0, le=60.0)
) -> schemas.JobCreated:
    def work(ctx):
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            ctx.progress((time.monotonic() - t0) / max(seconds, 1e-9))
            time.sleep(0.01)
        return {"slept_s": seconds}

    return _created(_debug(runtime, settings).jobs.submit("debug-sleep", work, client, expires_idle=True))


@router.post("/debug/fail", include_in_schema=False, status_code=202)
async def debug_fail(runtime: RuntimeDep, settings: SettingsDep) -> schemas.JobCreated:
    def work(ctx):
        raise RuntimeError("deliberate failure (debug route)")

    return _created(_debug(runtime, settings).jobs.submit("debug-fail", work))


@router.get("/debug/raise", include_in_schema=False)
async def debug_raise(runtime: RuntimeDep, settings: SettingsDep) -> None:
    """A bug on purpose: the 500 path (logged once, the connection kept)."""
    _debug(runtime, settings)
    raise RuntimeError("deliberate error (debug route)")
