"""The one result cache: a thread-safe LRU shared by the API, the command line and the viewer.

Keys are hashable descriptions of fully resolved work: an :class:`~nearlimits.services.envelopes.
EnvelopeQuery` (frozen, the vehicle expanded to all its parameters, so a preset name and the same
vehicle given inline share an entry), or a :func:`request_key` digest. Values are immutable results.
A vehicle's name is a label, not a parameter: the cache compares a key's vehicle without it (as the
core's compile key does), so two equal cars under two names share one entry; a front end names the
vehicle as its own request did.
"""

from __future__ import annotations

import dataclasses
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


ANY_NAME = "*"
"""The vehicle name every key is compared under."""


def canonical_key(key: Hashable) -> Hashable:
    """``key`` with its ``vehicle``'s name (a frozen dataclass field) replaced by ANY_NAME; other keys as is."""
    vehicle = getattr(key, "vehicle", None)
    if (
        dataclasses.is_dataclass(key)
        and dataclasses.is_dataclass(vehicle)
        and getattr(vehicle, "name", ANY_NAME) != ANY_NAME
    ):
        return dataclasses.replace(key, vehicle=dataclasses.replace(vehicle, name=ANY_NAME))
    return key


class ResultCache:
    """Least-recently-used mapping with a fixed number of entries (0 disables it)."""

    def __init__(self, max_entries: int):
        self.max_entries = int(max_entries)
        self._data: OrderedDict[Hashable, tuple[Hashable, Any]] = OrderedDict()
        """canonical key -> (the key as first put, value)"""
        self._lock = threading.Lock()
        self.hits = 0
        self.misses = 0

    def get(self, key: Hashable) -> Any | None:
        key = canonical_key(key)
        with self._lock:
            if key in self._data:
                self._data.move_to_end(key)
                self.hits += 1
                return self._data[key][1]
            self.misses += 1
            return None

    def peek(self, key: Hashable) -> Any | None:
        """The value under ``key`` without counting a hit or refreshing its age."""
        key = canonical_key(key)
        with self._lock:
            entry = self._data.get(key)
            return None if entry is None else entry[1]

    def put(self, key: Hashable, value: Any) -> None:
        if self.max_entries <= 0:
            return
        canonical = canonical_key(key)
        with self._lock:
            self._data[canonical] = (key, value)
            self._data.move_to_end(canonical)
            while len(self._data) > self.max_entries:
                self._data.popitem(last=False)

    def items(self) -> list[tuple[Hashable, Any]]:
        """A snapshot of (key as put, value), oldest first."""
        with self._lock:
            return list(self._data.values())

    def __len__(self) -> int:
        with self._lock:
            return len(self._data)

    def clear(self) -> None:
        with self._lock:
            self._data.clear()
