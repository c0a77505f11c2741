"""File I/O for nearlimits: vehicles, approximations, tracks and results (core never touches files).

Every reader turns a missing, unreadable or malformed file into a NearLimitsError naming the file
and what is wrong, so the CLI and the API can report it in one line.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from importlib import resources
from pathlib import Path
from typing import Any

from nearlimits.core import NearLimitsError, ParameterError, VehicleParams, preset
from nearlimits.core.approximation import ConvexApproximation


def data_path(*parts: str) -> Path:
    """Path of a file shipped inside the package (nearlimits/data/...)."""
    return Path(str(resources.files("nearlimits").joinpath("data", *parts)))


def read_text(path: str | os.PathLike, what: str) -> str:
    """A UTF-8 text file's contents, or a NearLimitsError naming the file and the problem."""
    p = Path(path)
    try:
        return p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise NearLimitsError(f"{what} file {str(p)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise NearLimitsError(f"{what} file {str(p)!r} cannot be read: {exc}") from None


def read_json(path: str | os.PathLike, what: str) -> Any:
    """Parse a JSON file, or raise NearLimitsError naming the file and the problem."""
    p = Path(path)
    text = read_text(p, what)
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise NearLimitsError(f"{what} file {str(p)!r} is not valid JSON: {exc.msg} at line {exc.lineno}") from None


def _finite(obj: Any) -> Any:
    """JSON cannot hold NaN or inf: make sure no result ever writes one."""
    if isinstance(obj, float) and not math.isfinite(obj):
        raise ValueError("refusing to write a non-finite number")
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def write_json(path: str | os.PathLike, data: Any) -> Path:
    """Write JSON atomically (a temp file renamed into place), creating parent folders."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            json.dump(_finite(data), fh, indent=1, allow_nan=False)
            fh.write("\n")
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p


def load_vehicle(spec: str | os.PathLike | None) -> VehicleParams:
    """A vehicle from a preset name ('berline'), a JSON file path, or None (the berline)."""
    if spec is None:
        return preset("berline")
    spec_str = str(spec)
    if not spec_str.endswith(".json") and not Path(spec_str).exists():
        return preset(spec_str)
    data = read_json(spec_str, "vehicle")
    try:
        return VehicleParams.from_dict(data)
    except ParameterError as exc:
        raise ParameterError(f"{spec_str}: {exc.field}", exc.reason) from None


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


DEFAULT_TRACK = "Spielberg"
"""Circuit used when no track file is given (shipped in nearlimits/data/tracks, LGPL-3.0, TUM FTM)."""


def load_track(path: str | os.PathLike | None = None):
    """A circuit from a TUM racetrack-database CSV file, a shipped circuit name ('Monza'), or
    None (the default circuit, Spielberg)."""
    from nearlimits.core.track import parse_tum_csv

    if path is None:
        path = DEFAULT_TRACK
    p = Path(path)
    if not p.exists() and not str(path).endswith(".csv") and data_path("tracks", f"{path}.csv").exists():
        p = data_path("tracks", f"{path}.csv")
    return parse_tum_csv(read_text(p, "track"), name=p.stem)


def load_obstacles(path: str | os.PathLike):
    """Static obstacles from JSON: {"obstacles": [{"s_m", "n_m", "radius_m", "name"?}, ...]} or the bare list.

    s_m: arc length of the centre along the centreline (m), n_m: lateral offset (m, left
    positive), radius_m in (0, 20] m; "name" is an optional label. Unknown keys are errors.
    """
    from nearlimits.core.planners.base import Obstacle

    data = read_json(path, "obstacles")
    if isinstance(data, dict) and "obstacles" in data:
        data = data["obstacles"]
    if not isinstance(data, list):
        raise ParameterError(f"{path}: obstacles", 'must be a JSON list of {"s_m", "n_m", "radius_m"} objects')
    required = {"s_m", "n_m", "radius_m"}
    out = []
    for i, item in enumerate(data):
        if not isinstance(item, dict) or set(item) - required - {"name"} or not required <= set(item):
            raise ParameterError(f"{path}: obstacles[{i}]", 'must be an object {"s_m", "n_m", "radius_m"} (m) with an optional "name"')
        vals = {}
        for key, lo, hi in (("s_m", -1e6, 1e6), ("n_m", -100.0, 100.0), ("radius_m", 0.0, 20.0)):
            v = item.get(key)
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) or not lo <= v <= hi or (key == "radius_m" and v == 0.0):
                bounds = "(0, 20]" if key == "radius_m" else f"[{lo:g}, {hi:g}]"
                raise ParameterError(f"{path}: obstacles[{i}].{key}", f"must be a number in {bounds} m, got {v!r}")
            vals[key] = float(v)
        out.append(Obstacle(**vals))
    return tuple(out)
