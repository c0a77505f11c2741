"""The runtime: what one process shares between its front ends, built once (``Runtime.create``).

The API (``server.app.create_app``), a command, the viewer and the examples all reach the same
bounded :class:`JobManager`, :class:`RequestPool`, result cache, :class:`TrackStore` and replay
registry through it, so a drive started from the viewer is a job the API lists, a drive finished
through the API shows in the viewer, and both answer an envelope query from one cache.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Awaitable, Callable, Hashable
from pathlib import Path
from typing import Any

from nearlimits.core import NearLimitsError, ParameterError, VehicleParams
from nearlimits.core.closed_loop import drive as closed_loop_drive
from nearlimits.core.envelope import sample_envelope, sampling_substeps
from nearlimits.core.fitting import fit_approximation
from nearlimits.storage import TrackStore
from nearlimits.storage.vehicles import VehicleStore

from . import drives
from .cache import ResultCache
from .envelopes import Envelopes, Sampler
from .jobs import ClientGone, Job, JobManager, RequestPool, WorkContext
from .racelines import RaceLineRegistry
from .replays import ReplayRegistry

SAMPLING_DT_S = 1e-3
"""The envelope sampler's RK4 step, s (core.envelope's default, the one the API uses)."""
FLOAT64_COST = 2.5
"""A float64 rollout sub-step costs this many float32 ones (measured: 10^5 samples warm, 5.6 s float32
against 14.2 s float64 on 2 cores, BENCHMARKS.md 2026-12-13)."""


class TooCostly(NearLimitsError):
    """A request whose estimated compute time exceeds the per-request wall-time cap (the API's 413)."""

    def __init__(self, field: str, message: str):
        super().__init__(message)
        self.field = field


@dataclasses.dataclass(frozen=True)
class Limits:
    """How much work one request or job may ask for (the server's settings, as plain values)."""

    max_samples: int = 200_000
    json_max_samples: int = 50_000
    max_laps: int = 10
    max_horizon_s: float = 0.5
    """s"""
    max_upload_bytes: int = 2_000_000
    max_track_length_m: float = 30_000.0
    """m: longest uploaded circuit (its closed centreline, before resampling)"""
    max_track_points: int = 20_000
    """points of an uploaded circuit, as uploaded and after resampling"""
    request_timeout_s: float | None = 60.0
    """s: wall-time cap of one request-scoped computation (None: none)"""
    sampling_substeps_per_s: float = 1.5e6
    """float32 rollout sub-steps this machine integrates per second (the cost estimate's throughput;
    measured 1.8e6 on 2 EPYC cores: 10^5 samples x 100 steps x 1 sub-step in 5.6 s)"""

    def sampling_cost_s(
        self, vehicle: VehicleParams, vx_mps: float, n_samples: int, horizon_s: float, precision: str = "float32"
    ) -> float:
        """Estimated wall time of sampling an envelope, s: samples x steps x sub-steps over the
        measured throughput (infinite when the vehicle's sub-step count does not even compute)."""
        n_steps = max(1, round(horizon_s / SAMPLING_DT_S))
        try:
            substeps = sampling_substeps(vehicle, float(vx_mps), float(horizon_s), SAMPLING_DT_S)
        except NearLimitsError:
            raise  # a condition the model refuses (sub-step cap): the 422 naming it, not a 413
        except (OverflowError, ValueError, ZeroDivisionError):
            return math.inf
        factor = FLOAT64_COST if precision == "float64" else 1.0
        return n_samples * n_steps * substeps * factor / self.sampling_substeps_per_s

    def check_cost(self, estimate_s: float, what: str = "this envelope") -> None:
        """TooCostly (the API's 413) when ``estimate_s`` exceeds the per-request cap, with the advice
        to submit the work as a job (whose cap is longer)."""
        cap = self.request_timeout_s
        if cap is not None and not estimate_s <= cap:
            shown = "an unbounded time" if math.isinf(estimate_s) else f"about {estimate_s:.3g} s"
            raise TooCostly(
                "samples",
                f"{what} would take {shown} (samples x steps x sub-steps), more than the {cap:g} s cap per "
                "request (NEARLIMITS_REQUEST_TIMEOUT_S): ask for fewer samples, or submit it as a job "
                "(POST /api/jobs/envelope) and poll it",
            )

    def check_envelope(self, samples: int, horizon_s: float | None = None) -> None:
        """ParameterError naming the field when a request exceeds this server's bounds."""
        if samples > self.max_samples:
            raise ParameterError(
                "samples", f"must be <= {self.max_samples} on this server (NEARLIMITS_MAX_SAMPLES), got {samples}"
            )
        if horizon_s is not None and horizon_s > self.max_horizon_s:
            raise ParameterError("horizon_s", f"must be <= {self.max_horizon_s:g} s on this server, got {horizon_s:g}")

    def check_laps(self, laps: int) -> None:
        if laps > self.max_laps:
            raise ParameterError("laps", f"must be <= {self.max_laps} on this server (NEARLIMITS_MAX_LAPS), got {laps}")


@dataclasses.dataclass(frozen=True)
class Runtime:
    """The shared services of one process. ``closed_loop`` and ``fitter`` (and the envelope
    sampler, ``envelopes.sampler``) are the core's functions unless a test hands in stand-ins."""

    limits: Limits
    jobs: JobManager
    requests: RequestPool
    cache: ResultCache
    envelopes: Envelopes
    tracks: TrackStore
    vehicles: VehicleStore
    replays: ReplayRegistry
    closed_loop: Callable[..., Any] = closed_loop_drive
    fitter: Callable[..., Any] = fit_approximation
    racelines: RaceLineRegistry = dataclasses.field(default_factory=RaceLineRegistry)
    """Finished race lines and checked trajectories, for the viewer to draw."""

    @classmethod
    def create(
        cls,
        data_dir: Path | str | None = None,
        *,
        limits: Limits | None = None,
        workers: int = 2,
        max_pending_jobs: int = 16,
        max_kept_jobs: int = 200,
        cache_size: int = 32,
        max_jobs_per_client: int | None = None,
        job_timeout_s: float | None = None,
        job_idle_expiry_s: float | None = None,
        max_kept_result_bytes: int | None = None,
        max_queued_requests: int | None = None,
        max_requests_per_client: int | None = None,
        sampler: Sampler = sample_envelope,
        closed_loop: Callable[..., Any] = closed_loop_drive,
        fitter: Callable[..., Any] = fit_approximation,
    ) -> Runtime:
        """A runtime keeping uploads in ``data_dir/tracks`` and job results in ``data_dir/jobs``
        (None: nothing on disk, no uploads)."""
        root = Path(data_dir) if data_dir is not None else None
        cache = ResultCache(cache_size)
        limits = limits or Limits()
        jobs = JobManager(
            workers,
            max_pending_jobs,
            max_kept_jobs,
            results_dir=root / "jobs" if root else None,
            max_per_client=max_jobs_per_client,
            timeout_s=job_timeout_s,
            idle_expiry_s=job_idle_expiry_s,
            max_kept_bytes=max_kept_result_bytes,
        )
        requests = RequestPool(workers, max_queued_requests, max_requests_per_client, limits.request_timeout_s)
        return cls(
            limits=limits,
            jobs=jobs,
            requests=requests,
            cache=cache,
            envelopes=Envelopes(cache, sampler),
            tracks=TrackStore(
                root / "tracks" if root else None,
                max_points=limits.max_track_points,
                max_length_m=limits.max_track_length_m,
            ),
            vehicles=VehicleStore(root / "vehicles" if root else None),
            replays=ReplayRegistry(),
            closed_loop=closed_loop,
            fitter=fitter,
        )

    @property
    def sampler(self) -> Sampler:
        return self.envelopes.sampler

    # -- lifetime -------------------------------------------------------------------------------
    def start(self) -> None:
        """Accept work (again: an app's lifespan may run more than once)."""
        self.jobs.reopen()
        self.requests.reopen()

    def close(self) -> None:
        """Cancel queued and running work and stop accepting more."""
        self.jobs.shutdown(wait=False)
        self.requests.shutdown()

    # -- drives -------------------------------------------------------------------------------
    def _keep_replays(self, ctx: WorkContext, inputs: drives.DriveInputs, runs: list[dict[str, Any]]) -> None:
        if ctx.cancelled():
            return
        limit = f", {inputs.max_time_s:g} s" if inputs.max_time_s is not None else ""
        for run in runs:
            self.replays.add(f"{run['planner']} on {inputs.track.name}{limit}", run["replay"], inputs.track, ctx.job_id)

    def submit_drive(self, inputs: drives.DriveInputs, client: str | None = None, expires_idle: bool = False) -> Job:
        """A drive job of ``client`` (a remote address, 'viewer:<tab>'; counted in the per-client
        bound); its replay joins the registry when it succeeds. QueueFull when a bound is reached.
        ``expires_idle``: cancelled when nobody polls it (API clients; the viewer follows its own)."""

        def work(ctx: WorkContext) -> dict[str, Any]:
            result = drives.drive(inputs, ctx, self.closed_loop)
            self._keep_replays(ctx, inputs, [result])
            return result

        return self.jobs.submit("drive", work, client, expires_idle)

    def submit_compare(self, inputs: drives.DriveInputs, client: str | None = None, expires_idle: bool = False) -> Job:
        """A job driving the same run with both planners; both replays join the registry."""

        def work(ctx: WorkContext) -> dict[str, Any]:
            result = drives.compare(inputs, ctx, self.closed_loop)
            self._keep_replays(ctx, inputs, list(result["runs"].values()))
            return result

        return self.jobs.submit("compare", work, client, expires_idle)

    # -- request-scoped work ------------------------------------------------------------------
    async def cached_request(
        self,
        key: Hashable,
        work: Callable[[WorkContext], Any],
        is_disconnected: Callable[[], Awaitable[bool]] | None = None,
        client: str | None = None,
    ):
        """(result, cached) of a request-scoped computation: from the cache, else ``work(ctx)`` run
        in the request pool (bounded in all and per ``client``; QueueFull, TimedOut) and cached;
        None when the client disconnected (the work was cancelled)."""
        result = self.cache.get(key)
        if result is not None:
            return result, True
        try:
            result = await self.requests.run(work, is_disconnected, client=client)
        except ClientGone:
            return None
        self.cache.put(key, result)
        return result, False
