"""GET /api/health: liveness, version, load and this server's limits."""

from __future__ import annotations

from fastapi import APIRouter

from nearlimits import __version__

from .. import schemas
from ..deps import RuntimeDep, SettingsDep, ViewerDep

router = APIRouter(prefix="/api", tags=["health"])

CAPABILITIES = {"envelope": True, "tracks": True, "drive": True, "fitting": True}
"""Every build has every feature; the field stays because clients read it."""


@router.get("/health", response_model=schemas.Health, summary="Liveness, load and limits")
async def health(runtime: RuntimeDep, settings: SettingsDep, viewer: ViewerDep) -> schemas.Health:
    queued, running = runtime.jobs.counts()
    s = settings
    return schemas.Health(
        version=__version__,
        active_requests=runtime.requests.active,
        jobs_queued=queued,
        jobs_running=running,
        viewer=viewer is not None,
        capabilities=dict(CAPABILITIES),
        limits={
            "max_samples": s.max_samples,
            "json_max_samples": s.json_max_samples,
            "max_laps": s.max_laps,
            "max_horizon_s": s.max_horizon_s,
            "max_upload_bytes": s.max_upload_bytes,
            "worker_count": s.worker_count,
            "max_pending_jobs": s.max_pending_jobs,
            "max_jobs_per_client": s.max_jobs_per_client,
            "max_queued_requests": s.max_queued_requests,
            "max_requests_per_client": s.max_requests_per_client,
            "request_timeout_s": s.request_timeout_s,
            "job_timeout_s": s.job_timeout_s,
            "job_idle_expiry_s": s.job_idle_expiry_s,
            "max_body_bytes": s.max_body_bytes,
            "max_track_length_m": s.max_track_length_m,
            "max_track_points": s.max_track_points,
        },
    )
