"""Headless Chromium against a real uvicorn serving the viewer through the FastAPI port.

Loads /viewer/, waits until the envelope view has drawn its full cloud, moves the friction
slider with the keyboard (as a user would) and checks that the rendered scene changed: the share
of changed pixels in a centre crop must exceed 2 % (viser's own e2e threshold), and the server
must have redrawn for the new mu. Then switches to the circuit view and checks a car is drawn.

With NEARLIMITS_SCREENSHOTS=1 it runs on the real sampler, Spielberg and two 20 s closed-loop
drives (several minutes on 2 cores) and writes docs/img/screenshot-envelope.png and
docs/img/screenshot-circuit.png (the README's pictures).

Cost: about 30-60 s (browser start-up and software WebGL). Skips when /usr/bin/chromium or
playwright is missing (scripts/install-browser.sh installs chromium).
"""

from __future__ import annotations

import io
import os
import shutil
import socket
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest

pytestmark = pytest.mark.browser

CHROMIUM = "/usr/bin/chromium"
# The flags that make viser's WebGL render headless on these machines (see REFERENCE.md).
CHROMIUM_ARGS = [
    "--no-sandbox",
    "--disable-gpu",
    "--use-angle=swiftshader",
    "--enable-unsafe-swiftshader",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]
REPO = Path(__file__).resolve().parents[1]
SCREENSHOTS = os.environ.get("NEARLIMITS_SCREENSHOTS") == "1"
# Real sampling on 2 CPU cores takes ~15 s for 2x10^4 samples (plus JIT): wait longer then.
WAIT_S = 240 if SCREENSHOTS else 30


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def served():
    if not Path(CHROMIUM).exists():
        pytest.skip(f"{CHROMIUM} missing (run scripts/install-browser.sh)")
    pytest.importorskip("playwright.sync_api", reason="playwright not installed (pip install -e '.[test]')")
    import uvicorn
    from _web_fakes import CircleTrack, circle_replay, fake_sampler
    from fastapi import FastAPI

    from nearlimits.server.viewer import attach_viewer
    from nearlimits.services import Runtime

    class Settings:
        viewer_host = "127.0.0.1"
        viewer_port = 0
        viewer_warmup = False

    app = FastAPI()
    if SCREENSHOTS:
        # The README's pictures show the real thing: the 9-DoF envelope, Spielberg, both planners.
        from nearlimits.core import preset
        from nearlimits.core.planners import Obstacle
        from nearlimits.services import COARSE_SAMPLES, DriveInputs, EnvelopeQuery

        runtime = Runtime.create()
        handle = attach_viewer(app, runtime, Settings())
        # Compile the sampler on a neighbouring condition first, so the picture's status line
        # shows the time of an uncached answer, not of JIT compilation.
        runtime.envelopes.progressive(
            EnvelopeQuery(preset("berline"), 20.0, 0.0, 0.95, 2 * COARSE_SAMPLES), COARSE_SAMPLES
        )
        inputs = DriveInputs(
            runtime.tracks.resolve(None), max_time_s=20.0, obstacles=(Obstacle(s_m=180.0, n_m=0.5, radius_m=1.0),)
        )
        job = runtime.submit_compare(inputs)  # its replays reach the viewer through the registry
        while job.status in ("queued", "running"):
            time.sleep(0.5)
        assert job.status == "succeeded", job.error
    else:
        track = CircleTrack()
        handle = attach_viewer(app, Runtime.create(sampler=fake_sampler), Settings())
        handle.add_replay("2DI (synthetic circle)", circle_replay(planner="2di"), track)
        handle.add_replay(
            "kinematic (synthetic circle)", circle_replay(planner="kinematic", speed_mps=13.0, phase_rad=-0.2), track
        )
    port = _free_port()
    server = uvicorn.Server(
        uvicorn.Config(
            app, host="127.0.0.1", port=port, log_level="warning", ws="websockets-sansio" if _has_sansio() else "auto"
        )
    )
    thread = threading.Thread(target=server.run, daemon=True)
    thread.start()
    deadline = time.monotonic() + 20
    while not server.started:
        if time.monotonic() > deadline:
            pytest.fail("uvicorn did not start")
        time.sleep(0.05)
    yield f"http://127.0.0.1:{port}", handle
    server.should_exit = True
    thread.join(timeout=10)
    handle.stop()


def _has_sansio() -> bool:
    try:
        import uvicorn.protocols.websockets.websockets_sansio_impl  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.fixture(scope="module")
