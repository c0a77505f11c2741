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
from _api_client import make_app
from hypothesis import HealthCheck, settings
from schemathesis.checks import not_a_server_error

from nearlimits.core.approximation import paper_approximation
from nearlimits.core.envelope import check_condition


class _FakeSamples:
    def __init__(self, vehicle, vx, vy, mu, n, seed, horizon_s, precision):
        check_condition(vx, vy, mu, n, horizon_s, 1e-3, precision)
        rng = np.random.default_rng(seed)
        self.accel = rng.normal(size=(n, 3)) * [4.0, 3.0, 2.0]
        self.controls = rng.uniform(-1, 1, size=(n, 3))
        self.vx_mps, self.vy_mps, self.mu, self.n, self.vehicle_name = vx, vy, mu, n, vehicle.name
        self.seed, self.horizon_s, self.dt_s = seed, horizon_s, 1e-3


def _fake_sampler(vehicle, vx_mps, vy_mps=0.0, mu=1.0, n_samples=1, seed=0, horizon_s=0.1, dtype="float32", **_):
    return _FakeSamples(vehicle, vx_mps, vy_mps, mu, n_samples, seed, horizon_s, dtype)


class _FakeDrive:
    metrics = {"distance_m": 0.0}
    replay = {"t_s": [0.0]}


class _FakeFit:
    approximation = paper_approximation()

    def to_dict(self):
        return {}


APP = make_app(
    tempfile.mkdtemp(prefix="nearlimits-schemathesis-"),
    functions={
        "sampler": _fake_sampler,
        "closed_loop": lambda *a, **k: _FakeDrive(),
        "fitter": lambda *a, **k: _FakeFit(),
    },
    max_samples=300,
    json_max_samples=300,
    max_pending_jobs=8,
    enable_debug_routes=False,
)
schema = schemathesis.openapi.from_asgi("/openapi.json", APP)


@pytest.fixture(autouse=True, scope="module")
def stop_jobs():
    yield
    APP.state.runtime.close()


@schema.parametrize()
@settings(max_examples=25, deadline=None, suppress_health_check=list(HealthCheck))
def test_no_server_errors(case):
    case.call_and_validate(checks=[not_a_server_error])
