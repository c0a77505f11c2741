"""Bounded worker pools: background jobs (drive, compare, fit) and request-scoped computations.

Threads, not processes: the long work is JAX (XLA releases the GIL) and CasADi, a thread can read a
cancel flag between steps, and results need no pickling. Each pool has ``worker_count`` threads and
the job queue is bounded (``max_pending_jobs``): beyond it a submit raises :class:`QueueFull` (the
API answers 429, the viewer shows the message) rather than piling up.
A job that raises is marked failed with its message; it never takes the server down.
Cancellation is cooperative: the job's ``cancelled()`` (passed to ``drive(cancel=...)``) turns
true, and ``progress()`` raises :class:`Cancelled` so sampling loops stop at their next report.
"""

from __future__ import annotations

import asyncio
import dataclasses
import logging
import threading
import time
import uuid
from collections import OrderedDict
from collections.abc import Awaitable, Callable
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path
from typing import Any

from nearlimits.core import NearLimitsError
from nearlimits.storage import write_json

log = logging.getLogger("nearlimits.services.jobs")


class Cancelled(Exception):
    """Raised inside a worker when its job or request was cancelled."""


class QueueFull(Exception):
    """The job queue holds max_pending_jobs unfinished jobs."""


class WorkContext:
    """What a piece of work sees: report progress, ask whether to stop."""

    def __init__(self, job_id: str | None = None, on_progress: Callable[[float], None] | None = None) -> None:
        self._cancel = threading.Event()
        self.progress_fraction = 0.0
        self.job_id = job_id
        """The job this work runs as (None for request-scoped or command-line work)."""
        self._on_progress = on_progress

    def cancel(self) -> None:
        self._cancel.set()

    def cancelled(self) -> bool:
        return self._cancel.is_set()

    def progress(self, fraction: float) -> None:
        """Record progress in [0, 1]; raises Cancelled when the work should stop."""
        try:
            f = float(fraction)
        except (TypeError, ValueError):
            f = self.progress_fraction
        self.progress_fraction = min(1.0, max(self.progress_fraction, f if f == f else 0.0))
        if self._on_progress is not None:
            self._on_progress(self.progress_fraction)
        if self._cancel.is_set():
            raise Cancelled()