def page(served):
    from playwright.sync_api import sync_playwright

    profile = tempfile.mkdtemp(prefix="nearlimits-chromium-")
    with sync_playwright() as pw:
        # A fresh profile per run (Playwright takes it as user_data_dir, not as a flag).
        context = pw.chromium.launch_persistent_context(
            profile,
            executable_path=CHROMIUM,
            headless=True,
            args=CHROMIUM_ARGS,
            viewport={"width": 1280, "height": 800},
        )
        pg = context.pages[0] if context.pages else context.new_page()
        # Each test may run alone (pytest -n 2 spreads them over workers): open the viewer here.
        pg.goto(f"{served[0]}/viewer/")
        # viser warns that WebGL runs in software (true here, irrelevant to the test): hide the
        # toast so it neither counts as a change nor covers the screenshots.
        pg.add_style_tag(content=".mantine-Notifications-root { display: none !important; }")
        yield pg
        context.close()
    shutil.rmtree(profile, ignore_errors=True)


def _centre_crop(png: bytes) -> np.ndarray:
    from matplotlib.image import imread

    img = imread(io.BytesIO(png), format="png")[:, :, :3]
    h, w = img.shape[:2]
    # The 3D canvas is left of viser's control panel (right ~20 %): crop the middle of the canvas.
    return img[int(0.2 * h) : int(0.8 * h), int(0.15 * w) : int(0.6 * w)]


def _session(handle, timeout_s=30.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if handle.app.sessions:
            return next(iter(handle.app.sessions.values()))
        time.sleep(0.1)
    raise AssertionError("no viser client connected through the relay")


def _wait(predicate, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if predicate():
            return
        time.sleep(0.1)
    raise AssertionError(f"timed out waiting for {what}")


def test_viewer_page_is_served_with_viser_subprotocol_relay(served, page):
    base, handle = served
    session = _session(handle)
    env = session["envelope"]
    _wait(lambda: "full" in env.last_timings and env.plot_updates >= 1, WAIT_S, "the full cloud and its plots")
    # The page shows the same (software WebGL on a busy CI machine can lag the server by seconds).
    page.get_by_text("full", exact=True).first.wait_for(timeout=90_000)
    page.wait_for_timeout(1500)  # let software WebGL draw the new geometry
    before = page.screenshot()
    if SCREENSHOTS:
        out = REPO / "docs" / "img"
        out.mkdir(parents=True, exist_ok=True)
        (out / "screenshot-envelope.png").write_bytes(before)

    # Move the friction slider to its minimum with the keyboard, through the page.
    updates = env.updates
    sliders = page.get_by_role("slider")
    mu_slider = sliders.nth(2)  # v_x, v_y, mu, samples (the circuit folder is hidden)
    mu_slider.focus()
    mu_slider.press("Home")
    _wait(
        lambda: env.updates >= updates + 2 and env._current is not None and abs(env._current.query.mu - 0.2) < 1e-9,
        WAIT_S,
        "the redraw at mu = 0.2",
    )
    page.wait_for_timeout(1500)
    after = page.screenshot()

    a, b = _centre_crop(before), _centre_crop(after)
    changed = np.mean(np.any(np.abs(a - b) > 0.05, axis=2))
    assert changed > 0.02, f"only {changed:.1%} of the centre crop changed after mu 1.0 -> 0.2"
    # The tab's own status line reports both answers and their times.
    assert "coarse" in env.last_timings and env.last_timings["full"] >= env.last_timings["coarse"]


def test_circuit_view_draws_the_car(served, page):
    base, handle = served
    session = _session(handle)
    circuit = session["circuit"]
    # Switch the view from the server side of this tab (the dropdown's value), as a click would.
    session["view"].value = "Circuit"
    frames = circuit.frames_drawn
    _wait(lambda: circuit.frames_drawn > frames + 30, 20, "replay frames")
    page.wait_for_timeout(2500)
    shot = page.screenshot()
    crop = _centre_crop(shot)
    # The car (blue body) must be on screen: some strongly blue pixels in the centre crop.
    blue = (crop[:, :, 2] > 0.6) & (crop[:, :, 0] < 0.35) & (crop[:, :, 1] < 0.55)
    assert blue.mean() > 0.002, f"no car visible (blue share {blue.mean():.4f})"
    if SCREENSHOTS:
        (REPO / "docs" / "img" / "screenshot-circuit.png").write_bytes(shot)
