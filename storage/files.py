"""Files: paths of shipped data, readers that name the file in their errors, the one atomic writer.

Every write goes through :func:`write_bytes` (a temporary file in the target folder, renamed into
place), so a reader never sees half a file and a crash leaves the old file intact.
"""

from __future__ import annotations

import io
import json
import math
import os
import tempfile
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from nearlimits.core import NearLimitsError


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


def write_bytes(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` atomically (a temporary file renamed into place), creating parent folders."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Write UTF-8 text atomically (see :func:`write_bytes`)."""
    return write_bytes(path, text.encode("utf-8"))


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
    """Write JSON atomically; a NaN or infinity anywhere in ``data`` is refused (ValueError)."""
    return write_text(path, json.dumps(_finite(data), indent=1, allow_nan=False) + "\n")


def write_npz(path: str | os.PathLike, **arrays: Any) -> Path:
    """Write a compressed NumPy archive atomically."""
    buf = io.BytesIO()
    np.savez_compressed(buf, **arrays)
    return write_bytes(path, buf.getvalue())
