"""Pacejka tyre property files (``.tir``, Magic Formula 5.2 and 6.1/6.2): read into ``TireParams``, write back.

What is read, per section (every other section and key is tolerated and listed in ``TirFile.unused``):

- ``[UNITS]`` LENGTH, FORCE, ANGLE, MASS, TIME: the units of the file's dimensional entries, converted
  to SI here. The Magic Formula coefficients themselves are dimensionless and SI-based (slip angle
  shifts such as PHY1 are radians) whatever ``[UNITS]`` says, as in MF-Tyre and MFeval.
- ``[MODEL]`` FITTYP (6 or 21: MF 5.2; 61 or 62: MF 6.1/6.2) and TYRESIDE (LEFT or RIGHT).
- ``[DIMENSION]`` UNLOADED_RADIUS (required), WIDTH; ``[VERTICAL]`` FNOMIN (required).
- ``[SCALING_COEFFICIENTS]`` LFZO, LCX, LMUX, ... (absent: 1, the MF convention).
- ``[LONGITUDINAL_COEFFICIENTS]``, ``[LATERAL_COEFFICIENTS]``, ``[ROLLING_COEFFICIENTS]`` (QSY1): every
  coefficient the zero-camber force model of ``core.tire`` uses is required; camber-only ones
  (PDY3, PEY4, PEY5, PKY3, PKY5-7, PVY3, PVY4, RBX3, RBY4, RVY3) are 0 when absent. MF 5.2 has no
  PKY4: its cornering stiffness is sin(2 atan(...)), i.e. PKY4 = 2.
- ``[VERTICAL_FORCE_RANGE]`` FZMIN/FZMAX, ``[LONG_SLIP_RANGE]`` KPUMIN/KPUMAX, ``[SLIP_ANGLE_RANGE]``
  ALPMIN/ALPMAX, ``[INCLINATION_ANGLE_RANGE]`` CAMMIN/CAMMAX: the fit's validity ranges, in SI.

Not modelled (listed in ``unused``): aligning and overturning moments, camber, turn slip, inflation
pressure (forces are those at NOMPRES), LMUV speed-dependent friction, the structural and vertical
tyre model. MF 5.2 and 6.1 differ in the forces only in the friction degression of the vertical
shifts (6.1's lambda_mu', used here), which is identical at lambda_mu mu = 1.

TYRESIDE: the 9-DoF car mounts one tire mirrored on the right (``VehicleParams.mirror_right_tires``:
F_y,right(alpha) = -F_y,left(-alpha)). A RIGHT file is therefore stored mirrored into the left
convention: the coefficients odd in the slip angle (PHY1, PHY2, PVY1, PVY2, PEY3, RBY3, RHX1, RVY1,
RVY2) change sign, so the car's right wheels get exactly the file's tire.
"""

from __future__ import annotations

import dataclasses
import math
import os
import re
from collections.abc import Mapping
from pathlib import Path

from nearlimits.core import NearLimitsError, ParameterError, TireParams

from .files import write_text

MAX_TIR_BYTES = 1_000_000
"""Largest property file read, bytes (real ones are 10-60 kB)."""

# Unit names (lower case) -> factor to SI.
UNITS_TO_SI = {
    "LENGTH": {
        "meter": 1.0,
        "metre": 1.0,
        "m": 1.0,
        "mm": 1e-3,
        "millimeter": 1e-3,
        "millimetre": 1e-3,
        "cm": 1e-2,
        "centimeter": 1e-2,
        "km": 1e3,
        "kilometer": 1e3,
        "inch": 0.0254,
        "in": 0.0254,
        "foot": 0.3048,
        "ft": 0.3048,
    },
    "FORCE": {
        "newton": 1.0,
        "n": 1.0,
        "kn": 1e3,
        "kilonewton": 1e3,
        "lbf": 4.4482216152605,
        "pound_force": 4.4482216152605,
        "kgf": 9.80665,
        "kilogram_force": 9.80665,
    },
    "ANGLE": {
        "radians": 1.0,
        "radian": 1.0,
        "rad": 1.0,
        "degrees": math.pi / 180.0,
        "degree": math.pi / 180.0,
        "deg": math.pi / 180.0,
    },
    "MASS": {
        "kg": 1.0,
        "kilogram": 1.0,
        "gram": 1e-3,
        "g": 1e-3,
        "tonne": 1e3,
        "pound_mass": 0.45359237,
        "lbm": 0.45359237,
        "slug": 14.5939029,
    },
    "TIME": {"second": 1.0, "sec": 1.0, "s": 1.0, "millisecond": 1e-3, "ms": 1e-3, "minute": 60.0, "hour": 3600.0},
}

