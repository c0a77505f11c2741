"""Shared helpers of the API tests: an app on a temporary data folder, with small limits."""

from __future__ import annotations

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
