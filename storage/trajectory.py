"""Race trajectories on disk: TUM's ``traj_race_cl.csv`` and the racetrack database's race lines.

``traj_race_cl.csv`` (TUMFTM global_racetrajectory_optimization, ``export_traj_race.py``): two
``#`` comment lines, then the header ``# s_m; x_m; y_m; psi_rad; kappa_radpm; vx_mps; ax_mps2``
and one semicolon-separated row per point; the loop is closed ("cl"): the last row repeats the
first point at s = the lap length. a_x is held constant from a row to the next.

Heading convention: TUM writes psi with 0 = north (+y), counter-clockwise positive, in [-pi, pi];
nearlimits uses ENU (0 = east, +x, counter-clockwise). This module is the ONE place that
converts: psi_tum = wrap(psi_enu - pi/2) on writing, psi_enu = wrap(psi_tum + pi/2) on reading.
Some public files with the same header hold atan2(dy, dx) (ENU) instead; ``heading="infer"``
compares psi with the direction of the path and says which it found (``heading_convention``).

``racelines/*.csv`` of TUMFTM/racetrack-database: ``# x_m,y_m`` rows, comma separated, closed
loop without a repeated point.

Every reader error is a NearLimitsError naming the file, the line and the column.
"""

from __future__ import annotations

import dataclasses
import math
import os
from pathlib import Path

import numpy as np

from nearlimits.core import NearLimitsError

from .files import read_text, write_bytes

TUM_COLUMNS = ("s_m", "x_m", "y_m", "psi_rad", "kappa_radpm", "vx_mps", "ax_mps2")
TUM_HEADER = "# " + "; ".join(TUM_COLUMNS)
XY_COLUMNS = ("x_m", "y_m")
HEADINGS = ("tum", "enu", "infer")


def _wrap(angle):
    """Angle(s) wrapped to [-pi, pi), rad."""
    return (np.asarray(angle, dtype=float) + math.pi) % (2.0 * math.pi) - math.pi


@dataclasses.dataclass(frozen=True, eq=False)
class RaceTrajectory:
    """A closed race trajectory read from or written to a TUM CSV (arrays without the closing row)."""

    s_m: np.ndarray
    """Arc length along the line, m."""
    x_m: np.ndarray
    """East position, m."""
    y_m: np.ndarray
    """North position, m."""
    psi_rad: np.ndarray
    """Heading, rad, ENU (0 = +x east, counter-clockwise), whatever the file's convention."""
    kappa_1pm: np.ndarray
    """Curvature, 1/m (positive = turning left)."""
    vx_mps: np.ndarray
    """Speed, m/s."""
    ax_mps2: np.ndarray
    """Longitudinal acceleration, m/s^2 (held to the next point)."""
    length_m: float
    """Lap length (the closing row's s), m."""
    heading_convention: str = "tum"
    """The convention the file's psi was read in: 'tum' (0 = north) or 'enu' (0 = east)."""


def from_race_line(line) -> RaceTrajectory:
    """The trajectory of a ``core.raceline.RaceLine`` (its line, heading, curvature and QSS profile)."""
    return RaceTrajectory(s_m=line.s_m, x_m=line.x_m, y_m=line.y_m, psi_rad=line.psi_rad, kappa_1pm=line.kappa_1pm,
                          vx_mps=line.v_mps, ax_mps2=line.ax_mps2, length_m=float(line.length_m))


def format_race_trajectory(traj: RaceTrajectory, comments: tuple[str, str] = ("nearlimits race trajectory", "")) -> str:
    """TUM ``traj_race_cl.csv`` text of ``traj`` (psi written with 0 = north, see the module doc).
    Numbers are written with repr(), so reading the text back gives the same floats."""
    c1, c2 = (c.replace("\n", " ") for c in comments)
    c2 = c2 or "psi_rad: 0 = north (+y), counter-clockwise positive (TUM convention)"
    cols = [np.append(traj.s_m, traj.length_m)]
    cols += [np.append(a, a[0]) for a in (traj.x_m, traj.y_m)]
    cols.append(np.append(_wrap(np.asarray(traj.psi_rad) - 0.5 * math.pi), _wrap(traj.psi_rad[0] - 0.5 * math.pi)))
    cols += [np.append(a, a[0]) for a in (traj.kappa_1pm, traj.vx_mps, traj.ax_mps2)]
    rows = ["; ".join(repr(float(v)) for v in row) for row in zip(*cols, strict=True)]
    return "\n".join([f"# {c1}", f"# {c2}", TUM_HEADER, *rows]) + "\n"


def write_race_trajectory(path: str | os.PathLike, traj: RaceTrajectory,
                          comments: tuple[str, str] | None = None) -> Path:
    """Write ``traj`` atomically as TUM ``traj_race_cl.csv`` (see :func:`format_race_trajectory`)."""
    text = format_race_trajectory(traj, comments) if comments else format_race_trajectory(traj)
    return write_bytes(path, text.encode("utf-8"))


