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


def read_json(path: str | os.PathLike, what: str) -> Any:
    """Parse a JSON file, or raise NearLimitsError naming the file and the problem."""
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise NearLimitsError(f"{what} file {str(p)!r} does not exist") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise NearLimitsError(f"{what} file {str(p)!r} cannot be read: {exc}") from None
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
