"""Bounded worker pools: background jobs (drive, compare, fit) and request-scoped computations.

Threads, not processes: the long work is JAX (XLA releases the GIL) and CasADi, a thread can read a
cancel flag between steps, and results need no pickling. Every bound refuses work rather than
piling it up, with :class:`QueueFull` naming the limit and the setting (the API answers 429, the
viewer shows the message): unfinished jobs in all (``max_pending``) and per client
(``max_per_client``); request-scoped computations queued or running in all and per client.
Work has a wall-time cap: past it, ``cancelled()`` turns true and ``progress()`` raises
:class:`TimedOut` (a job is marked failed with the cap named; a request answers 408). A job whose
client asked for expiry and has not polled it for ``idle_expiry_s`` is cancelled by a reaper
thread, so a client that submits and leaves does not keep the cores busy.
A job that raises is marked failed with its message; it never takes the server down. A result
that cannot be written to disk stays in memory (a warning is logged; the path is never shown).
Finished jobs are forgotten oldest first beyond ``max_kept`` jobs or ``max_kept_bytes`` of results.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import threading
import time
import uuid
from collections import OrderedDict
from collections.abc import Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from nearlimits.core import NearLimitsError
from nearlimits.storage import write_json

from .request_pool import ClientGone, RequestPool
from .work import Cancelled, QueueFull, TimedOut, WorkContext

__all__ = ["Cancelled", "ClientGone", "Job", "JobManager", "QueueFull", "RequestPool", "TimedOut", "WorkContext"]

log = logging.getLogger("nearlimits.services.jobs")

UNFINISHED = ("queued", "running")


@dataclasses.dataclass
class Job:
    id: str
    kind: str
    context: WorkContext
    client: str | None = None
    """Who submitted it (a remote address, 'viewer:<tab>'), for the per-client bound."""
    expires_idle: bool = False
    """Cancel it when nobody polled it (``JobManager.get``) for the manager's idle_expiry_s."""
    status: str = "queued"
    created_at: float = dataclasses.field(default_factory=time.time)
    started_at: float | None = None
    finished_at: float | None = None
    error: str | None = None
    result: Any = None
    result_bytes: int = 0
    last_seen: float = dataclasses.field(default_factory=time.monotonic)

    @property
    def progress(self) -> float:
        return 1.0 if self.status == "succeeded" else self.context.progress_fraction

    def as_dict(self, with_result: bool = True) -> dict[str, Any]:
        end = self.finished_at or (time.time() if self.started_at else None)
        return {
            "id": self.id,
            "kind": self.kind,
            "status": self.status,
            "progress": self.progress,
            "created_at": self.created_at,
            "started_at": self.started_at,
            "finished_at": self.finished_at,
            "elapsed_s": (end - self.started_at) if (self.started_at and end) else None,
            "error": self.error,
            "result": self.result if with_result else None,
        }


