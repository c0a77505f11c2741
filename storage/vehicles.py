"""The vehicle store: preset cars, shipped tires, and uploaded vehicles and ``.tir`` tires.

Mirrors :class:`~nearlimits.storage.tracks.TrackStore`: an upload gets a generated id (``v-`` or
``t-`` + 12 hex digits) as its file name, never the client's; ids are checked against a strict
pattern before any lookup; links are not followed (a symlink in the folder is ignored, a file is
opened with ``O_NOFOLLOW``); an in-memory index (id -> entry) is built from the folder once and
kept up to date by :meth:`add_vehicle`, :meth:`add_tire` and :meth:`delete` (rescanned on a miss,
so another process's upload is found).

On disk, under ``upload_dir``: ``v-<hex>.json`` holds the validated vehicle (``VehicleParams.to_dict``)
with its display name, source format and the keys the import did not use; ``t-<hex>.tir`` is the
uploaded property file as sent, ``t-<hex>.json`` its display name.
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import threading
import uuid
from collections.abc import Callable
from pathlib import Path
from typing import Any

from nearlimits.core import PRESETS, NearLimitsError, ParameterError, TireParams, VehicleParams, preset

from .commonroad import MAX_YAML_BYTES, parse_simple_yaml, vehicle_from_commonroad
from .files import data_path, write_json, write_text
from .formats import COMMONROAD_SUFFIXES, vehicle_from_json
from .tir import MAX_TIR_BYTES, parse_tir

VEHICLE_ID_PATTERN = r"^(v-[0-9a-f]{12}|[a-z0-9][a-z0-9_]{0,63})$"
"""Vehicle ids: a preset's name ('berline', 'bmw_320i') or an upload's 'v-<12 hex>'."""
TIRE_ID_PATTERN = r"^(t-[0-9a-f]{12}|[a-z0-9][a-z0-9_-]{0,63})$"
"""Tire ids: a shipped .tir's lower-case stem ('commonroad-adams') or an upload's 't-<12 hex>'."""
UPLOADED_VEHICLE = re.compile(r"^v-[0-9a-f]{12}$")
UPLOADED_TIRE = re.compile(r"^t-[0-9a-f]{12}$")
_VEHICLE_ID = re.compile(VEHICLE_ID_PATTERN)
_TIRE_ID = re.compile(TIRE_ID_PATTERN)

MAX_VEHICLE_BYTES = 200_000
"""Largest vehicle file (our JSON or a CommonRoad YAML) taken, bytes (real ones are 1-6 kB)."""
MAX_UPLOADS = 500
"""Uploads kept per kind (vehicles, tires): a bound on what requests can put on the disk."""
COMMONROAD_TIRE = ("vehicles", "commonroad", "parameters_tire.yaml")
"""CommonRoad's one tire file, merged into a parameter set that has no ``tire`` block (as CommonRoad does)."""


class UnknownVehicle(NearLimitsError):
    """No vehicle with that id."""


class UnknownTire(NearLimitsError):
    """No tire with that id."""


class StoreFull(NearLimitsError):
    """The store already keeps :data:`MAX_UPLOADS` uploads of this kind."""


@dataclasses.dataclass(frozen=True)
class Entry:
    """One vehicle or tire: kind ('vehicle' | 'tire'), id, display name, source ('preset' |
    'shipped' | 'uploaded'), the file (None for a preset) and what its import reported."""

    kind: str
    id: str
    name: str
    source: str
    path: Path | None
    info: dict[str, Any] = dataclasses.field(default_factory=dict)


def _read_nofollow(path: Path, limit: int) -> bytes:
    """The bytes of ``path`` (at most ``limit``), refusing a symbolic link."""
    fd = os.open(path, os.O_RDONLY | getattr(os, "O_NOFOLLOW", 0))
    with os.fdopen(fd, "rb") as fh:
        return fh.read(limit + 1)[:limit]


def _check_size(data: bytes, limit: int, what: str) -> None:
    if len(data) > limit:
        raise ParameterError("file", f"{what} must be at most {limit} bytes, got {len(data)}")


def _text(data: bytes, what: str) -> str:
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise ParameterError("file", f"{what} must be UTF-8 text") from None


