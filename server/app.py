"""The FastAPI application: ``create_app(settings)`` wires routers, error handlers, pools and viewer.

Errors always come back as ``{"detail": [{"field": ..., "message": ...}]}``: request validation and
NearLimitsError are 422 naming the field and its bound, unknown ids 404, a full job queue 429, a
core feature missing from this build 501; anything else is a bug: logged, and a short 500.
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
from importlib import resources
from pathlib import Path
from typing import Any, Optional

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import FileResponse, JSONResponse
from fastapi.staticfiles import StaticFiles
from starlette.exceptions import HTTPException as StarletteHTTPException

from nearlimits.core import NearLimitsError

from . import schemas
from .cache import LRUCache
from .compute import MissingFeature
from .io import write_json
from .jobs import JobManager, QueueFull, RequestPool
from .settings import Settings
from .track_store import TrackStore, UnknownTrack

log = logging.getLogger("nearlimits.server")


class ApiError(Exception):
    """An HTTP error with the API's error shape."""

    def __init__(self, status: int, field: Optional[str], message: str):
        self.status, self.field, self.message = status, field, message
        super().__init__(message)


@dataclasses.dataclass
class AppState:
    settings: Settings
    cache: LRUCache
    jobs: JobManager
    requests: RequestPool
    tracks: TrackStore
    viewer: Any = None


def state(request: Request) -> AppState:
    return request.app.state.nearlimits


def _error(status: int, field: Optional[str], message: str, headers: dict | None = None) -> JSONResponse:
    return JSONResponse({"detail": [{"field": field, "message": message}]}, status_code=status, headers=headers)


def _field_of(loc: tuple) -> Optional[str]:
    parts = [str(p) for p in loc if p not in ("body", "query", "path", "header", "form", "cookie")]
    return ".".join(parts) or (str(loc[0]) if loc else None)


def _install_error_handlers(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError):
        items = []
        for err in exc.errors():
            msg = err.get("msg", "invalid value")
            if "input" in err and err.get("type") not in ("missing", "json_invalid") and not isinstance(err["input"], (dict, list)) and "got " not in msg:
                msg = f"{msg} (got {repr(err['input'])[:80]})"
            items.append({"field": _field_of(tuple(err.get("loc", ()))), "message": msg})
        return JSONResponse({"detail": items}, status_code=422)

    @app.exception_handler(ApiError)
    async def _api(request: Request, exc: ApiError):
        return _error(exc.status, exc.field, exc.message)

    @app.exception_handler(UnknownTrack)
    async def _unknown_track(request: Request, exc: UnknownTrack):
        return _error(404, "track", str(exc))

    @app.exception_handler(NearLimitsError)
    async def _nearlimits(request: Request, exc: NearLimitsError):
        return _error(422, getattr(exc, "field", None), str(exc))

    @app.exception_handler(QueueFull)
    async def _queue_full(request: Request, exc: QueueFull):
        return _error(429, None, f"jobs: {exc}", headers={"Retry-After": "5"})

    @app.exception_handler(MissingFeature)
    async def _missing(request: Request, exc: MissingFeature):
        return _error(501, None, str(exc))

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        detail = exc.detail if isinstance(exc.detail, str) else str(exc.detail)
        return _error(exc.status_code, None, detail, headers=getattr(exc, "headers", None))

    @app.exception_handler(Exception)
    async def _bug(request: Request, exc: Exception):
        log.exception("unhandled error on %s %s", request.method, request.url.path)
        return _error(500, None, f"internal error ({type(exc).__name__}); it was logged, please report it")


def _static_dir() -> Path:
    return Path(str(resources.files("nearlimits.static")))


def create_app(settings: Settings | None = None) -> FastAPI:
    """The API, landing page and (when enabled and installed) the viser views at /viewer/."""
    from nearlimits import __version__

    from .routers import approximation, envelope, health, jobs, tracks, vehicles

    settings = settings or Settings()
    data_dir = Path(settings.data_dir)
    st = AppState(
        settings=settings,
        cache=LRUCache(settings.cache_size),
        jobs=JobManager(settings.worker_count, settings.max_pending_jobs, settings.max_kept_jobs,
                        results_dir=data_dir / "jobs", write_json=write_json),
        requests=RequestPool(settings.worker_count),
        tracks=TrackStore(data_dir / "tracks"),
    )

    @contextlib.asynccontextmanager
    async def lifespan(app: FastAPI):
        st.jobs.reopen()
        st.requests.reopen()
        try:
            yield
        finally:
            st.jobs.shutdown(wait=False)
            st.requests.shutdown()
            if st.viewer is not None:
                with contextlib.suppress(Exception):
                    st.viewer.stop()

    app = FastAPI(
        title="nearlimits",
        version=__version__,
        description=("Feasible-acceleration envelopes of a 9-DoF car model, the paper's convex approximation, "
                     "circuits and closed-loop MPC runs (Altche, Polack & de La Fortelle, IEEE IV 2017). "
                     "SI units, radians; request fields are named like the CLI flags."),
        lifespan=lifespan,
        responses={422: {"model": schemas.ErrorResponse, "description": "A field out of its bound (the field is named)"}},
    )
    app.state.nearlimits = st
    _install_error_handlers(app)
    for module in (health, vehicles, envelope, approximation, tracks, jobs):
        app.include_router(module.router)

    static = _static_dir()
    app.mount("/static", StaticFiles(directory=static), name="static")

    @app.get("/", include_in_schema=False)
    async def landing() -> FileResponse:
        return FileResponse(static / "index.html", media_type="text/html")

    if settings.enable_viewer:
        try:
            from .viewer import attach_viewer
        except ModuleNotFoundError as exc:
            if exc.name != "nearlimits.server.viewer":
                raise
            log.warning("viewer: nearlimits.server.viewer is not installed; /viewer/ is unavailable")
        else:
            st.viewer = attach_viewer(app, settings)
    return app
