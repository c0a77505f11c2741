"""Shared helpers of the API tests: an app on a temporary data folder, with small limits."""

from __future__ import annotations

import numpy as np

from nearlimits.core.envelope import check_condition
from nearlimits.server.app import create_app, runtime_for
from nearlimits.server.settings import Settings

SMALL = 500
"""Envelope samples used by the API tests (fast, still a real envelope)."""


def make_settings(tmp_path, **overrides) -> Settings:
    values = dict(
        enable_viewer=False,
        data_dir=tmp_path,
        max_samples=20_000,
        json_max_samples=5_000,
        max_laps=2,
        max_upload_bytes=200_000,
        enable_debug_routes=True,
        worker_count=2,
        max_pending_jobs=4,
        cache_size=16,
    )
    values.update(overrides)
    return Settings(**values)


def make_app(tmp_path, functions: dict | None = None, **overrides):
    """The app on ``tmp_path``; ``functions``: stand-ins (sampler / closed_loop / fitter) for its Runtime."""
    settings = make_settings(tmp_path, **overrides)
    return create_app(settings, runtime_for(settings, **(functions or {})))


def field_errors(response) -> dict:
    """{field: message} of an error response in the API's compact shape."""
    body = response.json()
    assert set(body) == {"detail"} and isinstance(body["detail"], list), body
    return {item["field"]: item["message"] for item in body["detail"]}


class FakeSamples:
    """A sampler's answer with the fields the routes read, drawn from a seeded normal cloud; the
    core's own argument checks (check_condition) still run."""

    def __init__(self, vehicle, vx, vy, mu, n, seed, horizon_s, precision):
        check_condition(vx, vy, mu, n, horizon_s, 1e-3, precision)
        rng = np.random.default_rng(seed)
        self.accel = rng.normal(size=(n, 3)) * [4.0, 3.0, 2.0]
        self.controls = rng.uniform(-1, 1, size=(n, 3))
        self.vx_mps, self.vy_mps, self.mu, self.n, self.vehicle_name = vx, vy, mu, n, vehicle.name
        self.seed, self.horizon_s, self.dt_s = seed, horizon_s, 1e-3


def fake_sampler(vehicle, vx_mps, vy_mps=0.0, mu=1.0, n_samples=1, seed=0, horizon_s=0.1, dtype="float32", **_):
    """sample_envelope's signature, no JAX: for tests of the API layer, not of the physics."""
    return FakeSamples(vehicle, vx_mps, vy_mps, mu, n_samples, seed, horizon_s, dtype)
