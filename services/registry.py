"""A named registry: entries under unique names in arrival order (at most ``max_entries``, oldest
dropped), with listeners told of each new one. The replays and the race lines the viewer draws
are both kept this way (:mod:`.replays`, :mod:`.racelines`)."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Generic, TypeVar

E = TypeVar("E")


class NamedRegistry(Generic[E]):
    """Thread-safe: front ends (API jobs, viewer clicks) add while viewers read."""

    def __init__(self, max_entries: int = 50):
        self.max_entries = int(max_entries)
        self._entries: dict[str, E] = {}
        self._lock = threading.Lock()
        self.listeners: list[Callable[[E], None]] = []

    def _keep(self, name: str, make: Callable[[str], E]) -> E:
        """Keep ``make(unique)`` under ``name`` (a taken name gets ' (2)', ' (3)' ...) and tell the listeners."""
        with self._lock:
            unique, k = name, 2
            while unique in self._entries:
                unique, k = f"{name} ({k})", k + 1
            entry = make(unique)
            self._entries[unique] = entry
            while len(self._entries) > self.max_entries:
                self._entries.pop(next(iter(self._entries)))
            listeners = list(self.listeners)
        for listener in listeners:
            listener(entry)
        return entry

    def entries(self) -> list[E]:
        with self._lock:
            return list(self._entries.values())

    def get(self, name: str) -> E | None:
        with self._lock:
            return self._entries.get(name)