FITTYPES = {6: "5.2", 21: "5.2", 61: "6.1", 62: "6.2"}
"""FITTYP values read, and the Magic Formula version each one means."""

_LONG = "LONGITUDINAL_COEFFICIENTS"
_LAT = "LATERAL_COEFFICIENTS"
_SCALING = "SCALING_COEFFICIENTS"
_ROLLING = "ROLLING_COEFFICIENTS"
CAMBER_ONLY = ("pDy3", "pEy4", "pEy5", "pKy3", "pKy5", "pKy6", "pKy7", "pVy3", "pVy4", "rBx3", "rBy4", "rVy3")
"""TireParams fields with no force term at zero camber: stored, reported as unused, 0 when absent."""
MIRRORED = ("pHy1", "pHy2", "pVy1", "pVy2", "pEy3", "rBy3", "rHx1", "rVy1", "rVy2")
"""Coefficients odd in the slip angle: their sign flips between a RIGHT file and the left convention."""
_RANGES = {  # result name -> (section, low key, high key, unit kind)
    "fz_range_n": ("VERTICAL_FORCE_RANGE", "FZMIN", "FZMAX", "FORCE"),
    "kappa_range": ("LONG_SLIP_RANGE", "KPUMIN", "KPUMAX", None),
    "alpha_range_rad": ("SLIP_ANGLE_RANGE", "ALPMIN", "ALPMAX", "ANGLE"),
    "camber_range_rad": ("INCLINATION_ANGLE_RANGE", "CAMMIN", "CAMMAX", "ANGLE"),
}


def _placement() -> dict[str, tuple[str, str]]:
    """TireParams field -> (section, .tir key)."""
    out = {
        "fz_nominal_n": ("VERTICAL", "FNOMIN"),
        "unloaded_radius_m": ("DIMENSION", "UNLOADED_RADIUS"),
        "qsy1": (_ROLLING, "QSY1"),
    }
    for f in dataclasses.fields(TireParams):
        if f.name in out:
            continue
        if f.name.startswith("l"):
            out[f.name] = (_SCALING, f.name.upper())
        else:
            out[f.name] = (_LONG if f.name[2] == "x" else _LAT, f.name.upper())
    return out


PLACEMENT = _placement()
"""Where each TireParams field lives in a .tir file: field -> (section, key)."""


@dataclasses.dataclass(frozen=True)
class TirFile:
    """A parsed property file: the tire in the model's (left) convention and what else the file said."""

    tire: TireParams
    """Coefficients, SI; a RIGHT file already mirrored into the left convention."""
    fittyp: int
    """FITTYP as in the file (see :data:`FITTYPES`)."""
    tyreside: str
    """'LEFT' or 'RIGHT', as in the file."""
    width_m: float | None
    """DIMENSION.WIDTH, m (None when absent)."""
    ranges: Mapping[str, tuple[float, float]]
    """Validity ranges given by the file, SI: fz_range_n (N), kappa_range (-), alpha_range_rad,
    camber_range_rad (rad); a range the file leaves empty is absent."""
    unused: tuple[str, ...]
    """'SECTION.KEY' of every entry with a value that the force model does not use."""
    notes: tuple[str, ...]
    """Plain-language remarks on what was assumed (default scalings, TYRESIDE missing, pressure...)."""
    header: Mapping[str, str]
    """The [MDI_HEADER] entries, as text."""


