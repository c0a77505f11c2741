"""Circuits the API serves: the shipped TUM tracks plus uploaded ones under ``data_dir/tracks``.

Uploaded files get a server-generated id (``u-`` + 12 hex digits) as their file name; the client's
file name is never used for a path, and ids are checked against a strict pattern before any lookup,
so a request cannot reach outside the storage folder.
"""

from __future__ import annotations

import json
import re
import threading
import uuid
from pathlib import Path
from typing import Any

from nearlimits.core import NearLimitsError

from . import schemas
from .io import data_path, write_json

_ID = re.compile(schemas.TRACK_ID_PATTERN)


class UnknownTrack(NearLimitsError):
    """No track with that id."""


class TrackStore:
    def __init__(self, upload_dir: Path):
        self.upload_dir = Path(upload_dir)
        self._parsed: dict[tuple[str, float], Any] = {}
        self._lock = threading.Lock()

    def _shipped(self) -> dict[str, tuple[str, Path]]:
        folder = data_path("tracks")
        return {p.stem.lower(): (p.stem, p) for p in sorted(folder.glob("*.csv"))}

    def _uploaded(self) -> dict[str, tuple[str, Path]]:
        out = {}
        if self.upload_dir.is_dir():
            for p in sorted(self.upload_dir.glob("u-*.csv")):
                meta = p.with_suffix(".json")
                name = p.stem
                try:
                    name = str(json.loads(meta.read_text(encoding="utf-8")).get("name", name))[:64]
                except (OSError, ValueError, AttributeError):
                    pass
                out[p.stem] = (name, p)
        return out

    def entries(self) -> list[tuple[str, str, str, Path]]:
        """(id, display name, 'shipped' | 'uploaded', path) for every track."""
        rows = [(i, n, "shipped", p) for i, (n, p) in self._shipped().items()]
        rows += [(i, n, "uploaded", p) for i, (n, p) in self._uploaded().items()]
        return rows

    def find(self, track_id: str) -> tuple[str, str, Path]:
        if not isinstance(track_id, str) or not _ID.match(track_id):
            raise UnknownTrack(f"track: {track_id!r} is not a track id (pattern {schemas.TRACK_ID_PATTERN})")
        for i, name, source, path in self.entries():
            if i == track_id:
                return name, source, path
        known = ", ".join(i for i, *_ in self.entries())
        raise UnknownTrack(f"track: unknown track {track_id!r}; available: {known}")

    def load(self, track_id: str):
        """Parsed Track (cached per file and modification time)."""
        from .compute import core_module

        track_mod = core_module("tracks")
        name, _, path = self.find(track_id)
        key = (str(path), path.stat().st_mtime)
        with self._lock:
            if key in self._parsed:
                return self._parsed[key]
        track = track_mod.parse_tum_csv(path.read_text(encoding="utf-8"), name=name)
        with self._lock:
            self._parsed[key] = track
        return track

    def add(self, text: str, name: str) -> tuple[str, Any]:
        """Validate CSV text with the core parser, then store it under a fresh id."""
        from .compute import core_module

        track = core_module("tracks").parse_tum_csv(text, name=name)
        track_id = f"u-{uuid.uuid4().hex[:12]}"
        self.upload_dir.mkdir(parents=True, exist_ok=True)
        path = self.upload_dir / f"{track_id}.csv"
        tmp = path.with_suffix(".tmp")
        tmp.write_text(text, encoding="utf-8")
        tmp.replace(path)
        write_json(path.with_suffix(".json"), {"name": name})
        with self._lock:
            self._parsed[(str(path), path.stat().st_mtime)] = track
        return track_id, track
