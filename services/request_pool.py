"""Request-scoped computations (envelope, quality) off the event loop, bounded in all and per client,
cancelled when the client disconnects and answered :class:`~.work.TimedOut` past their wall-time cap."""

from __future__ import annotations

import asyncio
import threading
from collections.abc import Awaitable, Callable
from concurrent.futures import ThreadPoolExecutor
from typing import Any

from .work import Cancelled, QueueFull, TimedOut, WorkContext


class ClientGone(Exception):
    """The HTTP client disconnected before its computation finished (the work was cancelled)."""


class RequestPool:
    """Request-scoped computations (envelope, quality) off the event loop: at most ``max_queued``
    queued or running (None: unbounded) and ``max_per_client`` of one client's, each cancelled on
    disconnect and answered :class:`TimedOut` past ``timeout_s`` of wall time."""

    def __init__(
        self,
        workers: int,
        max_queued: int | None = None,
        max_per_client: int | None = None,
        timeout_s: float | None = None,
    ):
        self._workers = workers
        self._executor = ThreadPoolExecutor(max_workers=workers, thread_name_prefix="nearlimits-req")
        self._lock = threading.Lock()
        self._active = 0
        self._per_client: dict[str, int] = {}
        self._closed = False
        self.max_queued = max_queued
        self.max_per_client = max_per_client
        self.timeout_s = timeout_s

    @property
    def active(self) -> int:
        """Computations queued or running (decremented only when the worker thread is done)."""
        with self._lock:
            return self._active

    def _admit(self, client: str | None) -> None:
        with self._lock:
            if self.max_queued is not None and self._active >= self.max_queued:
                raise QueueFull(
                    f"{self._active} computations are queued or running (limit {self.max_queued}, "
                    "NEARLIMITS_MAX_QUEUED_REQUESTS); retry later",
                    "max_queued_requests",
                )
            mine = self._per_client.get(client, 0) if client is not None else 0
            if client is not None and self.max_per_client is not None and mine >= self.max_per_client:
                raise QueueFull(
                    f"client {client} has {mine} computations queued or running (limit {self.max_per_client} "
                    "per client, NEARLIMITS_MAX_REQUESTS_PER_CLIENT); wait for one to finish",
                    "max_requests_per_client",
                )
            self._active += 1
            if client is not None:
                self._per_client[client] = mine + 1

    def _release(self, client: str | None) -> None:
        with self._lock:
            self._active -= 1
            if client is not None:
                left = self._per_client.get(client, 1) - 1
                if left > 0:
                    self._per_client[client] = left
                else:
                    self._per_client.pop(client, None)

    def _wrap(self, fn: Callable[[WorkContext], Any], ctx: WorkContext, client: str | None) -> Any:
        try:
            if ctx.cancelled():
                raise Cancelled()
            ctx.start()
            return fn(ctx)
        finally:
            self._release(client)

    async def run(
        self,
        fn: Callable[[WorkContext], Any],
        is_disconnected: Callable[[], Awaitable[bool]] | None = None,
        poll_s: float = 0.1,
        client: str | None = None,
    ) -> Any:
        """``fn(ctx)`` in a worker thread; QueueFull beyond the bounds, ClientGone when the client
        left, TimedOut past timeout_s (counted from submission: queueing is part of the wait)."""
        self._admit(client)
        ctx = WorkContext(timeout_s=self.timeout_s)
        ctx.start()
        loop = asyncio.get_running_loop()
        try:
            future = loop.run_in_executor(self._executor, self._wrap, fn, ctx, client)
        except RuntimeError:
            self._release(client)
            raise
        try:
            while True:
                done, _ = await asyncio.wait({future}, timeout=poll_s)
                if done:
                    return future.result()
                if is_disconnected is not None and await is_disconnected():
                    ctx.cancel()
                    raise ClientGone()
                if ctx.timed_out:
                    ctx.cancel()
                    raise TimedOut()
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
