"""The one ASGI middleware in front of every route: host and origin checks, the body-size limit,
and the last-resort error handler.

In order, for each HTTP request (and the Host/Origin checks for websockets too):

1. **TrustedHost** (DNS rebinding): a Host outside ``Settings.host_names()`` gets 400;
2. **cross-site guard**: a POST / PUT / PATCH / DELETE that a browser says comes from another
   site's page (``clients.same_origin``) gets 403, so a page elsewhere cannot upload tracks or
   queue jobs through a visitor's browser; the viewer's websocket is checked the same way;
3. **body size**: a body over ``max_body_bytes`` gets 413, from its Content-Length before a byte
   is read, or as soon as a streamed body passes the bound (the rest is never buffered);
4. **errors**: an exception no handler took is logged once, with its traceback, and answered with a
   short 500 in the API's shape; the exception does not propagate, so uvicorn neither logs it a
   second time nor drops the keep-alive connection.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Awaitable, Callable, MutableMapping
from typing import Any

from .clients import header, host_allowed, same_origin
from .errors import clip

log = logging.getLogger("nearlimits.server")

Scope = MutableMapping[str, Any]
Message = MutableMapping[str, Any]
Receive = Callable[[], Awaitable[Message]]
Send = Callable[[Message], Awaitable[None]]

UNSAFE_METHODS = frozenset({"POST", "PUT", "PATCH", "DELETE"})


def _error_body(field: str | None, message: str) -> bytes:
    return json.dumps({"detail": [{"field": field, "message": clip(message)}]}).encode()


async def send_error(send: Send, status: int, field: str | None, message: str) -> None:
    body = _error_body(field, message)
    headers = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": body})


class Guard:
    """ASGI middleware: ``Guard(app, hosts=[...], origins=[...], max_body_bytes=...)``."""

    def __init__(self, app, hosts: list[str], origins: list[str], max_body_bytes: int):
        self.app = app
        self.hosts = hosts
        self.origins = origins
        self.max_body_bytes = int(max_body_bytes)

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        kind = scope["type"]
        if kind == "websocket":
            if not host_allowed(header(scope, b"host"), self.hosts) or not same_origin(scope, self.origins):
                await send({"type": "websocket.close", "code": 1008, "reason": "host or origin not allowed"})
                return
            await self.app(scope, receive, send)
            return
        if kind != "http":
            await self.app(scope, receive, send)
            return
        if not host_allowed(header(scope, b"host"), self.hosts):
            await send_error(
                send, 400, "host", "this Host is not served here (NEARLIMITS_ALLOWED_HOSTS lists the accepted names)"
            )
            return
        if scope.get("method") in UNSAFE_METHODS and not same_origin(scope, self.origins):
            await send_error(
                send,
                403,
                "origin",
                "cross-site request refused: send it from this server's own pages or without a browser "
                "(NEARLIMITS_ALLOWED_ORIGINS lists extra origins)",
            )
            return
        await self._guarded(scope, receive, send)

    def _too_large(self) -> str:
        return f"request body must be at most {self.max_body_bytes} bytes (NEARLIMITS_MAX_BODY_BYTES)"

    # One request's state machine (length check, counted receive, tracked send, catch-all); the
    # closures share `state`, splitting them would only pass it around.
    async def _guarded(self, scope: Scope, receive: Receive, send: Send) -> None:
        length = header(scope, b"content-length")
        if length is not None and length.strip().isdigit() and int(length) > self.max_body_bytes:
            await send_error(send, 413, "body", self._too_large())
            return
        state = {"received": 0, "started": False, "refused": False}

        async def counted_receive() -> Message:
            if state["refused"]:
                return {"type": "http.disconnect"}
            message = await receive()
            if message["type"] == "http.request":
                state["received"] += len(message.get("body", b""))
                if state["received"] > self.max_body_bytes:
                    state["refused"] = True
                    if not state["started"]:
                        state["started"] = True
                        await send_error(send, 413, "body", self._too_large())
                    return {"type": "http.disconnect"}
            return message

        async def tracked_send(message: Message) -> None:
            if state["refused"]:
                return  # our 413 went out; whatever the app says after it is dropped
            if message["type"] == "http.response.start":
                state["started"] = True
            await send(message)

        try:
            await self.app(scope, counted_receive, tracked_send)
        except Exception as exc:
            if state["refused"]:
                return  # the app noticed the body was cut short
            log.exception("unhandled error on %s %s", scope.get("method"), scope.get("path"))
            if not state["started"]:
                await send_error(
                    send, 500, None, f"internal error ({type(exc).__name__}); it was logged, please report it"
                )