class VehicleStore:
    """Presets (core ``PRESETS``), shipped tires (nearlimits/data/tires) and uploads under ``upload_dir``
    (None: no uploads). ``listeners`` are called with no argument after an upload or a deletion."""

    def __init__(self, upload_dir: Path | None):
        self.upload_dir = Path(upload_dir) if upload_dir is not None else None
        self._lock = threading.Lock()
        self._index: dict[tuple[str, str], Entry] = {}
        self._parsed: dict[str, VehicleParams | TireParams] = {}
        self.listeners: list[Callable[[], None]] = []
        self._scan()

    # -- the index ------------------------------------------------------------------------------
    def _scan(self) -> None:
        index = {("vehicle", n): Entry("vehicle", n, n, "preset", None) for n in sorted(PRESETS)}
        for p in sorted(data_path("tires").glob("*.tir")):
            index["tire", p.stem.lower()] = Entry("tire", p.stem.lower(), p.stem, "shipped", p)
        if self.upload_dir is not None and self.upload_dir.is_dir():
            for p in sorted(self.upload_dir.iterdir()):
                if p.is_symlink() or not p.is_file():
                    continue  # never follow a link planted in the folder
                if p.suffix == ".json" and UPLOADED_VEHICLE.match(p.stem):
                    index["vehicle", p.stem] = self._vehicle_entry(p)
                elif p.suffix == ".tir" and UPLOADED_TIRE.match(p.stem):
                    index["tire", p.stem] = self._tire_entry(p)
        with self._lock:
            self._index = index

    def _meta(self, path: Path) -> dict[str, Any]:
        try:
            data = json.loads(_read_nofollow(path, MAX_VEHICLE_BYTES))
        except (OSError, ValueError):
            return {}
        return data if isinstance(data, dict) else {}

    def _vehicle_entry(self, p: Path) -> Entry:
        meta = self._meta(p)
        info = {k: meta.get(k) for k in ("format", "unused", "notes") if k in meta}
        return Entry("vehicle", p.stem, str(meta.get("name", p.stem))[:64], "uploaded", p, info)

    def _tire_entry(self, p: Path) -> Entry:
        meta = self._meta(p.with_suffix(".json"))
        info = {k: meta.get(k) for k in ("fittyp", "tyreside", "unused", "notes") if k in meta}
        return Entry("tire", p.stem, str(meta.get("name", p.stem))[:64], "uploaded", p, info)

    def _find(self, kind: str, entry_id: str, pattern: re.Pattern, error: type[NearLimitsError]) -> Entry:
        entry = None
        if isinstance(entry_id, str) and pattern.match(entry_id):  # the pattern first: no path from a request
            with self._lock:
                entry = self._index.get((kind, entry_id))
            if entry is None and entry_id[:2] in ("v-", "t-"):
                self._scan()  # perhaps an upload by another process on the same data folder
                with self._lock:
                    entry = self._index.get((kind, entry_id))
        if entry is None:
            label = "preset or uploaded vehicle" if kind == "vehicle" else "shipped or uploaded tire"
            known = ", ".join(e.id for e in self.entries(kind))
            raise error(f"{kind}: unknown {label} {entry_id!r}; available: {known}")
        return entry

    def entries(self, kind: str) -> list[Entry]:
        """Every vehicle (kind 'vehicle': presets, then uploads) or tire ('tire': shipped, then uploads)."""
        with self._lock:
            return [e for (k, _), e in self._index.items() if k == kind]

    def find_vehicle(self, vehicle_id: str) -> Entry:
        """The entry of a vehicle id; UnknownVehicle naming the ids otherwise."""
        return self._find("vehicle", vehicle_id, _VEHICLE_ID, UnknownVehicle)

    def find_tire(self, tire_id: str) -> Entry:
        """The entry of a tire id; UnknownTire naming the ids otherwise."""
        return self._find("tire", tire_id, _TIRE_ID, UnknownTire)

    # -- loading --------------------------------------------------------------------------------
    def _cached(self, key: str, load: Callable[[], Any]):
        with self._lock:
            if key in self._parsed:
                return self._parsed[key]
        value = load()
        with self._lock:
            self._parsed[key] = value
        return value

    def vehicle(self, vehicle_id: str) -> VehicleParams:
        """The VehicleParams of a preset name or an uploaded vehicle's id."""
        entry = self.find_vehicle(vehicle_id)
        if entry.source == "preset":
            return preset(entry.id)

        def load() -> VehicleParams:
            try:
                return VehicleParams.from_dict(self._meta(entry.path)["vehicle"])
            except (KeyError, TypeError, ParameterError):
                raise UnknownVehicle(f"vehicle: stored vehicle {entry.id!r} is unreadable") from None

        return self._cached(str(entry.path), load)

    def tire(self, tire_id: str) -> TireParams:
        """The TireParams of a shipped tire's or an uploaded tire's id."""
        entry = self.find_tire(tire_id)

        def load() -> TireParams:
            try:
                text = _read_nofollow(entry.path, MAX_TIR_BYTES).decode("utf-8", errors="replace")
            except OSError:
                raise UnknownTire(f"tire: stored tire {entry.id!r} is unreadable") from None
            return parse_tir(text, source=entry.path.name).tire

        return self._cached(str(entry.path), load)

    # -- uploads --------------------------------------------------------------------------------
    def _new_id(self, prefix: str, kind: str) -> str:
        if self.upload_dir is None:
            raise NearLimitsError(f"{kind}: this store takes no uploads")
        if sum(1 for e in self.entries(kind) if e.source == "uploaded") >= MAX_UPLOADS:
            raise StoreFull(f"{kind}: this server keeps at most {MAX_UPLOADS} uploaded {kind}s; delete some")
        return f"{prefix}{uuid.uuid4().hex[:12]}"

    def _added(self, entry: Entry, parsed: VehicleParams | TireParams) -> None:
        with self._lock:
            self._index[entry.kind, entry.id] = entry
            self._parsed[str(entry.path)] = parsed
        for listener in list(self.listeners):
            listener()

    def add_tire(self, data: bytes, filename: str, name: str | None = None) -> tuple[Entry, TireParams]:
        """Validate a property file with :func:`parse_tir` (errors name SECTION.KEY) and store it as
        sent under a fresh id; shown as ``name`` (default: the file name's stem)."""
        _check_size(data, MAX_TIR_BYTES, "a .tir file")
        tir = parse_tir(_text(data, "a .tir file"), source=filename)
        display = (name or Path(filename).stem or "uploaded tire")[:64]
        tire_id = self._new_id("t-", "tire")
        path = self.upload_dir / f"{tire_id}.tir"
        info = {"fittyp": tir.fittyp, "tyreside": tir.tyreside, "unused": list(tir.unused), "notes": list(tir.notes)}
        write_json(path.with_suffix(".json"), {"name": display, **info})
        write_text(path, data.decode("utf-8"))
        entry = Entry("tire", tire_id, display, "uploaded", path, info)
        self._added(entry, tir.tire)
        return entry, tir.tire

    def parse_vehicle(
        self, data: bytes, filename: str, name: str | None = None
    ) -> tuple[VehicleParams, dict[str, Any]]:
        """A vehicle file's VehicleParams and what the import reported: our JSON (``"tire"`` may be
        a tire id) or a CommonRoad YAML, told by the file's ending, else by its first character. The
        car is named ``name``, else its JSON ``name``, else the file name's stem."""
        _check_size(data, min(MAX_VEHICLE_BYTES, MAX_YAML_BYTES), "a vehicle file")
        text = _text(data, "a vehicle file")
        suffix = Path(filename).suffix.lower()
        stem = Path(filename).stem[:64] or "uploaded vehicle"
        if suffix in COMMONROAD_SUFFIXES or (suffix != ".json" and not text.lstrip().startswith("{")):
            return self._commonroad(text, filename, name or stem)
        try:
            obj = json.loads(text)
        except json.JSONDecodeError as exc:
            raise ParameterError("file", f"not valid JSON: {exc.msg} at line {exc.lineno}") from None
        if isinstance(obj, dict):
            obj = {**obj, "name": name or obj.get("name") or stem}
            if isinstance(obj.get("tire"), str):
                obj["tire"] = self.tire(obj["tire"])
        try:
            vehicle = vehicle_from_json(obj, None)
        except ParameterError as exc:
            raise ParameterError(exc.field, f"{filename}: {exc.reason}") from None
        return vehicle, {"format": "json", "unused": [], "notes": []}

    def _commonroad(self, text: str, filename: str, name: str) -> tuple[VehicleParams, dict[str, Any]]:
        params = parse_simple_yaml(text, filename)
        notes = []
        if "tire" not in params:
            shipped = parse_simple_yaml(data_path(*COMMONROAD_TIRE).read_text(encoding="utf-8"), COMMONROAD_TIRE[-1])
            params["tire"] = shipped["tire"]
            notes.append("no tire block: CommonRoad's parameters_tire.yaml merged in, as CommonRoad does")
        try:
            vehicle, unused = vehicle_from_commonroad(params, name)
        except ParameterError as exc:
            raise ParameterError(exc.field, f"{filename}: {exc.reason}") from None
        return vehicle, {"format": "commonroad", "unused": list(unused), "notes": notes}

    def add_vehicle(self, data: bytes, filename: str, name: str | None = None) -> tuple[Entry, VehicleParams]:
        """Validate a vehicle file (:meth:`parse_vehicle`) and store the validated vehicle under a fresh id."""
        vehicle, info = self.parse_vehicle(data, filename, name)
        vehicle_id = self._new_id("v-", "vehicle")
        path = self.upload_dir / f"{vehicle_id}.json"
        write_json(path, {"name": vehicle.name, **info, "vehicle": vehicle.to_dict()})
        entry = Entry("vehicle", vehicle_id, vehicle.name, "uploaded", path, info)
        self._added(entry, vehicle)
        return entry, vehicle

    def delete(self, entry: Entry) -> None:
        """Remove an uploaded vehicle or tire (presets and shipped tires are not deletable)."""
        if entry.source != "uploaded" or entry.path is None:
            raise ParameterError("id", f"{entry.id!r} is {entry.source}; only uploads can be deleted")
        paths = [entry.path] if entry.kind == "vehicle" else [entry.path, entry.path.with_suffix(".json")]
        for p in paths:
            p.unlink(missing_ok=True)
        with self._lock:
            self._index.pop((entry.kind, entry.id), None)
            self._parsed.pop(str(entry.path), None)
        for listener in list(self.listeners):
            listener()


__all__ = [
    "MAX_UPLOADS",
    "MAX_VEHICLE_BYTES",
    "TIRE_ID_PATTERN",
    "VEHICLE_ID_PATTERN",
    "Entry",
    "StoreFull",
    "UnknownTire",
    "UnknownVehicle",
    "VehicleStore",
]
