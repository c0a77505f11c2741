"""Writers of the exported convex approximation: CasADi serialized function, C source and header,
constraint JSON (with its shipped JSON Schema), TUM g-g-v and ax_max_machines CSV files.

The numbers come from ``core.approximation_export`` and ``core.fitting``; this module only writes
them, atomically, and turns a bad output path into a NearLimitsError.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

from nearlimits.core import NearLimitsError, ParameterError
from nearlimits.core.approximation import ConvexApproximation
from nearlimits.core.approximation_export import c_sources, constraint_function, constraint_json
from nearlimits.core.fitting import ax_max_machines_csv, ggv_csv

from .files import data_path, read_json, write_json, write_text

FORMATS = ("casadi", "c", "json", "ggv", "ax-max")
"""Export formats, as the command line names them."""

SCHEMA_FILE = ("schemas", "convex-approximation-1.schema.json")
"""The JSON Schema of the constraint JSON, under nearlimits/data."""


def constraint_schema() -> dict:
    """The shipped JSON Schema (draft 2020-12) of :func:`write_constraint_json`'s files."""
    return read_json(data_path(*SCHEMA_FILE), "schema")


def write_casadi(approx: ConvexApproximation, path: str | os.PathLike, name: str = "nearlimits_h") -> Path:
    """``Function.save`` of the constraint function; ``casadi.Function.load(path)`` reads it back."""
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    os.close(fd)
    try:
        constraint_function(approx, name).save(tmp)
        os.replace(tmp, p)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return p


def write_c(approx: ConvexApproximation, path: str | os.PathLike) -> tuple[Path, Path]:
    """Generated C at ``path`` (``NAME.c``) and its header ``NAME.h`` beside it; the function is
    named after the file (``NAME_eval``), so NAME must be a C identifier."""
    p = Path(path)
    if p.suffix != ".c":
        raise ParameterError("out", f"the C export is a .c file (its .h goes beside it), got {str(p)!r}")
    source, header = c_sources(approx, p.stem)
    return write_text(p, source), write_text(p.with_suffix(".h"), header)


def write_constraint_json(approx: ConvexApproximation, path: str | os.PathLike) -> Path:
    """The halfspace/ellipse data as JSON (``core.approximation_export.constraint_json``)."""
    return write_json(path, constraint_json(approx))


def write_ggv(approx: ConvexApproximation, path: str | os.PathLike) -> Path:
    """TUM ``ggv.csv`` (``# v_mps, ax_max_mps2, ay_max_mps2``)."""
    return write_text(path, ggv_csv(approx))


def write_ax_max_machines(approx: ConvexApproximation, path: str | os.PathLike, vehicle=None) -> Path:
    """TUM ``ax_max_machines.csv`` (``# v_mps, ax_max_machines_mps2``): a_X^max(v), or with a
    ``vehicle`` its machine limit without air drag (``core.fitting.ax_max_machines_csv``)."""
    return write_text(path, ax_max_machines_csv(approx, vehicle=vehicle))


def export(approx: ConvexApproximation, fmt: str, out: str | os.PathLike, vehicle=None) -> list[Path]:
    """Write ``approx`` in format ``fmt`` (one of :data:`FORMATS`) to ``out``; the paths written.
    ``vehicle`` (a VehicleParams) is used by ``ax-max`` only, and refused with any other format."""
    writers = {"casadi": write_casadi, "json": write_constraint_json, "ggv": write_ggv, "ax-max": write_ax_max_machines}
    if vehicle is not None and fmt != "ax-max":
        raise ParameterError("vehicle", f"is used by the ax-max format only, got it with {fmt!r}")
    try:
        if fmt == "ax-max":
            return [write_ax_max_machines(approx, out, vehicle)]
        if fmt == "c":
            return list(write_c(approx, out))
        if fmt not in writers:
            raise ParameterError("format", f"must be one of {', '.join(FORMATS)}, got {fmt!r}")
        return [writers[fmt](approx, out)]
    except (OSError, RuntimeError) as exc:  # casadi reports a failed save as RuntimeError
        raise NearLimitsError(f"cannot write {str(out)!r}: {exc}") from None


__all__ = [
    "FORMATS",
    "SCHEMA_FILE",
    "constraint_schema",
    "write_casadi",
    "write_c",
    "write_constraint_json",
    "write_ggv",
    "write_ax_max_machines",
    "export",
]
