"""The runtime: what one process shares between its front ends, built once (``Runtime.create``).

The API (``server.app.create_app``), a command, the viewer and the examples all reach the same
bounded :class:`JobManager`, :class:`RequestPool`, result cache, :class:`TrackStore` and replay
registry through it, so a drive started from the viewer is a job the API lists, a drive finished
through the API shows in the viewer, and both answer an envelope query from one cache.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Awaitable, Callable, Hashable
from pathlib import Path
from typing import Any

from nearlimits.core import ParameterError
from nearlimits.core.closed_loop import drive as closed_loop_drive
from nearlimits.core.envelope import sample_envelope
from nearlimits.core.fitting import fit_approximation
from nearlimits.storage import TrackStore

from . import drives
from .cache import ResultCache
from .envelopes import Envelopes, Sampler
from .jobs import ClientGone, Job, JobManager, RequestPool, WorkContext
from .racelines import RaceLineRegistry
from .replays import ReplayRegistry


@dataclasses.dataclass(frozen=True)
class Limits:
    """How much work one request or job may ask for (the server's settings, as plain values)."""

    max_samples: int = 200_000
    json_max_samples: int = 50_000
    max_laps: int = 10
    max_horizon_s: float = 0.5
    """s"""
    max_upload_bytes: int = 2_000_000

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
        sampler: Sampler = sample_envelope,
        closed_loop: Callable[..., Any] = closed_loop_drive,
        fitter: Callable[..., Any] = fit_approximation,
    ) -> Runtime:
        """A runtime keeping uploads in ``data_dir/tracks`` and job results in ``data_dir/jobs``
        (None: nothing on disk, no uploads)."""
        root = Path(data_dir) if data_dir is not None else None
        cache = ResultCache(cache_size)
        return cls(
            limits=limits or Limits(),
            jobs=JobManager(workers, max_pending_jobs, max_kept_jobs, results_dir=root / "jobs" if root else None),
            requests=RequestPool(workers),
            cache=cache,
            envelopes=Envelopes(cache, sampler),
            tracks=TrackStore(root / "tracks" if root else None),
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

    def submit_drive(self, inputs: drives.DriveInputs) -> Job:
        """A drive job; its replay joins the registry when it succeeds. QueueFull when the queue is full."""

        def work(ctx: WorkContext) -> dict[str, Any]:
            result = drives.drive(inputs, ctx, self.closed_loop)
            self._keep_replays(ctx, inputs, [result])
            return result

        return self.jobs.submit("drive", work)

    def submit_compare(self, inputs: drives.DriveInputs) -> Job:
        """A job driving the same run with both planners; both replays join the registry."""

        def work(ctx: WorkContext) -> dict[str, Any]:
            result = drives.compare(inputs, ctx, self.closed_loop)
            self._keep_replays(ctx, inputs, list(result["runs"].values()))
            return result

        return self.jobs.submit("compare", work)

    # -- request-scoped work ------------------------------------------------------------------
    async def cached_request(
        self,
        key: Hashable,
        work: Callable[[WorkContext], Any],
        is_disconnected: Callable[[], Awaitable[bool]] | None = None,
    ):
        """(result, cached) of a request-scoped computation: from the cache, else ``work(ctx)`` run
        in the request pool and cached; None when the client disconnected (the work was cancelled)."""
        result = self.cache.get(key)
        if result is not None:
            return result, True
        try:
            result = await self.requests.run(work, is_disconnected)
        except ClientGone:
            return None
        self.cache.put(key, result)
        return result, False