def _value(raw: str):
    """Text of one value: a quoted string (str), an empty value (None) or the rest (str, comment cut)."""
    raw = raw.strip()
    if raw[:1] in ("'", '"'):
        end = raw.find(raw[0], 1)
        return raw[1:end] if end > 0 else raw[1:]
    raw = re.split(r"[$!]", raw, maxsplit=1)[0].strip()
    return raw or None


def parse_sections(text: str, source: str = "tir") -> dict[str, dict[str, str]]:
    """The KEY = VALUE entries of every [SECTION], upper-case names, empty values left out.

    '$' and '!' start comments (whole lines or after a value); lines without '=' (the [SHAPE] table,
    free text) are skipped. A key twice in one section is an error naming it.
    """
    sections: dict[str, dict[str, str]] = {}
    current = "_PREAMBLE"
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped[0] in "$!":
            continue
        if stripped.startswith("["):
            end = stripped.find("]")
            if end < 0:
                raise NearLimitsError(f"{source}: line {number}: unterminated section header {stripped[:40]!r}")
            current = stripped[1:end].strip().upper()
            sections.setdefault(current, {})
            continue
        if "=" not in stripped:
            continue
        key, raw = stripped.split("=", 1)
        key = key.strip().upper()
        value = _value(raw)
        if value is None or not key:
            continue
        entries = sections.setdefault(current, {})
        if key in entries:
            raise ParameterError(f"{current}.{key}", f"{source}: given twice (line {number})")
        entries[key] = value
    return sections


def _number(sections, section: str, key: str):
    """A numeric entry as float, None when absent; text that is not a finite number is an error."""
    text = sections.get(section, {}).get(key)
    if text is None:
        return None
    try:
        value = float(text.replace("D", "E").replace("d", "e"))
    except ValueError:
        raise ParameterError(f"{section}.{key}", f"must be a number, got {text!r}") from None
    if not math.isfinite(value):
        raise ParameterError(f"{section}.{key}", f"must be a finite number, got {text!r}")
    return value


def _unit_factors(sections) -> dict[str, float]:
    factors = {}
    for kind, table in UNITS_TO_SI.items():
        name = sections.get("UNITS", {}).get(kind)
        if name is None:
            factors[kind] = 1.0
            continue
        try:
            factors[kind] = table[name.strip().lower()]
        except KeyError:
            raise ParameterError(f"UNITS.{kind}", f"unknown unit {name!r} (known: {', '.join(table)})") from None
    return factors


def _fittyp(sections) -> int:
    value = _number(sections, "MODEL", "FITTYP")
    if value is None:
        raise ParameterError(
            "MODEL.FITTYP", "missing: the Magic Formula version is needed (6 or 21: MF 5.2, 61/62: MF 6.x)"
        )
    if value not in FITTYPES:
        raise ParameterError("MODEL.FITTYP", f"must be one of {sorted(FITTYPES)} (MF 5.2, 6.1, 6.2), got {value:g}")
    return int(value)


def _tyreside(sections, notes: list[str]) -> str:
    side = sections.get("MODEL", {}).get("TYRESIDE")
    if side is None:
        notes.append("MODEL.TYRESIDE absent: LEFT assumed")
        return "LEFT"
    side = side.strip().upper()
    side = {"L": "LEFT", "R": "RIGHT"}.get(side, side)
    if side not in ("LEFT", "RIGHT"):
        raise ParameterError("MODEL.TYRESIDE", f"must be LEFT or RIGHT, got {side!r}")
    return side


