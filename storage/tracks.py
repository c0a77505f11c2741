"""The track store: shipped TUM circuits plus uploaded ones, and the one way a track is resolved.

Uploaded files get a generated id (``u-`` + 12 hex digits) as their file name; the client's file
name is never used for a path, and ids are checked against :data:`TRACK_ID_PATTERN` before any
lookup, so a request cannot reach outside the upload folder; symbolic links in the upload folder
are ignored (never followed). :meth:`TrackStore.resolve` takes a track id, a shipped circuit's
name ('Monza', any case) or a CSV file path.

An upload is bounded before the core resamples it (points as uploaded, closed centreline length)
and after (points of the resampled centreline): a dozen points on a 50 km circle would otherwise
resample to 3 x 10^5 points. Parsed tracks are kept in a small LRU keyed by the file's bytes; the
listing reads each upload's metadata (name, length) once and keeps it in an in-memory index.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import threading
import uuid
from collections import OrderedDict
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

from nearlimits.core import NearLimitsError, ParameterError

if TYPE_CHECKING:  # parse_tum_csv is imported where used: core.track loads scipy (docs/architecture.md)
    from nearlimits.core.track import Track

from .files import data_path, write_json, write_text
from .formats import DEFAULT_TRACK, read_track_file
from .vehicles import StoreFull

TRACK_ID_PATTERN = r"^[a-z0-9][a-z0-9_-]{0,63}$"
"""Track ids: a shipped circuit's lower-case file stem ('spielberg') or an upload's 'u-<12 hex>'."""
_ID = re.compile(TRACK_ID_PATTERN)
PARSED_CACHE_ENTRIES = 16
"""Parsed tracks kept in memory (least recently used dropped first)."""
MAX_UPLOADS = 500
"""Uploaded tracks one store keeps (beyond it an upload is refused until some are deleted)."""


class UnknownTrack(NearLimitsError):
    """No track with that id."""


def raw_extent(text: str) -> tuple[int, float]:
    """(points, closed centreline length in m) of TUM CSV text as uploaded, before any resampling;
    rows that do not parse are skipped here (the core parser names them afterwards)."""
    xs: list[float] = []
    ys: list[float] = []
    for raw in text.splitlines():
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        parts = line.split(",")
        try:
            x, y = float(parts[0]), float(parts[1])
        except (ValueError, IndexError):
            continue
        if math.isfinite(x) and math.isfinite(y):
            xs.append(x)
            ys.append(y)
    length = sum(math.hypot(xs[i] - xs[i - 1], ys[i] - ys[i - 1]) for i in range(len(xs))) if len(xs) > 1 else 0.0
    return len(xs), length


class TrackStore:
    """Shipped circuits (nearlimits/data/tracks) and uploads under ``upload_dir`` (None: no uploads),
    uploads bounded to ``max_points`` points and ``max_length_m`` (m) of closed centreline, and to
    ``max_uploads`` files (StoreFull beyond it: a client cannot fill the disk).

    ``listeners`` are called with no argument after an upload or a deletion (the viewer refreshes
    its track list).
    """

    def __init__(
        self,
        upload_dir: Path | None,
        max_points: int = 20_000,
        max_length_m: float = 30_000.0,
        max_uploads: int = MAX_UPLOADS,
    ):
        self.upload_dir = Path(upload_dir) if upload_dir is not None else None
        self.max_uploads = int(max_uploads)
        self.max_points = int(max_points)
        self.max_length_m = float(max_length_m)
        self._parsed: OrderedDict[str, Track] = OrderedDict()
        self._index: dict[str, tuple[float, str, float | None]] = {}
        """upload file name -> (mtime, display name, length m or None)"""
        self._lengths: dict[str, float] = {}
        self._lock = threading.Lock()
        self.listeners: list[Callable[[], None]] = []

    def _shipped(self) -> dict[str, tuple[str, Path]]:
        folder = data_path("tracks")
        return {p.stem.lower(): (p.stem, p) for p in sorted(folder.glob("*.csv"))}

    def _meta(self, p: Path) -> tuple[str, float | None]:
        """(display name, length m or None) of an upload, from its metadata file, cached per mtime."""
        try:
            mtime = p.stat().st_mtime
        except OSError:
            return p.stem, None
        with self._lock:
            hit = self._index.get(p.name)
        if hit is not None and hit[0] == mtime:
            return hit[1], hit[2]
        name, length = p.stem, None
        meta = p.with_suffix(".json")
        try:
            if not meta.is_symlink():
                data = json.loads(meta.read_text(encoding="utf-8"))
                name = str(data.get("name", name))[:64]
                length = float(data["length_m"]) if data.get("length_m") is not None else None
        except (OSError, ValueError, AttributeError, KeyError, TypeError):
            pass  # no readable metadata: the id is the name, the length unknown
        with self._lock:
            self._index[p.name] = (mtime, name, length)
        return name, length

    def _uploaded(self) -> dict[str, tuple[str, Path]]:
        out: dict[str, tuple[str, Path]] = {}
        if self.upload_dir is None or not self.upload_dir.is_dir():
            return out
        for p in sorted(self.upload_dir.glob("u-*.csv")):
            if p.is_symlink() or not _ID.match(p.stem):
                continue  # never follow a link planted in the upload folder
            out[p.stem] = (self._meta(p)[0], p)
        return out

    def entries(self) -> list[tuple[str, str, str, Path]]:
        """(id, display name, 'shipped' | 'uploaded', path) for every track."""
        rows = [(i, n, "shipped", p) for i, (n, p) in self._shipped().items()]
        rows += [(i, n, "uploaded", p) for i, (n, p) in self._uploaded().items()]
        return rows

    def summaries(self) -> list[tuple[str, str, str, float | None]]:
        """(id, display name, source, centreline length m or None when unreadable) for every track,
        without parsing uploads (their length is in their metadata)."""
        out = []
        for track_id, name, source, path in self.entries():
            if source == "uploaded":
                length = self._meta(path)[1]
            else:
                length = self._lengths.get(track_id)
                if length is None:
                    try:
                        length = self._lengths[track_id] = float(self.load(track_id).length_m)
                    except (NearLimitsError, OSError):
                        length = None
            out.append((track_id, name, source, length))
        return out

    def find(self, track_id: str) -> tuple[str, str, Path]:
        """(display name, source, path) of a track id; UnknownTrack naming the ids otherwise."""
        if not isinstance(track_id, str) or not _ID.match(track_id):
            raise UnknownTrack(f"track: {track_id[:80]!r} is not a track id (pattern {TRACK_ID_PATTERN})")
        entries = self.entries()
        for i, name, source, path in entries:
            if i == track_id:
                return name, source, path
        known = ", ".join(i for i, *_ in entries)
        raise UnknownTrack(f"track: unknown track {track_id!r}; available: {known}")

    def _cached(self, data: bytes, name: str) -> Track:
        key = f"{hashlib.sha256(data).hexdigest()}:{name}"
        with self._lock:
            if key in self._parsed:
                self._parsed.move_to_end(key)
                return self._parsed[key]
        from nearlimits.core.track import parse_tum_csv

        track = parse_tum_csv(data.decode("utf-8"), name=name)
        self._remember(key, track)
        return track

    def _remember(self, key: str, track: Track) -> None:
        with self._lock:
            self._parsed[key] = track
            self._parsed.move_to_end(key)
            while len(self._parsed) > PARSED_CACHE_ENTRIES:
                self._parsed.popitem(last=False)

    def load(self, track_id: str) -> Track:
        """The parsed Track of a track id (kept in an LRU keyed by the file's bytes)."""
        name, _, path = self.find(track_id)
        try:
            data = path.read_bytes()
        except OSError as exc:
            raise NearLimitsError(f"track: {track_id!r} cannot be read ({exc.strerror or 'I/O error'})") from None
        try:
            return self._cached(data, name)
        except UnicodeDecodeError:
            raise NearLimitsError(f"track: {track_id!r} is not UTF-8 text") from None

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

    def check_extent(self, text: str) -> None:
        """ParameterError('file', ...) when CSV text has more points or a longer closed centreline
        than this store accepts (checked before the core resamples it)."""
        points, length = raw_extent(text)
        if points > self.max_points:
            raise ParameterError(
                "file", f"at most {self.max_points} points (NEARLIMITS_MAX_TRACK_POINTS), got {points}"
            )
        if length > self.max_length_m:
            raise ParameterError(
                "file",
                f"circuit length must be <= {self.max_length_m:g} m (NEARLIMITS_MAX_TRACK_LENGTH_M), "
                f"got {length:.0f} m",
            )

    def add(self, text: str, name: str) -> tuple[str, Track]:
        """Validate CSV text (bounds, then the core parser), then store it under a fresh id."""
        if self.upload_dir is None:
            raise NearLimitsError("track: this store takes no uploads")
        stored = len(self._uploaded())
        if stored >= self.max_uploads:
            raise StoreFull(
                f"file: {stored} uploaded tracks are stored (limit {self.max_uploads}); "
                "delete some first (DELETE /api/tracks/{id})"
            )
        self.check_extent(text)
        from nearlimits.core.track import parse_tum_csv

        track = parse_tum_csv(text, name=name)
        if len(track.x_m) > self.max_points:
            raise ParameterError(
                "file",
                f"resamples to {len(track.x_m)} points, more than {self.max_points} (NEARLIMITS_MAX_TRACK_POINTS)",
            )
        track_id = f"u-{uuid.uuid4().hex[:12]}"
        path = self.upload_dir / f"{track_id}.csv"
        write_json(path.with_suffix(".json"), {"name": name, "length_m": float(track.length_m)})
        write_text(path, text)
        self._remember(f"{hashlib.sha256(text.encode('utf-8')).hexdigest()}:{name}", track)
        self._notify()
        return track_id, track

    def delete(self, track_id: str) -> None:
        """Remove an uploaded track (UnknownTrack for an unknown id; a shipped one cannot go)."""
        _, source, path = self.find(track_id)
        if source != "uploaded":
            raise ParameterError("track", f"{track_id!r} is a shipped circuit; only uploaded tracks can be deleted")
        path.unlink(missing_ok=True)
        path.with_suffix(".json").unlink(missing_ok=True)
        with self._lock:
            self._index.pop(path.name, None)
        self._notify()

    def _notify(self) -> None:
        for listener in list(self.listeners):
            listener()


def load_track(spec: str | os.PathLike | None = None) -> Track:
    """A circuit from a TUM CSV path, a shipped circuit name ('Monza') or None (Spielberg)."""
    return TrackStore(None).resolve(spec)