@dataclasses.dataclass
class Job:
    id: str
    kind: str
    context: WorkContext
    status: str = "queued"
    created_at: float = dataclasses.field(default_factory=time.time)
    started_at: float | None = None
    finished_at: float | None = None
    error: str | None = None
    result: Any = None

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
    """Background jobs with ids, progress, a result or an error message, and cancellation."""

    def __init__(self, workers: int, max_pending: int, max_kept: int, results_dir: Path | None = None):
        self._workers = workers
        self._executor = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="nearlimits-job")
        self._jobs: OrderedDict[str, Job] = OrderedDict()
        self._lock = threading.Lock()
        self.max_pending = max_pending
        self.max_kept = max_kept
        self.results_dir = results_dir
        self._closed = False

    def submit(self, kind: str, fn: Callable[[WorkContext], Any]) -> Job:
        """Queue ``fn(ctx)`` as a job of ``kind``; QueueFull when max_pending jobs are unfinished."""
        with self._lock:
            if self._closed:
                raise QueueFull("the server is shutting down")
            unfinished = sum(j.status in ("queued", "running") for j in self._jobs.values())
            if unfinished >= self.max_pending:
                raise QueueFull(f"{unfinished} jobs are queued or running (limit {self.max_pending}); retry later")
            job_id = uuid.uuid4().hex
            job = Job(id=job_id, kind=kind, context=WorkContext(job_id))
            self._jobs[job.id] = job
            self._forget_old()
        self._executor.submit(self._run, job, fn)
        return job

    def _forget_old(self) -> None:
        finished = [k for k, j in self._jobs.items() if j.status not in ("queued", "running")]
        for key in finished[: max(0, len(self._jobs) - self.max_kept)]:
            del self._jobs[key]

    def _run(self, job: Job, fn: Callable[[WorkContext], Any]) -> None:
        if job.context.cancelled():
            job.status, job.finished_at = "cancelled", time.time()
            return
        job.status, job.started_at = "running", time.time()
        try:
            result = fn(job.context)
            if job.context.cancelled():
                job.status = "cancelled"
            else:
                if self.results_dir is not None:
                    write_json(self.results_dir / f"{job.id}.json", {"id": job.id, "kind": job.kind, "result": result})
                job.result, job.status = result, "succeeded"
        except Cancelled:
            job.status = "cancelled"
        except NearLimitsError as exc:
            job.status, job.error = "failed", str(exc)
        except Exception as exc:  # a bug in the work: record it, keep serving
            log.exception("job %s (%s) failed", job.id, job.kind)
            job.status, job.error = "failed", f"{type(exc).__name__}: {exc}"
        finally:
            job.finished_at = time.time()

    def get(self, job_id: str) -> Job | None:
        with self._lock:
            return self._jobs.get(job_id)

    def list(self) -> list[Job]:
        """The jobs kept in memory (unfinished ones and the latest max_kept finished), oldest first."""
        with self._lock:
            return list(self._jobs.values())

    def cancel(self, job_id: str) -> Job | None:
        job = self.get(job_id)
        if job is not None and job.status in ("queued", "running"):
            job.context.cancel()
            if job.status == "queued":
                job.status, job.finished_at = "cancelled", time.time()
        return job

    def counts(self) -> tuple[int, int]:
        """(queued, running)."""
        with self._lock:
            states = [j.status for j in self._jobs.values()]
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
        for job in jobs:
            if job.status in ("queued", "running"):
                job.context.cancel()
            if job.status == "queued":
                job.status, job.finished_at = "cancelled", time.time()
        self._executor.shutdown(wait=wait, cancel_futures=True)


class ClientGone(Exception):
    """The HTTP client disconnected before its computation finished (the work was cancelled)."""


class RequestPool:
    """Request-scoped computations (envelope, quality) off the event loop, cancelled on disconnect."""

    def __init__(self, workers: int):
        self._workers = workers
        self._executor = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="nearlimits-req")
        self._lock = threading.Lock()
        self._active = 0
        self._closed = False

    @property
    def active(self) -> int:
        """Computations queued or running (decremented only when the worker thread is done)."""
        with self._lock:
            return self._active

    def _wrap(self, fn: Callable[[WorkContext], Any], ctx: WorkContext) -> Any:
        try:
            if ctx.cancelled():
                raise Cancelled()
            return fn(ctx)
        finally:
            with self._lock:
                self._active -= 1

    async def run(
        self,
        fn: Callable[[WorkContext], Any],
        is_disconnected: Callable[[], Awaitable[bool]] | None = None,
        poll_s: float = 0.1,
    ) -> Any:
        ctx = WorkContext()
        with self._lock:
            self._active += 1
        loop = asyncio.get_running_loop()
        try:
            future = loop.run_in_executor(self._executor, self._wrap, fn, ctx)
        except RuntimeError:
            with self._lock:
                self._active -= 1
            raise
        try:
            while True:
                done, _ = await asyncio.wait({future}, timeout=poll_s)
                if done:
                    return future.result()
                if is_disconnected is not None and await is_disconnected():
                    ctx.cancel()
                    raise ClientGone()
        finally:
            if not future.done():
                ctx.cancel()
                # Nobody awaits it any more: consume its Cancelled so asyncio does not log it.
                future.add_done_callback(lambda f: f.cancelled() or f.exception())

    def reopen(self) -> None:
        with self._lock:
            if self._closed:
                self._executor = ThreadPoolExecutor(max_workers=self._workers, thread_name_prefix="nearlimits-req")
                self._closed = False

    def shutdown(self) -> None:
        with self._lock:
            self._closed = True
        self._executor.shutdown(wait=False, cancel_futures=True)
