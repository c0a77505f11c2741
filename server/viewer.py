"""The 3D viewer inside the FastAPI process: viser on its own port, reachable through FastAPI's.

``attach_viewer(app, runtime, settings)`` starts viser (its own thread and asyncio loop, in this process),
then adds to the app:

- ``GET /viewer/``: viser's self-contained client page (one index.html shipped inside the viser
  package, no external URLs), so the viewer works offline and in Docker;
- ``WS /viewer``: the page opens a websocket to its own URL without the trailing slash; this route
  relays it to viser's port (never anywhere else), passing viser's ``viser-v<version>`` subprotocol
  through; a socket whose Origin is another site (not this Host, nor NEARLIMITS_ALLOWED_ORIGINS) is
  closed before it is relayed.

So one port serves the API, the landing page and the viewer. viser also answers directly on its
own port; when that port is taken it silently binds the next free one, so the handle reports the
port actually bound (``port``) next to the one asked for (``requested_port``).
"""

from __future__ import annotations

import asyncio
import dataclasses
import gzip
import logging
import os
from pathlib import Path
from typing import Any

from fastapi import Request, WebSocket
from fastapi.responses import RedirectResponse, Response
from starlette.websockets import WebSocketDisconnect
from websockets.asyncio.client import connect
from websockets.exceptions import WebSocketException

from nearlimits.services import Runtime
from nearlimits.web.viewer_app import ViewerApp

from .clients import same_origin

log = logging.getLogger("nearlimits.viewer")

VIEWER_PATH = "/viewer/"
DEFAULT_VIEWER_PORT = 8080
_MAX_MESSAGE_BYTES = 50 * 1024 * 1024  # viser's own limit (large renders, big point clouds)


@dataclasses.dataclass
class ViewerHandle:
    """A running viewer: where it is and how to stop it."""

    port: int
    """Port viser actually listens on (its direct URL); may differ from requested_port."""
    url_path: str
    """Path of the viewer page on the FastAPI server, e.g. '/viewer/'."""
    requested_port: int
    host: str
    app: Any
    """The nearlimits.web.viewer_app.ViewerApp (its runtime, replay store, sessions)."""

    @property
    def moved(self) -> bool:
        """True when viser had to take another port than the one asked for."""
        return self.requested_port not in (0, self.port)

    def describe(self) -> str:
        """One line for the console: where the viewer is, and whether its port moved."""
        line = f"3D viewer at {self.url_path} (through the API port); viser's own port {self.port}"
        if self.moved:
            line += f" (port {self.requested_port} was taken)"
        return line

    def add_replay(self, name: str, replay, track=None) -> None:
        """Show a closed-loop replay (DriveResult.replay) in every tab's circuit view (through the
        runtime's replay registry, like every finished drive)."""
        self.app.runtime.replays.add(name, replay, track)

    def stop(self) -> None:
        self.app.stop()


def viser_client_page() -> bytes:
    """The viewer page: viser's client build, shipped in the installed viser package."""
    import viser

    return (Path(viser.__file__).resolve().parent / "client" / "build" / "index.html").read_bytes()


def attach_viewer(app, runtime: Runtime, settings=None) -> ViewerHandle:
    """Start viser in this process on ``runtime`` and serve it at /viewer/ on ``app``; returns its handle.

    Settings read (all optional, by attribute): ``viewer_host`` (default: ``host``, the API's
    interface, else 127.0.0.1), ``viewer_port`` (8080; 0 = any free port),
    ``viewer_warmup`` (default: env NEARLIMITS_VIEWER_WARMUP != "0"; samples the default envelope
    once in the background so the first tab does not wait for JIT compilation, 20-60 s on 2 CPU
    cores).
    """
    host = getattr(settings, "viewer_host", None) or getattr(settings, "host", None) or "127.0.0.1"
    port = int(getattr(settings, "viewer_port", DEFAULT_VIEWER_PORT))
    viewer = ViewerApp(runtime, host=host, port=port)
    warmup = getattr(settings, "viewer_warmup", None)
    if warmup is None:
        warmup = os.environ.get("NEARLIMITS_VIEWER_WARMUP", "1") != "0"
    if warmup:
        viewer.warm_up()
    handle = ViewerHandle(port=viewer.port, url_path=VIEWER_PATH, requested_port=port, host=host, app=viewer)
    if handle.moved:
        log.warning("viser: port %d is taken, listening on %d", port, handle.port)

    page = viser_client_page()
    page_gz = gzip.compress(page, 6)
    upstream_host = "127.0.0.1" if host in ("0.0.0.0", "", "::") else host

    @app.get("/viewer", include_in_schema=False)
    async def viewer_redirect():
        return RedirectResponse(VIEWER_PATH)

    @app.get(VIEWER_PATH, include_in_schema=False)
    async def viewer_page(request: Request):
        # The page is 0.8 MB: send it gzipped (0.25 MB) to clients that accept it.
        if "gzip" in request.headers.get("accept-encoding", ""):
            return Response(
                content=page_gz,
                media_type="text/html; charset=utf-8",
                headers={"Content-Encoding": "gzip", "Vary": "Accept-Encoding"},
            )
        return Response(content=page, media_type="text/html; charset=utf-8", headers={"Vary": "Accept-Encoding"})

    extra_origins = settings.extra_origins() if hasattr(settings, "extra_origins") else []

    @app.websocket("/viewer")
    async def viewer_socket(ws: WebSocket):
        # A page of another site must not drive this viewer through a visitor's browser (the app's
        # Guard checks it too; this holds when attach_viewer is used on another app).
        if not same_origin(ws.scope, extra_origins):
            await ws.close(code=1008, reason="origin not allowed (NEARLIMITS_ALLOWED_ORIGINS)")
            return
        await relay_websocket(ws, upstream_host, handle.port)

    return handle


async def relay_websocket(ws, upstream_host: str, upstream_port: int) -> None:
    """Pipe one browser websocket to viser's server and back until either side closes."""
    offered = list(ws.scope.get("subprotocols") or [])
    protocol = next((p for p in offered if p.startswith("viser-v")), None)
    try:
        upstream = await connect(
            f"ws://{upstream_host}:{upstream_port}",
            subprotocols=[protocol] if protocol else None,
            max_size=_MAX_MESSAGE_BYTES,
            compression=None,
            open_timeout=10,
            ping_interval=None,
        )
    except (TimeoutError, OSError, WebSocketException) as exc:
        log.warning("viewer relay: cannot reach viser on port %d: %s", upstream_port, exc)
        # Accept, then close with 1011 (server error) and a reason the browser console shows;
        # refusing the handshake would only say 403.
        await ws.accept(subprotocol=protocol)
        await ws.close(code=1011, reason=f"3D viewer backend (viser, port {upstream_port}) unreachable")
        return
    await ws.accept(subprotocol=upstream.subprotocol or protocol)

    async def to_browser() -> None:
        async for message in upstream:
            if isinstance(message, bytes):
                await ws.send_bytes(message)
            else:
                await ws.send_text(message)

    async def to_viser() -> None:
        while True:
            message = await ws.receive()
            if message["type"] == "websocket.disconnect":
                return
            if message.get("bytes") is not None:
                await upstream.send(message["bytes"])
            elif message.get("text") is not None:
                await upstream.send(message["text"])

    tasks = [asyncio.ensure_future(to_browser()), asyncio.ensure_future(to_viser())]
    try:
        await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    finally:
        for t in tasks:
            t.cancel()
        await asyncio.gather(*tasks, return_exceptions=True)
        await upstream.close()
        try:
            await ws.close()
        except (RuntimeError, WebSocketDisconnect):
            pass  # already closed by the browser
