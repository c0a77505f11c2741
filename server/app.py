"""The FastAPI application: ``create_app(settings)`` builds the process's Runtime and wires routers,
error handlers (``errors.py``), the landing page and the viewer.

Routes reach the Runtime through ``deps.RuntimeDep``; ``app.state`` holds ``settings``,
``runtime`` and ``viewer`` (the viewer's handle, or None).
"""

from __future__ import annotations

import contextlib
import logging
from importlib import resources
from pathlib import Path

from fastapi import FastAPI
from fastapi.responses import FileResponse
from fastapi.staticfiles import StaticFiles

from nearlimits import __version__
from nearlimits.services import Limits, Runtime

from . import schemas
from .errors import install_error_handlers
from .middleware import Guard
from .routers import approximation, checks, envelope, health, jobs, racelines, tires, tracks, vehicles
from .settings import Settings
from .viewer import attach_viewer

log = logging.getLogger("nearlimits.server")


def runtime_for(settings: Settings, **functions) -> Runtime:
    """The Runtime the settings describe (``functions``: stand-in sampler / closed_loop / fitter)."""
    limits = Limits(
        max_samples=settings.max_samples,
        json_max_samples=settings.json_max_samples,
        max_laps=settings.max_laps,
        max_horizon_s=settings.max_horizon_s,
        max_upload_bytes=settings.max_upload_bytes,
        max_track_length_m=settings.max_track_length_m,
        max_track_points=settings.max_track_points,
        request_timeout_s=settings.request_timeout_s,
        sampling_substeps_per_s=settings.sampling_substeps_per_s,
    )
    return Runtime.create(
        Path(settings.data_dir),
        limits=limits,
        workers=settings.worker_count,
        max_pending_jobs=settings.max_pending_jobs,
        max_kept_jobs=settings.max_kept_jobs,
        cache_size=settings.cache_size,
        max_jobs_per_client=settings.max_jobs_per_client,
        job_timeout_s=settings.job_timeout_s,
        job_idle_expiry_s=settings.job_idle_expiry_s,
        max_kept_result_bytes=settings.max_kept_result_bytes,
        max_queued_requests=settings.max_queued_requests,
        max_requests_per_client=settings.max_requests_per_client,
        **functions,
    )


def _static_dir() -> Path:
    return Path(str(resources.files("nearlimits.static")))


def create_app(settings: Settings | None = None, runtime: Runtime | None = None) -> FastAPI:
    """The API, landing page and (when enabled) the viser views at /viewer/, on one Runtime."""
    settings = settings or Settings()
    runtime = runtime or runtime_for(settings)

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        runtime.start()
        try:
            yield
        finally:
            runtime.close()
            if app.state.viewer is not None:
                with contextlib.suppress(Exception):
                    app.state.viewer.stop()

    app = FastAPI(
        title="nearlimits",
        version=__version__,
        description=(
            "Feasible-acceleration envelopes of a 9-DoF car model, the paper's convex approximation, "
            "circuits and closed-loop MPC runs (Altche, Polack & de La Fortelle, IEEE IV 2017). "
            "SI units, radians; request fields are named like the CLI flags."
        ),
        lifespan=lifespan,
        responses={
            422: {"model": schemas.ErrorResponse, "description": "A field out of its bound (the field is named)"}
        },
    )
    app.state.settings = settings
    app.state.runtime = runtime
    app.state.viewer = None
    install_error_handlers(app)
    app.add_middleware(
        Guard, hosts=settings.host_names(), origins=settings.extra_origins(), max_body_bytes=settings.max_body_bytes
    )
    for module in (health, vehicles, tires, envelope, approximation, tracks, jobs, racelines, checks):
        app.include_router(module.router)

    static = _static_dir()
    app.mount("/static", StaticFiles(directory=static), name="static")

    @app.get("/", include_in_schema=False)
    async def landing() -> FileResponse:
        return FileResponse(static / "index.html", media_type="text/html")

    if settings.enable_viewer:
        app.state.viewer = attach_viewer(app, runtime, settings)
    return app
