"""The API's error shape and its exception handlers.

Errors always come back as ``{"detail": [{"field": ..., "message": ...}]}``: request validation and
NearLimitsError are 422 naming the field and its bound, unknown ids 404, a full job queue 429;
anything else is a bug: logged, and a short 500.
"""

from __future__ import annotations

import logging

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from nearlimits.core import NearLimitsError
from nearlimits.services import QueueFull
from nearlimits.storage import UnknownTrack

log = logging.getLogger("nearlimits.server")


class ApiError(Exception):
    """An HTTP error with the API's error shape."""

    def __init__(self, status: int, field: str | None, message: str):
        self.status, self.field, self.message = status, field, message
        super().__init__(message)


def error_response(status: int, field: str | None, message: str, headers: dict | None = None) -> JSONResponse:
    return JSONResponse({"detail": [{"field": field, "message": message}]}, status_code=status, headers=headers)


def _field_of(loc: tuple) -> str | None:
    parts = [str(p) for p in loc if p not in ("body", "query", "path", "header", "form", "cookie")]
    return ".".join(parts) or (str(loc[0]) if loc else None)


def _validation_items(exc: RequestValidationError) -> list[dict]:
    items = []
    for err in exc.errors():
        msg = err.get("msg", "invalid value")
        shown = "input" in err and err.get("type") not in ("missing", "json_invalid")
        if shown and not isinstance(err["input"], (dict, list)) and "got " not in msg:
            msg = f"{msg} (got {repr(err['input'])[:80]})"
        items.append({"field": _field_of(tuple(err.get("loc", ()))), "message": msg})
    return items


def install_error_handlers(app: FastAPI) -> None:
    """Map every exception a route may raise to the API's error shape."""

    @app.exception_handler(RequestValidationError)
    async def _validation(request: Request, exc: RequestValidationError):
        return JSONResponse({"detail": _validation_items(exc)}, status_code=422)

    @app.exception_handler(ApiError)
    async def _api(request: Request, exc: ApiError):
        return error_response(exc.status, exc.field, exc.message)

    @app.exception_handler(UnknownTrack)
    async def _unknown_track(request: Request, exc: UnknownTrack):
        return error_response(404, "track", str(exc))

    @app.exception_handler(NearLimitsError)
    async def _nearlimits(request: Request, exc: NearLimitsError):
        return error_response(422, getattr(exc, "field", None), str(exc))

    @app.exception_handler(QueueFull)
    async def _queue_full(request: Request, exc: QueueFull):
        return error_response(429, None, f"jobs: {exc}", headers={"Retry-After": "5"})

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        detail = exc.detail if isinstance(exc.detail, str) else str(exc.detail)
        return error_response(exc.status_code, None, detail, headers=getattr(exc, "headers", None))

    @app.exception_handler(Exception)
    async def _bug(request: Request, exc: Exception):
        log.exception("unhandled error on %s %s", request.method, request.url.path)
        return error_response(500, None, f"internal error ({type(exc).__name__}); it was logged, please report it")
