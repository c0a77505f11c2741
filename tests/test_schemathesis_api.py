"""Property-based run of every operation of the OpenAPI spec (schemathesis): no 5xx, ever.

The API layer is under test here (validation, serialisation, error handlers, storage), so the
expensive numerics behind it are replaced by fast stand-ins that still run the core's own argument
checks (``check_condition``): a bound the schema allows but the core refuses would show up as a
failure. The physics of each route is tested in test_api_*.py.
"""

from __future__ import annotations

import tempfile

import numpy as np
import pytest
import schemathesis
from hypothesis import HealthCheck, settings
from schemathesis.checks import not_a_server_error

from nearlimits.server import compute

from _api_client import make_app

APP = make_app(tempfile.mkdtemp(prefix="nearlimits-schemathesis-"), max_samples=300, json_max_samples=300,
               max_pending_jobs=8, enable_debug_routes=False)
schema = schemathesis.openapi.from_asgi("/openapi.json", APP)


class _FakeSamples:
    def __init__(self, req, horizon_s, precision):
        from nearlimits.core.envelope import check_condition

        check_condition(req.vx, req.vy, req.mu, req.samples, horizon_s, 1e-3, precision)
        vehicle = compute.resolve_vehicle(req.vehicle)
        rng = np.random.default_rng(req.seed)
        self.accel = rng.normal(size=(req.samples, 3)) * [4.0, 3.0, 2.0]
        self.controls = rng.uniform(-1, 1, size=(req.samples, 3))
        self.vx_mps, self.vy_mps, self.mu, self.n, self.vehicle_name = req.vx, req.vy, req.mu, req.samples, vehicle.name


def _fake_sample(req, ctx, horizon_s=0.1, precision="float32"):
    return _FakeSamples(req, horizon_s, precision)


def _fake_drive_one(req, planner, track, ctx, lo, hi):
    compute.resolve_vehicle(req.vehicle)
    return {"planner": planner, "metrics": {"distance_m": 0.0}, "replay": {"t_s": [0.0]}}


@pytest.fixture(autouse=True, scope="module")
def fast_numerics():
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(compute, "sample", _fake_sample)
        mp.setattr(compute, "_drive_one", _fake_drive_one)
        mp.setattr(compute, "fit", lambda req, ctx: {"approximation": None})
        yield
    APP.state.nearlimits.jobs.shutdown()


@schema.parametrize()
@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
def test_no_server_errors(case):
    case.call_and_validate(checks=[not_a_server_error])