def _coefficients(sections, fittyp: int, factors: dict[str, float], notes: list[str]) -> tuple[dict, set]:
    """TireParams values (file convention, SI) and the (section, key) pairs read."""
    values: dict[str, float] = {}
    used: set[tuple[str, str]] = set()
    defaulted_scalings = []
    for field, (section, key) in PLACEMENT.items():
        if field == "pKy4" and FITTYPES[fittyp] == "5.2":
            values[field] = 2.0  # MF 5.2: K_ya = pKy1 F_z0 sin(2 atan(F_z / (pKy2 F_z0)))
            continue
        value = _number(sections, section, key)
        if value is None:
            if section == _SCALING:
                defaulted_scalings.append(key)
                value = 1.0
            elif field in CAMBER_ONLY:
                value = 0.0
            else:
                raise ParameterError(f"{section}.{key}", "missing: the force model needs it (see docs/vehicles.md)")
        else:
            used.add((section, key))
        if field == "fz_nominal_n":
            value *= factors["FORCE"]
        elif field == "unloaded_radius_m":
            value *= factors["LENGTH"]
        values[field] = value
    if defaulted_scalings:
        notes.append(f"scaling factors absent, taken as 1: {', '.join(defaulted_scalings)}")
    return values, used


def _ranges(sections, factors) -> tuple[dict, set]:
    ranges, used = {}, set()
    for name, (section, lo_key, hi_key, kind) in _RANGES.items():
        lo, hi = _number(sections, section, lo_key), _number(sections, section, hi_key)
        if lo is None or hi is None:
            continue
        scale = factors[kind] if kind else 1.0
        lo, hi = lo * scale, hi * scale
        if not lo < hi:
            raise ParameterError(f"{section}.{lo_key}", f"must be below {hi_key} ({lo:g} >= {hi:g})")
        ranges[name] = (lo, hi)
        used |= {(section, lo_key), (section, hi_key)}
    return ranges, used


def mirror_tire(tire: TireParams) -> TireParams:
    """The same tire mounted on the other side: F_y(kappa, alpha) -> -F_y(kappa, -alpha), F_x(kappa, -alpha)."""
    return dataclasses.replace(tire, **{name: -getattr(tire, name) for name in MIRRORED})


def parse_tir(text: str, source: str = "tir") -> TirFile:
    """A property file's text as a :class:`TirFile`; errors name the SECTION.KEY at fault.

    ``source`` names the file in messages. Physical checks are those of ``TireParams``: a tire
    with no peak or a cornering stiffness of the wrong sign is refused, naming the field.
    """
    sections = parse_sections(text, source)
    notes: list[str] = []
    factors = _unit_factors(sections)
    fittyp = _fittyp(sections)
    side = _tyreside(sections, notes)
    values, used = _coefficients(sections, fittyp, factors, notes)
    ranges, used_ranges = _ranges(sections, factors)
    used |= used_ranges | {("MODEL", "FITTYP"), ("MODEL", "TYRESIDE"), ("DIMENSION", "WIDTH")}
    used |= {("UNITS", kind) for kind in UNITS_TO_SI}
    try:
        tire = TireParams(**values)
    except ParameterError as exc:
        section, key = PLACEMENT.get(exc.field.removeprefix("tire."), (None, None))
        name = f"{section}.{key}" if section else exc.field
        raise ParameterError(name, f"{source}: {exc.reason}") from None
    if side == "RIGHT":
        tire = mirror_tire(tire)
        notes.append("TYRESIDE RIGHT: mirrored into the left convention (" + ", ".join(MIRRORED) + " negated)")
    width = _number(sections, "DIMENSION", "WIDTH")
    used -= {PLACEMENT[name] for name in CAMBER_ONLY}  # stored, but no force term at zero camber
    unused = tuple(
        f"{s}.{k}"
        for s, entries in sections.items()
        if s not in ("MDI_HEADER", "_PREAMBLE")
        for k in entries
        if (s, k) not in used
    )
    pressure = [_number(sections, "OPERATING_CONDITIONS", key) for key in ("INFLPRES", "NOMPRES")]
    if None not in pressure and pressure[0] != pressure[1]:
        notes.append("INFLPRES differs from NOMPRES: the forces are those at the nominal pressure")
    if _number(sections, _SCALING, "LMUV") not in (None, 0.0):
        notes.append("LMUV (speed-dependent friction) is not modelled")
    width_m = None if width is None else width * factors["LENGTH"]
    return TirFile(
        tire=tire,
        fittyp=fittyp,
        tyreside=side,
        width_m=width_m,
        ranges=ranges,
        unused=unused,
        notes=tuple(notes),
        header=dict(sections.get("MDI_HEADER", {})),
    )


