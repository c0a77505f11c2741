"""Property-based run of every operation of the OpenAPI spec (schemathesis): no 5xx, ever; and
the server is idle within seconds of the run's end.

The API layer is under test here (validation, serialisation, error handlers, storage), so the
expensive numerics behind it are replaced by fast stand-ins that still run the core's own argument
checks (``check_condition``): a bound the schema allows but the core refuses would show up as a
failure. Drives, fits, race lines and checks are stand-ins that run until they are stopped, like a ten-lap drive
would for minutes: the run queues them and never polls them, so only the server's bounds (per
client, idle expiry) can get it idle again. The physics of each route is tested in test_api_*.py.
"""

from __future__ import annotations

import tempfile
import time

import pytest
import schemathesis
from _api_client import fake_sampler, make_app
from hypothesis import HealthCheck, settings
from schemathesis.checks import not_a_server_error

from nearlimits.core.approximation import paper_approximation
from nearlimits.services import DriveInputs
from nearlimits.services.jobs import Cancelled

IDLE_EXPIRY_S = 1.0
RUN_LIMIT_S = 60.0
"""A stand-in job stops by itself after this long (far beyond the idle check's few seconds)."""


class _FakeDrive:
    metrics = {"distance_m": 0.0}
    replay = {"t_s": [0.0]}


class _FakeFit:
    approximation = paper_approximation()

    def to_dict(self):
        return {}


def _endless_drive(*args, cancel=None, progress=None, **kwargs):
    t0 = time.monotonic()
    while time.monotonic() - t0 < RUN_LIMIT_S and not (cancel is not None and cancel()):
        time.sleep(0.01)
    return _FakeDrive()


def _endless_fit(*args, progress=None, **kwargs):
    t0 = time.monotonic()
    while time.monotonic() - t0 < RUN_LIMIT_S:
        time.sleep(0.01)
        if progress is not None:
            progress(0.5)  # raises Cancelled once the job is cancelled
    return _FakeFit()


def _endless_line(inputs, ctx):
    _endless_fit(progress=ctx.progress)
    raise Cancelled()


def _endless_check(*args, cancel=None, progress=None, **kwargs):
    _endless_drive(cancel=cancel)
    raise Cancelled()


APP = make_app(
    tempfile.mkdtemp(prefix="nearlimits-schemathesis-"),
    functions={"sampler": fake_sampler, "closed_loop": _endless_drive, "fitter": _endless_fit},
    max_samples=300,
    json_max_samples=300,
    max_pending_jobs=8,
    max_jobs_per_client=4,
    job_idle_expiry_s=IDLE_EXPIRY_S,
    enable_debug_routes=False,
)
APP.state.runtime.racelines.line_function = _endless_line  # race lines and checks: stand-ins too
APP.state.runtime.racelines.check_function = _endless_check


async def one_lifespan(scope, receive, send):
    """APP as one long-running server: schemathesis ends an ASGI app's lifespan after each
    operation's test (which would cancel every job), so lifespan events are answered here and
    the runtime runs from the module's start to its end, as under `nearlimits serve`."""
    if scope["type"] != "lifespan":
        await APP(scope, receive, send)
        return
    while True:
        message = await receive()
        await send({"type": f"{message['type']}.complete"})
        if message["type"] == "lifespan.shutdown":
            return


schema = schemathesis.openapi.from_asgi("/openapi.json", one_lifespan)


@pytest.fixture(autouse=True, scope="module")
def one_runtime():
    APP.state.runtime.start()
    yield
    APP.state.runtime.close()


@schema.parametrize()
@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
def test_no_server_errors(case):
    case.call_and_validate(checks=[not_a_server_error])


def test_the_server_is_idle_within_seconds_of_the_run():
    """Runs after the property run above (file order): whatever it queued and left, and one more
    drive that runs until stopped and is never polled, is cancelled by the idle expiry, and
    nothing request-scoped is left running."""
    runtime = APP.state.runtime
    assert len(runtime.jobs.list()) > 0  # the run did queue jobs
    left_running = runtime.submit_drive(
        DriveInputs(track=runtime.tracks.load("spielberg")), "192.0.2.99", expires_idle=True
    )
    t0 = time.monotonic()
    while time.monotonic() - t0 < 5.0:
        if runtime.jobs.counts() == (0, 0) and runtime.requests.active == 0:
            break
        time.sleep(0.05)
    left = [(j.kind, j.client, j.expires_idle) for j in runtime.jobs.list() if j.status in ("queued", "running")]
    assert runtime.jobs.counts() == (0, 0) and runtime.requests.active == 0, left
    assert left_running.status == "cancelled" and "not polled" in left_running.error