def _rows(text: str, name: str, columns: tuple[str, ...], sep: str) -> tuple[np.ndarray, list[int]]:
    """Numeric rows of a comment-prefixed CSV text and their line numbers; errors name the line
    and the column."""
    rows, lines = [], []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        parts = [p.strip() for p in line.split(sep)]
        if len(parts) != len(columns):
            raise NearLimitsError(f"{name}: line {lineno}: expected {len(columns)} columns separated by {sep!r} "
                                  f"({sep.join(columns)}), got {len(parts)}")
        row = []
        for col, p in zip(columns, parts, strict=True):
            try:
                v = float(p)
            except ValueError:
                raise NearLimitsError(f"{name}: line {lineno}, column {col}: not a number: {p!r}") from None
            if not math.isfinite(v):
                raise NearLimitsError(f"{name}: line {lineno}, column {col}: must be finite, got {p!r}")
            row.append(v)
        rows.append(row)
        lines.append(lineno)
    if len(rows) < 3:
        raise NearLimitsError(f"{name}: too few points: {len(rows)} rows, need at least 3")
    return np.asarray(rows, dtype=float), lines


def _infer_heading(x, y, psi) -> str:
    """'tum' or 'enu': which convention makes psi agree with the direction of the path."""
    dx, dy = np.roll(x, -1) - np.roll(x, 1), np.roll(y, -1) - np.roll(y, 1)
    path = np.arctan2(dy, dx)
    err = {c: float(np.median(np.abs(_wrap(path - psi - off)))) for c, off in (("tum", 0.5 * math.pi), ("enu", 0.0))}
    best = min(err, key=err.get)
    if err[best] > 0.3:
        raise NearLimitsError(f"column psi_rad: matches neither 0 = north nor 0 = east (median error "
                              f"{err['tum']:.2f} / {err['enu']:.2f} rad against the path's direction)")
    return best


def parse_race_trajectory(text: str, name: str = "trajectory", heading: str = "tum") -> RaceTrajectory:
    """Parse TUM ``traj_race_cl.csv`` text; ``heading`` is the file's psi convention ('tum': 0 =
    north, 'enu': 0 = east, 'infer': from the path). psi is returned in ENU."""
    if heading not in HEADINGS:
        raise NearLimitsError(f"heading: must be one of {', '.join(HEADINGS)}, got {heading!r}")
    a, lines = _rows(text, name, TUM_COLUMNS, ";")
    s = a[:, 0]
    bad = np.flatnonzero(np.diff(s) <= 0.0)
    if len(bad):
        raise NearLimitsError(f"{name}: line {lines[int(bad[0]) + 1]}, column s_m: must increase strictly "
                              f"({s[bad[0]]:g} then {s[bad[0] + 1]:g} m)")
    if math.hypot(a[-1, 1] - a[0, 1], a[-1, 2] - a[0, 2]) < 1e-6:  # the closing row repeats the first point
        length, a = float(a[-1, 0] - a[0, 0]), a[:-1]
    else:
        length = float(a[-1, 0] - a[0, 0] + math.hypot(a[-1, 1] - a[0, 1], a[-1, 2] - a[0, 2]))
    if np.any(a[:, 5] <= 0.0):
        i = int(np.argmax(a[:, 5] <= 0.0))
        raise NearLimitsError(f"{name}: line {lines[i]}, column vx_mps: must be positive, got {a[i, 5]:g}")
    x, y, psi_file = a[:, 1], a[:, 2], a[:, 3]
    try:
        conv = _infer_heading(x, y, psi_file) if heading == "infer" else heading
    except NearLimitsError as exc:
        raise NearLimitsError(f"{name}: {exc}") from None
    psi = _wrap(psi_file + 0.5 * math.pi) if conv == "tum" else np.asarray(psi_file)
    return RaceTrajectory(s_m=a[:, 0] - a[0, 0], x_m=x, y_m=y, psi_rad=psi, kappa_1pm=a[:, 4], vx_mps=a[:, 5],
                          ax_mps2=a[:, 6], length_m=length, heading_convention=conv)


def read_race_trajectory(path: str | os.PathLike, heading: str = "tum") -> RaceTrajectory:
    """Read a TUM ``traj_race_cl.csv`` file (see :func:`parse_race_trajectory`)."""
    return parse_race_trajectory(read_text(path, "trajectory"), str(path), heading)


def parse_raceline_xy(text: str, name: str = "raceline") -> tuple[np.ndarray, np.ndarray]:
    """(x_m, y_m) arrays of a racetrack-database race line (``# x_m,y_m`` rows), m."""
    a, _ = _rows(text, name, XY_COLUMNS, ",")
    return a[:, 0], a[:, 1]


def read_raceline_xy(path: str | os.PathLike) -> tuple[np.ndarray, np.ndarray]:
    """Read a racetrack-database race line file (see :func:`parse_raceline_xy`)."""
    return parse_raceline_xy(read_text(path, "race line"), str(path))
