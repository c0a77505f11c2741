"""The file formats of nearlimits: vehicles (JSON, CommonRoad YAML, a .tir tire), convex approximations,
obstacles (JSON) and tracks (TUM CSV).

Each loader checks what it reads and raises a NearLimitsError / ParameterError naming the file and
the field, so the command line and the API report a bad file in one line.
"""

from __future__ import annotations

import math
import os
from pathlib import Path
from typing import TYPE_CHECKING

from nearlimits.core import ParameterError, TireParams, VehicleParams, preset
from nearlimits.core.approximation import ConvexApproximation

if TYPE_CHECKING:  # imported where used: core.track and core.planners load scipy and CasADi (docs/architecture.md)
    from nearlimits.core.planners import Obstacle
    from nearlimits.core.track import Track

from .commonroad import read_commonroad
from .files import data_path, read_json, read_text, write_json
from .tir import read_tir

DEFAULT_TRACK = "Spielberg"
"""Circuit used when no track is named (shipped in nearlimits/data/tracks, LGPL-3.0, TUM FTM)."""


COMMONROAD_SUFFIXES = (".yaml", ".yml")
"""File endings read as CommonRoad parameter sets by :func:`load_vehicle`."""


def load_tire(path: str | os.PathLike) -> TireParams:
    """The tire of a Pacejka property file (``.tir``, see :mod:`nearlimits.storage.tir`)."""
    return read_tir(path).tire


def with_tire(vehicle: VehicleParams, tire: TireParams, label: str) -> VehicleParams:
    """``vehicle`` on ``tire`` at all four corners, named "<vehicle> + <label>" (64 characters at most)
    so results say which tire they were computed with. The wheel radius stays the car's."""
    return vehicle.replace(tire=tire, name=f"{vehicle.name} + {label}"[:64])


def vehicle_from_json(data, folder: Path | None) -> VehicleParams:
    """A vehicle from our JSON object (``VehicleParams.to_dict`` layout, missing fields: the berline's).

    ``"tire_file": "x.tir"`` names a property file, relative to ``folder`` (the JSON's own), whose
    tire the car gets; it excludes ``"tire"``. ``folder`` None (an upload) refuses ``tire_file``:
    a request names no paths. Errors name the field.
    """
    if not isinstance(data, dict):
        raise ParameterError("vehicle", f"must be a JSON object, got {type(data).__name__}")
    values = dict(data)
    tire_file = values.pop("tire_file", None)
    if tire_file is not None:
        if "tire" in values:
            raise ParameterError("tire_file", 'give "tire" or "tire_file", not both')
        if folder is None:
            raise ParameterError("tire_file", "names a file, which an upload cannot: upload the .tir, name its id")
        if not isinstance(tire_file, str) or not tire_file.strip():
            raise ParameterError("tire_file", f"must be a .tir file name, got {tire_file!r}")
        values["tire"] = load_tire(folder / tire_file)
    return VehicleParams.from_dict(values)


def load_vehicle(spec: str | os.PathLike | None, tire: str | os.PathLike | None = None) -> VehicleParams:
    """A vehicle from a preset name ('berline', 'bmw_320i'), our JSON file (which may name a
    ``tire_file``), a CommonRoad parameter set (``.yaml``/``.yml``, :mod:`nearlimits.storage.commonroad`)
    or None (the berline); ``tire``: a ``.tir`` file whose tire replaces the car's (:func:`with_tire`)."""
    if spec is None:
        vehicle = preset("berline")
    else:
        spec_str = str(spec)
        p = Path(spec_str)
        if p.suffix.lower() in COMMONROAD_SUFFIXES:
            vehicle = read_commonroad(p)[0]
        elif spec_str.endswith(".json") or p.exists():
            try:
                vehicle = vehicle_from_json(read_json(p, "vehicle"), p.parent)
            except ParameterError as exc:
                raise ParameterError(f"{spec_str}: {exc.field}", exc.reason) from None
        else:
            vehicle = preset(spec_str)
    if tire is None:
        return vehicle
    return with_tire(vehicle, load_tire(tire), Path(tire).stem)


def save_vehicle(vehicle: VehicleParams, path: str | os.PathLike) -> Path:
    """Write a vehicle as JSON that :func:`load_vehicle` reads back to an equal vehicle."""
    return write_json(path, vehicle.to_dict())


def load_approximation(path: str | os.PathLike) -> ConvexApproximation:
    """A convex approximation from a JSON file written by ``nearlimits fit`` (or by hand)."""
    data = read_json(path, "approximation")
    if isinstance(data, dict) and "approximation" in data:
        data = data["approximation"]
    try:
        return ConvexApproximation.from_dict(data)
    except ParameterError as exc:
        raise ParameterError(f"{path}: {exc.field}", exc.reason) from None


def read_track_file(path: str | os.PathLike, name: str | None = None) -> Track:
    """A circuit from a TUM racetrack-database CSV file (x_m, y_m, w_tr_right_m, w_tr_left_m)."""
    from nearlimits.core.track import parse_tum_csv

    p = Path(path)
    return parse_tum_csv(read_text(p, "track"), name=name or p.stem)


_OBSTACLE_BOUNDS = (("s_m", -1e6, 1e6), ("n_m", -100.0, 100.0), ("radius_m", 0.0, 20.0))


def _obstacle(item, where: str) -> Obstacle:
    from nearlimits.core.planners import Obstacle

    required = {"s_m", "n_m", "radius_m"}
    if not isinstance(item, dict) or set(item) - required - {"name"} or not required <= set(item):
        raise ParameterError(where, 'must be an object {"s_m", "n_m", "radius_m"} (m) with an optional "name"')
    vals = {}
    for key, lo, hi in _OBSTACLE_BOUNDS:
        v = item.get(key)
        bad = isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v)
        if bad or not lo <= v <= hi or (key == "radius_m" and v == 0.0):
            bounds = "(0, 20]" if key == "radius_m" else f"[{lo:g}, {hi:g}]"
            raise ParameterError(f"{where}.{key}", f"must be a number in {bounds} m, got {v!r}")
        vals[key] = float(v)
    return Obstacle(**vals)


def load_obstacles(path: str | os.PathLike) -> tuple[Obstacle, ...]:
    """Static obstacles from JSON: {"obstacles": [{"s_m", "n_m", "radius_m", "name"?}, ...]} or the bare list.

    s_m: arc length of the centre along the centreline (m), n_m: lateral offset (m, left
    positive), radius_m in (0, 20] m; "name" is an optional label. Unknown keys are errors.
    """
    data = read_json(path, "obstacles")
    if isinstance(data, dict) and "obstacles" in data:
        data = data["obstacles"]
    if not isinstance(data, list):
        raise ParameterError(f"{path}: obstacles", 'must be a JSON list of {"s_m", "n_m", "radius_m"} objects')
    return tuple(_obstacle(item, f"{path}: obstacles[{i}]") for i, item in enumerate(data))


def default_obstacles(track: Track, count: int = 3) -> tuple[Obstacle, ...]:
    """Obstacles for ``compare``: the shipped file for this track if there is one, otherwise ``count``
    discs of radius 1 m on the centreline, spread over the lap (starting 300 m in)."""
    p = data_path("obstacles", f"{track.name.lower()}-obstacles.json")
    if p.exists():
        return load_obstacles(p)
    from nearlimits.core.planners import Obstacle

    length = track.length_m
    return tuple(Obstacle(300.0 + i * (length - 300.0) / count, 0.0, 1.0) for i in range(count))
