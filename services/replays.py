"""The replay registry: finished drives' replays from every front end, for the viewer to play.

A drive job of the API, a click on the viewer's Drive button or an example script adds its
replay here; listeners (each viewer) are told of every new one. Entries keep the Track the run
drove, so an uploaded circuit is drawn without looking it up again.
"""

from __future__ import annotations

import dataclasses
import threading
from collections.abc import Callable, Mapping
from typing import Any


@dataclasses.dataclass(frozen=True)
class ReplayEntry:
    """A named replay (the ``replay`` dict of a DriveResult), its Track (or None) and the job it came from."""

    name: str
    replay: Mapping[str, Any]
    track: Any = None
    job_id: str | None = None


class ReplayRegistry:
    """Named replays in arrival order (at most ``max_entries``, oldest dropped), with listeners."""

    def __init__(self, max_entries: int = 50):
        self.max_entries = int(max_entries)
        self._entries: dict[str, ReplayEntry] = {}
        self._lock = threading.Lock()
        self.listeners: list[Callable[[ReplayEntry], None]] = []

    def add(self, name: str, replay: Mapping[str, Any], track: Any = None, job_id: str | None = None) -> ReplayEntry:
        """Keep ``replay`` under ``name`` (a taken name gets ' (2)', ' (3)' ...) and tell the listeners."""
        with self._lock:
            unique, k = name, 2
            while unique in self._entries:
                unique, k = f"{name} ({k})", k + 1
            entry = ReplayEntry(unique, replay, track, job_id)
            self._entries[unique] = entry
            while len(self._entries) > self.max_entries:
                self._entries.pop(next(iter(self._entries)))
            listeners = list(self.listeners)
        for listener in listeners:
            listener(entry)
        return entry

    def entries(self) -> list[ReplayEntry]:
        with self._lock:
            return list(self._entries.values())

    def for_job(self, job_id: str) -> list[ReplayEntry]:
        """The replays a job added, in the order it added them."""
        return [e for e in self.entries() if e.job_id == job_id]
