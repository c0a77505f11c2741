"""The track store: shipped TUM circuits plus uploaded ones, and the one way a track is resolved.

Uploaded files get a generated id (``u-`` + 12 hex digits) as their file name; the client's file
name is never used for a path, and ids are checked against :data:`TRACK_ID_PATTERN` before any
lookup, so a request cannot reach outside the upload folder. :meth:`TrackStore.resolve` takes a
track id, a shipped circuit's name ('Monza', any case) or a CSV file path.
"""

from __future__ import annotations

import json
import os
import re
import threading
import uuid
from collections.abc import Callable
from pathlib import Path

from nearlimits.core import NearLimitsError
from nearlimits.core.track import Track, parse_tum_csv

from .files import data_path, write_json, write_text
from .formats import DEFAULT_TRACK, read_track_file

TRACK_ID_PATTERN = r"^[a-z0-9][a-z0-9_-]{0,63}$"
"""Track ids: a shipped circuit's lower-case file stem ('spielberg') or an upload's 'u-<12 hex>'."""
_ID = re.compile(TRACK_ID_PATTERN)


class UnknownTrack(NearLimitsError):
    """No track with that id."""


class TrackStore:
    """Shipped circuits (nearlimits/data/tracks) and uploads under ``upload_dir`` (None: no uploads).

    Parsed tracks are kept per file and modification time. ``listeners`` are called with no
    argument after an upload (the viewer refreshes its track list).
    """

    def __init__(self, upload_dir: Path | None):
        self.upload_dir = Path(upload_dir) if upload_dir is not None else None
        self._parsed: dict[tuple[str, float], Track] = {}
        self._lock = threading.Lock()
        self.listeners: list[Callable[[], None]] = []

    def _shipped(self) -> dict[str, tuple[str, Path]]:
        folder = data_path("tracks")
        return {p.stem.lower(): (p.stem, p) for p in sorted(folder.glob("*.csv"))}

    def _uploaded(self) -> dict[str, tuple[str, Path]]:
        out: dict[str, tuple[str, Path]] = {}
        if self.upload_dir is None or not self.upload_dir.is_dir():
            return out
        for p in sorted(self.upload_dir.glob("u-*.csv")):
            name = p.stem
            try:
                name = str(json.loads(p.with_suffix(".json").read_text(encoding="utf-8")).get("name", name))[:64]
            except (OSError, ValueError, AttributeError):
                pass  # no readable metadata: the id is the name
            out[p.stem] = (name, p)
        return out

    def entries(self) -> list[tuple[str, str, str, Path]]:
        """(id, display name, 'shipped' | 'uploaded', path) for every track."""
        rows = [(i, n, "shipped", p) for i, (n, p) in self._shipped().items()]
        rows += [(i, n, "uploaded", p) for i, (n, p) in self._uploaded().items()]
        return rows

    def find(self, track_id: str) -> tuple[str, str, Path]:
        """(display name, source, path) of a track id; UnknownTrack naming the ids otherwise."""
        if not isinstance(track_id, str) or not _ID.match(track_id):
            raise UnknownTrack(f"track: {track_id!r} is not a track id (pattern {TRACK_ID_PATTERN})")
        for i, name, source, path in self.entries():
            if i == track_id:
                return name, source, path
        known = ", ".join(i for i, *_ in self.entries())
        raise UnknownTrack(f"track: unknown track {track_id!r}; available: {known}")

    def load(self, track_id: str) -> Track:
        """The parsed Track of a track id (cached per file and modification time)."""
        name, _, path = self.find(track_id)
        key = (str(path), path.stat().st_mtime)
        with self._lock:
            if key in self._parsed:
                return self._parsed[key]
        track = read_track_file(path, name=name)
        with self._lock:
            self._parsed[key] = track
        return track

    def resolve(self, spec: str | os.PathLike | None = None) -> Track:
        """A track from an id ('spielberg', 'u-...'), a shipped name ('Monza'), an existing CSV
        path, or None (the default circuit, Spielberg). An existing file wins over a name."""
        if spec is None:
            spec = DEFAULT_TRACK
        text = str(spec)
        if not Path(text).exists() and not text.endswith(".csv"):
            ids = {i for i, *_ in self.entries()}
            for candidate in (text, text.lower()):
                if candidate in ids:
                    return self.load(candidate)
        return read_track_file(text)

    def add(self, text: str, name: str) -> tuple[str, Track]:
        """Validate CSV text with the core parser, then store it under a fresh id."""
        if self.upload_dir is None:
            raise NearLimitsError("track: this store takes no uploads")
        track = parse_tum_csv(text, name=name)
        track_id = f"u-{uuid.uuid4().hex[:12]}"
        path = self.upload_dir / f"{track_id}.csv"
        write_text(path, text)
        write_json(path.with_suffix(".json"), {"name": name})
        with self._lock:
            self._parsed[(str(path), path.stat().st_mtime)] = track
        for listener in list(self.listeners):
            listener()
        return track_id, track


def load_track(spec: str | os.PathLike | None = None) -> Track:
    """A circuit from a TUM CSV path, a shipped circuit name ('Monza') or None (Spielberg)."""
    return TrackStore(None).resolve(spec)