class JobManager:
    """Background jobs with ids, progress, a result or an error message, and cancellation.

    Bounds: ``max_pending`` unfinished jobs, ``max_per_client`` per client (None: no per-client
    bound), ``timeout_s`` of wall time per job, ``idle_expiry_s`` without a poll for jobs that
    expire, ``max_kept`` finished jobs and ``max_kept_bytes`` of their JSON results."""

    def __init__(
        self,
        workers: int,
        max_pending: int,
        max_kept: int,
        results_dir: Path | None = None,
        *,
        max_per_client: int | None = None,
        timeout_s: float | None = None,
        idle_expiry_s: float | None = None,
        max_kept_bytes: int | None = None,
    ):
        self._workers = workers
        self._executor = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="nearlimits-job")
        self._jobs: OrderedDict[str, Job] = OrderedDict()
        self._lock = threading.Lock()
        self.max_pending = max_pending
        self.max_kept = max_kept
        self.results_dir = results_dir
        self.max_per_client = max_per_client
        self.timeout_s = timeout_s
        self.idle_expiry_s = idle_expiry_s
        self.max_kept_bytes = max_kept_bytes
        self._closed = False
        self._stop = threading.Event()
        self._reaper: threading.Thread | None = None

    def submit(
        self, kind: str, fn: Callable[[WorkContext], Any], client: str | None = None, expires_idle: bool = False
    ) -> Job:
        """Queue ``fn(ctx)`` as a job of ``kind`` for ``client``; QueueFull naming the bound when
        max_pending jobs (or max_per_client of this client's) are unfinished."""
        with self._lock:
            if self._closed:
                raise QueueFull("the server is shutting down")
            unfinished = [j for j in self._jobs.values() if j.status in UNFINISHED]
            if len(unfinished) >= self.max_pending:
                raise QueueFull(
                    f"{len(unfinished)} jobs are queued or running (limit {self.max_pending}, "
                    "NEARLIMITS_MAX_PENDING_JOBS); retry later",
                    "max_pending_jobs",
                )
            mine = sum(j.client == client for j in unfinished)
            if client is not None and self.max_per_client is not None and mine >= self.max_per_client:
                raise QueueFull(
                    f"client {client} has {mine} jobs queued or running (limit {self.max_per_client} per "
                    "client, NEARLIMITS_MAX_JOBS_PER_CLIENT); wait for one to finish or cancel one",
                    "max_jobs_per_client",
                )
            job_id = uuid.uuid4().hex
            ctx = WorkContext(job_id, timeout_s=self.timeout_s)
            job = Job(id=job_id, kind=kind, context=ctx, client=client, expires_idle=expires_idle)
            self._jobs[job.id] = job
            self._forget_old()
            self._start_reaper()
        self._executor.submit(self._run, job, fn)
        return job

    def _forget_old(self) -> None:
        """Drop the oldest finished jobs (and their result files) beyond max_kept or max_kept_bytes."""
        finished = [j for j in self._jobs.values() if j.status not in UNFINISHED]
        kept_bytes = sum(j.result_bytes for j in finished)
        excess = len(self._jobs) - self.max_kept
        for job in finished:
            over_bytes = self.max_kept_bytes is not None and kept_bytes > self.max_kept_bytes
            if excess <= 0 and not over_bytes:
                break
            del self._jobs[job.id]
            excess -= 1
            kept_bytes -= job.result_bytes
            if self.results_dir is not None:
                (self.results_dir / f"{job.id}.json").unlink(missing_ok=True)

    def _keep_result(self, job: Job, result: Any) -> None:
        """Write the result file (when there is a folder) and keep the result in memory; a write that
        fails is logged, not fatal: the result stays available from memory."""
        text = json.dumps({"id": job.id, "kind": job.kind, "result": result}, allow_nan=False, default=str)
        job.result_bytes = len(text)
        if self.results_dir is not None:
            try:
                write_json(self.results_dir / f"{job.id}.json", json.loads(text))
            except (OSError, ValueError) as exc:
                log.warning("job %s: result kept in memory only, its file cannot be written: %s", job.id, exc)
        job.result, job.status = result, "succeeded"

    def _run(self, job: Job, fn: Callable[[WorkContext], Any]) -> None:
        if job.context.cancelled():
            job.status, job.finished_at = "cancelled", time.time()
            return
        job.status, job.started_at = "running", time.time()
        job.context.start()
        try:
            result = fn(job.context)
            if job.context.cancelled():
                raise TimedOut() if job.context.timed_out else Cancelled()
            self._keep_result(job, result)
        except TimedOut:
            job.status = "failed"
            job.error = f"ran past the wall-time cap of {self.timeout_s:g} s per job (NEARLIMITS_JOB_TIMEOUT_S)"
        except Cancelled:
            job.status = "cancelled"
        except NearLimitsError as exc:
            job.status, job.error = "failed", str(exc)
        except Exception as exc:  # a bug in the work: record it, keep serving
            log.exception("job %s (%s) failed", job.id, job.kind)
            job.status, job.error = "failed", f"{type(exc).__name__}: {exc}"
        finally:
            job.finished_at = time.time()
            with self._lock:
                self._forget_old()

    # -- the reaper: idle expiry (a job's wall-time cap is enforced by its own context) ------------
    def _start_reaper(self) -> None:
        if self.idle_expiry_s is None or (self._reaper is not None and self._reaper.is_alive()):
            return
        self._stop.clear()
        self._reaper = threading.Thread(target=self._reap_loop, name="nearlimits-job-reaper", daemon=True)
        self._reaper.start()

    def _reap_loop(self) -> None:
        period = min(1.0, max(0.05, self.idle_expiry_s / 4))
        while not self._stop.wait(period):
            self.expire_idle()

    def expire_idle(self) -> int:
        """Cancel the expiring jobs nobody polled for idle_expiry_s; returns how many."""
        if self.idle_expiry_s is None:
            return 0
        now = time.monotonic()
        with self._lock:
            stale = [
                j
                for j in self._jobs.values()
                if j.expires_idle and j.status in UNFINISHED and now - j.last_seen > self.idle_expiry_s
            ]
        for job in stale:
            job.error = f"expired: not polled for {self.idle_expiry_s:g} s (NEARLIMITS_JOB_IDLE_EXPIRY_S)"
            self.cancel(job.id)
        return len(stale)

    # -- reading and cancelling -----------------------------------------------------------------
    def get(self, job_id: str, touch: bool = True) -> Job | None:
        """The job (None when unknown or forgotten); ``touch``: this counts as its client's poll."""
        with self._lock:
            job = self._jobs.get(job_id)
            if job is not None and touch:
                job.last_seen = time.monotonic()
            return job

    def list(self) -> list[Job]:
        """The jobs kept in memory (unfinished ones and the latest kept finished), oldest first."""
        with self._lock:
            return list(self._jobs.values())

    def cancel(self, job_id: str) -> Job | None:
        job = self.get(job_id, touch=False)
        if job is not None and job.status in UNFINISHED:
            job.context.cancel()
            if job.status == "queued":
                job.status, job.finished_at = "cancelled", time.time()
        return job

    def counts(self, client: str | None = None) -> tuple[int, int]:
        """(queued, running), of every job or of one client's."""
        with self._lock:
            states = [j.status for j in self._jobs.values() if client is None or j.client == client]
        return states.count("queued"), states.count("running")

    def reopen(self) -> None:
        """Accept work again after :meth:`shutdown` (an app's lifespan may run more than once)."""
        with self._lock:
            if self._closed:
                self._executor = ThreadPoolExecutor(max_workers=self._workers, thread_name_prefix="nearlimits-job")
                self._closed = False

    def shutdown(self, wait: bool = False) -> None:
        with self._lock:
            self._closed = True
            jobs = list(self._jobs.values())
        self._stop.set()
        for job in jobs:
            if job.status in UNFINISHED:
                job.context.cancel()
            if job.status == "queued":
                job.status, job.finished_at = "cancelled", time.time()
        self._executor.shutdown(wait=wait, cancel_futures=True)
