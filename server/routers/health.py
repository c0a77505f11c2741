"""GET /api/health: liveness, version, load and which core features this build has."""

from __future__ import annotations

from fastapi import APIRouter, Request

from .. import schemas
from ..app import state
from ..compute import capabilities

router = APIRouter(prefix="/api", tags=["health"])


@router.get("/health", response_model=schemas.Health, summary="Liveness, load and capabilities")
async def health(request: Request) -> schemas.Health:
    from nearlimits import __version__

    st = state(request)
    queued, running = st.jobs.counts()
    s = st.settings
    return schemas.Health(
        version=__version__, active_requests=st.requests.active, jobs_queued=queued, jobs_running=running,
        viewer=st.viewer is not None, capabilities=capabilities(),
        limits={"max_samples": s.max_samples, "json_max_samples": s.json_max_samples, "max_laps": s.max_laps,
                "max_horizon_s": s.max_horizon_s, "max_upload_bytes": s.max_upload_bytes,
                "worker_count": s.worker_count, "max_pending_jobs": s.max_pending_jobs},
    )
