"""What a piece of work sees (:class:`WorkContext`: progress, cancellation, a wall-time cap) and
the exceptions the bounded pools raise (``jobs.JobManager``, ``request_pool.RequestPool``)."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable


class Cancelled(Exception):
    """Raised inside a worker when its job or request was cancelled."""


class TimedOut(Cancelled):
    """Raised inside a worker when its work ran past its wall-time cap."""


class QueueFull(Exception):
    """A bound on queued or running work is reached; ``setting`` names what sets it."""

    def __init__(self, message: str, setting: str | None = None):
        super().__init__(message)
        self.setting = setting


class WorkContext:
    """What a piece of work sees: report progress, ask whether to stop (cancelled, or past the
    wall-time cap ``timeout_s``, counted from :meth:`start`)."""

    def __init__(
        self,
        job_id: str | None = None,
        on_progress: Callable[[float], None] | None = None,
        timeout_s: float | None = None,
    ) -> None:
        self._cancel = threading.Event()
        self.progress_fraction = 0.0
        self.job_id = job_id
        """The job this work runs as (None for request-scoped or command-line work)."""
        self._on_progress = on_progress
        self.timeout_s = timeout_s
        self._deadline: float | None = None

    def start(self) -> None:
        """The work begins now: its wall-time cap counts from here."""
        if self.timeout_s is not None:
            self._deadline = time.monotonic() + self.timeout_s

    def cancel(self) -> None:
        self._cancel.set()

    @property
    def timed_out(self) -> bool:
        return self._deadline is not None and time.monotonic() > self._deadline

    def cancelled(self) -> bool:
        return self._cancel.is_set() or self.timed_out

    def progress(self, fraction: float) -> None:
        """Record progress in [0, 1]; raises Cancelled (TimedOut past the cap) when the work should stop."""
        try:
            f = float(fraction)
        except (TypeError, ValueError):
            f = self.progress_fraction
        self.progress_fraction = min(1.0, max(self.progress_fraction, f if f == f else 0.0))
        if self._on_progress is not None:
            self._on_progress(self.progress_fraction)
        if self._cancel.is_set():
            raise Cancelled()
        if self.timed_out:
            raise TimedOut()
