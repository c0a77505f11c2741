"""A real uvicorn on a free loopback port: requests, a client that disconnects, `nearlimits serve`."""

from __future__ import annotations

import http.client
import logging
import os
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import pytest
import uvicorn
from _api_client import make_app


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def base_url(tmp_path_factory):
    port = free_port()
    app = make_app(tmp_path_factory.mktemp("uv"), max_samples=200_000, json_max_samples=5_000)
    server = uvicorn.Server(uvicorn.Config(app, host="127.0.0.1", port=port, log_level="warning", lifespan="on"))
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    url = f"http://127.0.0.1:{port}"
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        try:
            if httpx.get(url + "/api/health", timeout=1).status_code == 200:
                break
        except httpx.HTTPError:
            time.sleep(0.1)
    yield url
    server.should_exit = True
    thread.join(timeout=10)


def test_health_and_landing_over_http(base_url):
    assert httpx.get(base_url + "/api/health").json()["status"] == "ok"
    assert "/viewer/" in httpx.get(base_url + "/").text


def test_client_that_disconnects_leaves_no_work_running(base_url):
    # A vehicle no other test uses (a result no cache holds), 11 batches of 4096 samples (seconds
    # of work on any machine, plus a compile or cache load); the client gives up after 1 s and
    # closes the connection, and the work stops at its next batch instead of finishing.
    body = {
        "vx": 20.0,
        "samples": 11 * 4096,
        "seed": 11,
        "include_points": False,
        "vehicle": {"name": "disconnect-test", "mass_kg": 1777.0},
    }
    with pytest.raises(httpx.ReadTimeout):
        httpx.post(base_url + "/api/envelope", json=body, timeout=httpx.Timeout(5.0, read=1.0))
    deadline = time.monotonic() + 90
    active = None
    while time.monotonic() < deadline:
        active = httpx.get(base_url + "/api/health").json()["active_requests"]
        if active == 0:
            break
        time.sleep(0.1)
    assert active == 0
    # Had the abandoned work run to the end it would be in the cache: it is not.
    r = httpx.post(base_url + "/api/envelope", json=body, timeout=120)
    assert r.status_code == 200 and r.json()["summary"]["cached"] is False
    assert httpx.post(base_url + "/api/envelope", json=body, timeout=120).json()["summary"]["cached"] is True


class _Records(logging.Handler):
    def __init__(self):
        super().__init__(logging.ERROR)
        self.records: list[logging.LogRecord] = []

    def emit(self, record):
        self.records.append(record)


def test_a_500_keeps_the_connection_and_is_logged_once(base_url):
    records = _Records()
    loggers = [logging.getLogger(n) for n in ("uvicorn.error", "uvicorn", "nearlimits.server", "")]
    for lg in loggers:
        lg.addHandler(records)
    try:
        host, port = base_url.removeprefix("http://").split(":")
        conn = http.client.HTTPConnection(host, int(port), timeout=10)
        conn.request("GET", "/api/jobs/debug/raise")
        r = conn.getresponse()
        body = r.read()
        assert r.status == 500 and b"RuntimeError" in body and r.getheader("connection") != "close"
        sock = conn.sock
        assert sock is not None  # the server did not close the keep-alive connection
        conn.request("GET", "/api/health")
        r = conn.getresponse()
        assert r.status == 200 and conn.sock is sock and b'"ok"' in r.read()
        conn.close()
    finally:
        for lg in loggers:
            lg.removeHandler(records)
    tracebacks = {id(rec) for rec in records.records if rec.exc_info}
    assert len(tracebacks) == 1, [rec.getMessage() for rec in records.records]


def test_serve_command_prints_urls_and_stops_on_ctrl_c(tmp_path):
    port = free_port()
    env = {**os.environ, "NEARLIMITS_DATA_DIR": str(tmp_path), "PYTHONUNBUFFERED": "1"}
    exe = Path(sys.executable).with_name("nearlimits")
    proc = subprocess.Popen(
        [str(exe), "serve", "--host", "127.0.0.1", "--port", str(port), "--no-viewer", "--log-level", "warning"],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env=env,
    )
    try:
        deadline = time.monotonic() + 60
        ok = False
        while time.monotonic() < deadline and proc.poll() is None:
            try:
                ok = httpx.get(f"http://127.0.0.1:{port}/api/health", timeout=1).status_code == 200
            except httpx.HTTPError:
                pass
            if ok:
                break
            time.sleep(0.2)
        assert ok, "server never answered"
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 0, out
    assert f"http://127.0.0.1:{port}/docs" in out and "stopped" in out


def test_serve_refuses_a_taken_port_in_one_line():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        s.listen()
        port = s.getsockname()[1]
        exe = Path(sys.executable).with_name("nearlimits")
        r = subprocess.run(
            [str(exe), "serve", "--port", str(port), "--no-viewer"], capture_output=True, text=True, timeout=60
        )
    assert r.returncode == 2 and f"{port} is already in use" in r.stderr


def test_viewer_port_move_is_reported():
    from nearlimits.server.commands.serve import viewer_lines
    from nearlimits.server.settings import Settings

    class Handle:
        port, url_path = 8081, "/viewer/"

    lines = viewer_lines(Settings(viewer_port=8080, enable_viewer=True), Handle(), "127.0.0.1", 8000)
    assert "http://127.0.0.1:8000/viewer/" in lines[0]
    assert any("8080 was taken" in line and "8081" in line for line in lines)
    assert len(viewer_lines(Settings(viewer_port=8081), Handle(), "127.0.0.1", 8000)) == 1
