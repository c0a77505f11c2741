"""The API's error shape and its exception handlers.

Errors always come back as ``{"detail": [{"field": ..., "message": ...}]}``: request validation and
NearLimitsError are 422 naming the field and its bound, unknown ids 404, a bound on queued work 429
(naming the limit and its setting), a request over its wall-time cap 408, one estimated to exceed
it 413; anything else is a bug: logged once and a short 500 (``middleware.Guard``). Messages and
field names are clipped to :data:`MAX_MESSAGE_CHARS`, so an error never echoes a huge input back.
"""

from __future__ import annotations

import logging

from fastapi import FastAPI, Request
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.exceptions import HTTPException as StarletteHTTPException

from nearlimits.core import NearLimitsError
from nearlimits.services import QueueFull
from nearlimits.services.jobs import TimedOut
from nearlimits.services.runtime import TooCostly
from nearlimits.storage import UnknownTrack

log = logging.getLogger("nearlimits.server")

MAX_MESSAGE_CHARS = 400
"""Longest error message (and field name) sent back; the rest is cut and counted."""


def clip(text: str | None, limit: int = MAX_MESSAGE_CHARS) -> str | None:
    """``text`` cut to ``limit`` characters, saying how many were cut."""
    if text is None or len(text) <= limit:
        return text
    return f"{text[:limit]}... ({len(text) - limit} more characters cut)"


class ApiError(Exception):
    """An HTTP error with the API's error shape."""

    def __init__(self, status: int, field: str | None, message: str):
        self.status, self.field, self.message = status, field, message
        super().__init__(message)


def error_response(status: int, field: str | None, message: str, headers: dict | None = None) -> JSONResponse:
    body = {"detail": [{"field": clip(field, 120), "message": clip(message)}]}
    return JSONResponse(body, status_code=status, headers=headers)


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
        items.append({"field": clip(_field_of(tuple(err.get("loc", ()))), 120), "message": clip(msg)})
    return items[:20]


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

    @app.exception_handler(TooCostly)
    async def _too_costly(request: Request, exc: TooCostly):
        return error_response(413, exc.field, str(exc))

    @app.exception_handler(TimedOut)
    async def _timed_out(request: Request, exc: TimedOut):
        runtime = request.app.state.runtime
        cap = runtime.requests.timeout_s
        return error_response(
            408,
            None,
            f"the computation ran past the {cap:g} s cap per request (NEARLIMITS_REQUEST_TIMEOUT_S) and was "
            "stopped: ask for fewer samples, or submit it as a job (POST /api/jobs/envelope)",
        )

    @app.exception_handler(NearLimitsError)
    async def _nearlimits(request: Request, exc: NearLimitsError):
        return error_response(422, getattr(exc, "field", None), str(exc))

    @app.exception_handler(QueueFull)
    async def _queue_full(request: Request, exc: QueueFull):
        return error_response(429, exc.setting, str(exc), headers={"Retry-After": "5"})

    @app.exception_handler(StarletteHTTPException)
    async def _http(request: Request, exc: StarletteHTTPException):
        detail = exc.detail if isinstance(exc.detail, str) else str(exc.detail)
        return error_response(exc.status_code, None, detail, headers=getattr(exc, "headers", None))