def read_tir(path: str | os.PathLike) -> TirFile:
    """Read and parse a .tir file; a missing, unreadable, oversized or malformed file is a NearLimitsError."""
    p = Path(path)
    try:
        if p.stat().st_size > MAX_TIR_BYTES:
            raise NearLimitsError(f"tire file {str(p)!r} is larger than {MAX_TIR_BYTES} bytes")
        text = p.read_bytes().decode("utf-8", errors="replace")
    except FileNotFoundError:
        raise NearLimitsError(f"tire file {str(p)!r} does not exist") from None
    except OSError as exc:
        raise NearLimitsError(f"tire file {str(p)!r} cannot be read: {exc}") from None
    return parse_tir(text, source=p.name)


def _line(key: str, value) -> str:
    if isinstance(value, str):
        text = f"'{value}'"
    else:
        text = str(value) if isinstance(value, int) else repr(float(value))
    return f"{key:<28} = {text}"


def tir_text(
    tire: TireParams,
    comment: str = "",
    width_m: float | None = None,
    ranges: Mapping[str, tuple[float, float]] | None = None,
) -> str:
    """``tire`` as an MF 6.1 property file (SI units, TYRESIDE LEFT) that :func:`parse_tir` reads back equal.

    Numbers are written with Python's shortest exact repr, so the round trip is bit-exact.
    ``comment`` lines go in '$' comments at the top; ``ranges`` as in :attr:`TirFile.ranges`.
    """
    lines = [f"$ {c}".rstrip() for c in comment.splitlines()]
    lines += [
        "[MDI_HEADER]",
        _line("FILE_TYPE", "tir"),
        _line("FILE_VERSION", 3),
        _line("FILE_FORMAT", "ASCII"),
        "[UNITS]",
        _line("LENGTH", "meter"),
        _line("FORCE", "newton"),
        _line("ANGLE", "radians"),
        _line("MASS", "kg"),
        _line("TIME", "second"),
        "[MODEL]",
        _line("FITTYP", 61),
        _line("TYRESIDE", "LEFT"),
        "[DIMENSION]",
        _line("UNLOADED_RADIUS", tire.unloaded_radius_m),
    ]
    if width_m is not None:
        lines.append(_line("WIDTH", width_m))
    lines += ["[VERTICAL]", _line("FNOMIN", tire.fz_nominal_n)]
    for name, (lo, hi) in (ranges or {}).items():
        section, lo_key, hi_key, _ = _RANGES[name]
        lines += [f"[{section}]", _line(lo_key, lo), _line(hi_key, hi)]
    for section in (_SCALING, _LONG, _LAT, _ROLLING):
        lines.append(f"[{section}]")
        lines += [_line(key, getattr(tire, field)) for field, (s, key) in PLACEMENT.items() if s == section]
    return "\n".join(lines) + "\n"


def write_tir(
    path: str | os.PathLike,
    tire: TireParams,
    comment: str = "",
    width_m: float | None = None,
    ranges: Mapping[str, tuple[float, float]] | None = None,
) -> Path:
    """Write :func:`tir_text` atomically (``storage.files.write_text``)."""
    return write_text(path, tir_text(tire, comment, width_m, ranges))


__all__ = [
    "CAMBER_ONLY",
    "FITTYPES",
    "MAX_TIR_BYTES",
    "MIRRORED",
    "PLACEMENT",
    "UNITS_TO_SI",
    "TirFile",
    "mirror_tire",
    "parse_sections",
    "parse_tir",
    "read_tir",
    "tir_text",
    "write_tir",
]
