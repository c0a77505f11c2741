"""attach_viewer: viser's page at /viewer/ on the FastAPI port, the websocket relay with viser's
subprotocol, and the report when viser had to move off a taken port. A real uvicorn, no browser.

Cost: about 5 s.
"""

from __future__ import annotations

import asyncio
import socket
import threading
import time

import httpx
import pytest
from _web_fakes import fake_sampler
from fastapi import WebSocket

from nearlimits.services import Runtime


class _Settings:
    viewer_host = "127.0.0.1"
    viewer_warmup = False

    def __init__(self, port):
        self.viewer_port = port


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def served():
    import uvicorn
    from fastapi import FastAPI

    from nearlimits.server.viewer import attach_viewer

    app = FastAPI()
    handle = attach_viewer(app, Runtime.create(None, sampler=fake_sampler), _Settings(0))
    port = _free_port()
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    end = time.monotonic() + 20
    while not server.started and time.monotonic() < end:
        time.sleep(0.05)
    assert server.started
    yield f"127.0.0.1:{port}", handle
    server.should_exit = True
    thread.join(timeout=10)
    handle.stop()


def test_viewer_page_is_vipers_self_contained_client(served):
    base, _ = served
    from nearlimits.server.viewer import viser_client_page

    r = httpx.get(f"http://{base}/viewer/", headers={"Accept-Encoding": "identity"})
    assert r.status_code == 200 and r.headers["content-type"].startswith("text/html")
    assert r.content == viser_client_page()
    assert b"<script" in r.content
    raw = httpx.get(f"http://{base}/viewer/", headers={"Accept-Encoding": "gzip"})
    assert raw.headers.get("content-encoding") == "gzip" and raw.content == viser_client_page()  # httpx decodes
    assert httpx.get(f"http://{base}/viewer", follow_redirects=False).status_code in (307, 308)


def test_websocket_relay_speaks_vipers_subprotocol(served):
    base, handle = served
    import viser
    import websockets

    proto = f"viser-v{viser.__version__}"

    async def talk():
        async with websockets.connect(f"ws://{base}/viewer", subprotocols=[proto], max_size=None) as ws:
            first = await asyncio.wait_for(ws.recv(), timeout=10)
            return ws.subprotocol, first

    subprotocol, first = asyncio.run(talk())
    assert subprotocol == proto
    assert isinstance(first, bytes) and len(first) > 0  # viser's msgpack scene/GUI messages


def test_relay_refuses_cleanly_when_viser_is_gone():
    from fastapi import FastAPI
    from fastapi.testclient import TestClient

    from nearlimits.server.viewer import relay_websocket

    app = FastAPI()
    dead = _free_port()

    @app.websocket("/viewer")
    async def sock(ws: WebSocket):
        await relay_websocket(ws, "127.0.0.1", dead)

    from starlette.websockets import WebSocketDisconnect

    with TestClient(app) as client:
        with pytest.raises(WebSocketDisconnect) as info:
            with client.websocket_connect("/viewer", subprotocols=["viser-v1.1.1"]) as ws:
                ws.receive_bytes()
        assert info.value.code == 1011


def test_port_move_is_detected_and_reported():
    from fastapi import FastAPI

    from nearlimits.server.viewer import attach_viewer

    blocker = socket.socket()
    blocker.bind(("127.0.0.1", 0))
    blocker.listen(1)
    taken = blocker.getsockname()[1]
    try:
        handle = attach_viewer(FastAPI(), Runtime.create(None, sampler=fake_sampler), _Settings(taken))
        try:
            assert handle.requested_port == taken
            assert handle.port != taken and handle.moved
            assert f"port {taken} was taken" in handle.describe() and str(handle.port) in handle.describe()
        finally:
            handle.stop()
    finally:
        blocker.close()


def test_create_app_serves_the_viewer_when_enabled(tmp_path, monkeypatch):
    """The service's own factory (what `nearlimits serve` runs) mounts /viewer/ via attach_viewer."""
    from fastapi.testclient import TestClient

    from nearlimits.server.app import create_app
    from nearlimits.server.settings import Settings
    from nearlimits.server.viewer import viser_client_page

    monkeypatch.setenv("NEARLIMITS_VIEWER_WARMUP", "0")  # no background JIT in the test suite
    app = create_app(Settings(enable_viewer=True, viewer_port=_free_port(), data_dir=tmp_path))
    with TestClient(app) as client:
        handle = app.state.viewer
        assert handle is not None and handle.url_path == "/viewer/" and handle.app.runtime is app.state.runtime
        r = client.get("/viewer/")
        assert r.status_code == 200 and r.content == viser_client_page()
