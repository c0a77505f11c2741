"""Service settings, read from the environment (prefix ``NEARLIMITS_``, e.g. ``NEARLIMITS_PORT=9000``).

The bounds here can only tighten what the request schemas allow (their hard limits are in
``schemas.py`` so that OpenAPI shows them); a request above a setting gets a 422 naming the field
and the setting's bound.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import Field
from pydantic_settings import BaseSettings, SettingsConfigDict

from . import schemas


def _default_data_dir() -> Path:
    return Path.home() / ".local" / "share" / "nearlimits"


class Settings(BaseSettings):
    """Everything the service needs to know about where it runs and how much work it accepts."""

    model_config = SettingsConfigDict(env_prefix="NEARLIMITS_", extra="ignore")

    host: str = Field("127.0.0.1", description="Interface uvicorn binds to (0.0.0.0 inside Docker).")
    port: int = Field(8000, ge=1, le=65535, description="HTTP port of the API, landing page and /viewer/.")
    viewer_port: int = Field(8080, ge=1, le=65535, description="Port viser is asked for (it moves up when taken).")
    data_dir: Path = Field(default_factory=_default_data_dir, description="Uploaded tracks and job results live here.")
    max_samples: int = Field(
        schemas.MAX_SAMPLES, ge=10, le=schemas.MAX_SAMPLES, description="Largest envelope sample count accepted."
    )
    json_max_samples: int = Field(
        schemas.JSON_MAX_SAMPLES,
        ge=10,
        le=schemas.MAX_SAMPLES,
        description="Largest sample count returned as JSON (beyond it: format=npz).",
    )
    max_laps: int = Field(schemas.MAX_LAPS, ge=1, le=schemas.MAX_LAPS, description="Most laps one drive job may run.")
    max_horizon_s: float = Field(
        schemas.MAX_HORIZON_S, gt=0.0, le=schemas.MAX_HORIZON_S, description="Longest envelope sampling horizon T, s."
    )
    max_upload_bytes: int = Field(2_000_000, ge=1_000, le=50_000_000, description="Largest track CSV upload, bytes.")
    worker_count: int = Field(2, ge=1, le=64, description="Threads for request-scoped work and, separately, for jobs.")
    max_pending_jobs: int = Field(16, ge=1, le=10_000, description="Queued + running jobs beyond which POST gets 429.")
    max_kept_jobs: int = Field(200, ge=1, le=100_000, description="Finished jobs kept in memory (oldest dropped).")
    cache_size: int = Field(32, ge=0, le=10_000, description="Entries of the envelope/quality LRU cache (0: off).")
    enable_viewer: bool = Field(True, description="Start the viser 3D views in-process and serve them at /viewer/.")
    enable_debug_routes: bool = Field(
        False, description="Hidden /api/debug/* jobs that sleep or raise (tests, load script)."
    )
