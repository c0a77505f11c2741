"""The one result cache: a thread-safe LRU shared by the API, the command line and the viewer.

Keys are hashable descriptions of fully resolved work: an :class:`~nearlimits.services.envelopes.
EnvelopeQuery` (frozen, the vehicle expanded to all its parameters, so a preset name and the same
vehicle given inline share an entry), or a :func:`request_key` digest. Values are immutable results.
"""

from __future__ import annotations

import hashlib
import json
import threading
from collections import OrderedDict
from collections.abc import Hashable
from typing import Any


def request_key(kind: str, payload: Any) -> str:
    """Stable digest of a JSON-able payload (sorted keys, floats as repr)."""
    text = json.dumps([kind, payload], sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()


class ResultCache:
    """Least-recently-used mapping with a fixed number of entries (0 disables it)."""

    def __init__(self, max_entries: int):
        self.max_entries = int(max_entries)
        self._data: OrderedDict[Hashable, Any] = OrderedDict()
        self._lock = threading.Lock()
        self.hits = 0
        self.misses = 0

    def get(self, key: Hashable) -> Any | None:
        with self._lock:
            if key in self._data:
                self._data.move_to_end(key)
                self.hits += 1
                return self._data[key]
            self.misses += 1
            return None

    def peek(self, key: Hashable) -> Any | None:
        """The value under ``key`` without counting a hit or refreshing its age."""
        with self._lock:
            return self._data.get(key)

    def put(self, key: Hashable, value: Any) -> None:
        if self.max_entries <= 0:
            return
        with self._lock:
            self._data[key] = value
            self._data.move_to_end(key)
            while len(self._data) > self.max_entries:
                self._data.popitem(last=False)

    def items(self) -> list[tuple[Hashable, Any]]:
        """A snapshot of (key, value), oldest first."""
        with self._lock:
            return list(self._data.items())

    def __len__(self) -> int:
        with self._lock:
            return len(self._data)

    def clear(self) -> None:
        with self._lock:
            self._data.clear()
