"""Background jobs: closed-loop drives and planner comparisons (POST -> id, GET -> progress/result)."""

from __future__ import annotations

import time

from fastapi import APIRouter, Path, Query, Request

from .. import compute, schemas
from ..app import ApiError, state

router = APIRouter(prefix="/api/jobs", tags=["jobs"])
JOB_ID = r"^[0-9a-f]{32}$"


def _created(job) -> schemas.JobCreated:
    return schemas.JobCreated(id=job.id, kind=job.kind, status=job.status, url=f"/api/jobs/{job.id}")


def _check_run(request: Request, req: schemas.CompareRequest):
    st = state(request)
    if req.laps > st.settings.max_laps:
        raise ApiError(422, "laps", f"must be <= {st.settings.max_laps} on this server (NEARLIMITS_MAX_LAPS), got {req.laps}")
    compute.resolve_vehicle(req.vehicle)
    if req.approximation is not None:
        compute.resolve_approximation(req.approximation)
    compute.core_module("drive")
    st.tracks.find(req.track)
    return st


_ERRORS = {404: {"model": schemas.ErrorResponse}, 429: {"model": schemas.ErrorResponse}, 501: {"model": schemas.ErrorResponse}}


@router.post("/drive", response_model=schemas.JobCreated, status_code=202, responses=_ERRORS,
             summary="Drive laps of a circuit in closed loop (9-DoF plant, chosen MPC planner)")
async def drive(req: schemas.DriveRequest, request: Request) -> schemas.JobCreated:
    st = _check_run(request, req)
    tracks = st.tracks
    return _created(st.jobs.submit("drive", lambda ctx: compute.drive(req, tracks.load(req.track), ctx)))


@router.post("/compare", response_model=schemas.JobCreated, status_code=202, responses=_ERRORS,
             summary="Drive the same laps with the 2DI and the kinematic planner")
async def compare(req: schemas.CompareRequest, request: Request) -> schemas.JobCreated:
    st = _check_run(request, req)
    tracks = st.tracks
    return _created(st.jobs.submit("compare", lambda ctx: compute.compare(req, tracks.load(req.track), ctx)))


def _job(request: Request, job_id: str):
    job = state(request).jobs.get(job_id)
    if job is None:
        raise ApiError(404, "id", f"no job {job_id!r} (finished jobs are kept for a while, then forgotten)")
    return job


@router.get("/{job_id}", response_model=schemas.JobStatus, responses={404: {"model": schemas.ErrorResponse}},
            summary="Status, progress and (once succeeded) the result of a job")
async def get_job(request: Request, job_id: str = Path(..., pattern=JOB_ID),
                  result: bool = Query(True, description="Include the result (false: status only)")) -> schemas.JobStatus:
    return schemas.JobStatus(**_job(request, job_id).as_dict(with_result=result))


@router.delete("/{job_id}", response_model=schemas.JobStatus, responses={404: {"model": schemas.ErrorResponse}},
               summary="Cancel a job (a running one stops at its next replan)")
async def cancel_job(request: Request, job_id: str = Path(..., pattern=JOB_ID)) -> schemas.JobStatus:
    _job(request, job_id)
    return schemas.JobStatus(**state(request).jobs.cancel(job_id).as_dict(with_result=False))


# Hidden jobs for tests and bench/load_test.py (NEARLIMITS_ENABLE_DEBUG_ROUTES=true only).
def _debug(request: Request):
    st = state(request)
    if not st.settings.enable_debug_routes:
        raise ApiError(404, None, "Not Found")
    return st


@router.post("/debug/sleep", include_in_schema=False, status_code=202)
async def debug_sleep(request: Request, seconds: float = Query(1.0, ge=0.0, le=60.0)) -> schemas.JobCreated:
    def work(ctx):
        t0 = time.monotonic()
        while time.monotonic() - t0 < seconds:
            ctx.progress((time.monotonic() - t0) / max(seconds, 1e-9))
            time.sleep(0.01)
        return {"slept_s": seconds}

    return _created(_debug(request).jobs.submit("debug-sleep", work))


@router.post("/debug/fail", include_in_schema=False, status_code=202)
async def debug_fail(request: Request) -> schemas.JobCreated:
    def work(ctx):
        raise RuntimeError("deliberate failure (debug route)")

    return _created(_debug(request).jobs.submit("debug-fail", work))
