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
    max_jobs_per_client: int = Field(
        4,
        ge=1,
        le=10_000,
        description="Queued + running jobs of one client (remote address) beyond which POST gets 429.",
    )
    max_queued_requests: int = Field(
        24,
        ge=1,
        le=10_000,
        description="Envelope/quality computations queued or running beyond which a request gets 429.",
    )
    max_requests_per_client: int = Field(
        6,
        ge=1,
        le=10_000,
        description="Concurrent envelope/quality computations of one client beyond which it gets 429.",
    )
    request_timeout_s: float = Field(
        60.0, gt=0.0, le=3600.0, description="Wall-time cap of one envelope/quality computation, s (408 past it)."
    )
    job_timeout_s: float = Field(1800.0, gt=0.0, le=86_400.0, description="Wall-time cap of one job, s (then failed).")
    job_idle_expiry_s: float = Field(
        600.0,
        gt=0.0,
        le=86_400.0,
        description="An API job nobody polled (GET /api/jobs/{id}) for this long is cancelled, s.",
    )
    max_kept_result_bytes: int = Field(
        256_000_000,
        ge=1_000,
        le=100_000_000_000,
        description="Bytes of finished jobs' JSON results kept (oldest dropped).",
    )
    sampling_substeps_per_s: float = Field(
        1.5e6,
        gt=0.0,
        description="Throughput of the cost estimate: float32 rollout sub-steps per second (see docs/service.md).",
    )
    max_body_bytes: int = Field(
        4_000_000, ge=10_000, le=100_000_000, description="Largest request body, bytes (413 beyond it)."
    )
    max_track_length_m: float = Field(
        30_000.0, gt=0.0, le=200_000.0, description="Longest uploaded circuit (closed centreline), m."
    )
    max_track_points: int = Field(
        20_000, ge=10, le=1_000_000, description="Most points of an uploaded circuit, as uploaded and resampled."
    )
    trust_forwarded_for: bool = Field(
        False,
        description="Behind a reverse proxy: the client is the last X-Forwarded-For address (only set it when "
        "the proxy writes that header; otherwise clients could pick their identity).",
    )
    allowed_hosts: str | None = Field(
        None,
        description="Comma-separated Host names accepted (DNS rebinding guard); '*' accepts any. "
        "Default: localhost, 127.0.0.1, ::1 (and TestClient's testserver) and the bind host.",
    )
    allowed_origins: str = Field(
        "",
        description="Comma-separated extra origins (scheme://host:port) allowed for cross-site POST/DELETE "
        "and the viewer socket.",
    )
    enable_viewer: bool = Field(True, description="Start the viser 3D views in-process and serve them at /viewer/.")
    enable_debug_routes: bool = Field(
        False, description="Hidden /api/debug/* jobs that sleep or raise (tests, load script)."
    )

    def host_names(self) -> list[str]:
        """Host names (no port) the TrustedHost check accepts; ['*'] accepts any."""
        if self.allowed_hosts is not None:
            return [h.strip().lower() for h in self.allowed_hosts.split(",") if h.strip()]
        # "testserver": Starlette's TestClient's Host. Not a registrable DNS name (no dot), so a
        # rebinding page cannot make a browser send it.
        names = ["localhost", "127.0.0.1", "::1", "[::1]", "testserver"]
        if self.host not in ("0.0.0.0", "::", "") and self.host.lower() not in names:
            names.append(self.host.lower())
        return names

    def extra_origins(self) -> list[str]:
        return [o.strip().rstrip("/").lower() for o in self.allowed_origins.split(",") if o.strip()]
