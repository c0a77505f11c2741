"""Race lines: a job computing the minimum-curvature or minimum-time line of a circuit with its QSS
speed profile (``nearlimits raceline`` as an API job), and its TUM trajectory CSV for download."""

from __future__ import annotations

from fastapi import APIRouter, Path
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import PlainTextResponse

from nearlimits.services import Job
from nearlimits.services import racelines as raceline_service
from nearlimits.services.inputs import resolve_approximation, resolve_vehicle

from .. import schemas
from ..deps import ClientDep, RuntimeDep
from ..errors import ApiError

router = APIRouter(tags=["racelines"])
JOB_ID = r"^[0-9a-f]{32}$"
_ERRORS = {404: {"model": schemas.ErrorResponse}, 429: {"model": schemas.ErrorResponse}}


def created(job: Job) -> schemas.JobCreated:
    """The 202 body of a submitted job."""
    return schemas.JobCreated(id=job.id, kind=job.kind, status=job.status, url=f"/api/jobs/{job.id}")


@router.post(
    "/api/jobs/raceline",
    response_model=schemas.JobCreated,
    status_code=202,
    responses=_ERRORS,
    summary="Race line of a circuit with its QSS speed profile (poll GET /api/jobs/{id}; CSV at "
    "GET /api/racelines/{id}.csv)",
)
async def raceline(req: schemas.RaceLineRequest, runtime: RuntimeDep, client: ClientDep) -> schemas.JobCreated:
    vehicle = resolve_vehicle(req.vehicle, runtime.vehicles)
    approx = resolve_approximation(req.approximation.model_dump() if req.approximation is not None else None)
    runtime.tracks.find(req.track)  # an unknown id is a 404 before anything is queued
    track = await run_in_threadpool(runtime.tracks.load, req.track)
    inputs = raceline_service.RaceLineInputs(
        track=track,
        vehicle=vehicle,
        approximation=approx,
        method=req.method,
        mu=req.mu,
        margin_m=req.margin_m,
        step_m=req.step_m,
        track_id=req.track,
        drive_curve=req.drive_curve,
    )
    return created(raceline_service.submit(runtime, inputs, client=client, expires_idle=True))


@router.get(
    "/api/racelines/{job_id}.csv",
    response_class=PlainTextResponse,
    responses={404: {"model": schemas.ErrorResponse}, 409: {"model": schemas.ErrorResponse}},
    summary="TUM traj_race_cl.csv of a finished race-line job (s_m; x_m; y_m; psi_rad (0 = north); "
    "kappa_radpm; vx_mps; ax_mps2)",
)
async def raceline_csv(runtime: RuntimeDep, job_id: str = Path(..., pattern=JOB_ID)) -> PlainTextResponse:
    job = runtime.jobs.get(job_id)
    if job is None or job.kind != "raceline":
        entry = runtime.racelines.for_job(job_id)
        if entry is None:
            raise ApiError(404, "id", f"no race-line job {job_id!r} (finished jobs are kept for a while)")
        result = entry.result
    elif job.status != "succeeded":
        raise ApiError(409, "id", f"race-line job {job_id!r} is {job.status}, not succeeded: no CSV")
    else:
        result = job.result
    name = f"traj_race_cl_{result['method']}_{job_id[:8]}.csv"
    return PlainTextResponse(
        result["trajectory_csv"],
        media_type="text/csv; charset=utf-8",
        headers={"Content-Disposition": f'attachment; filename="{name}"'},
    )
