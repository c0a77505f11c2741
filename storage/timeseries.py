"""Trajectories to check, from files: TUM race trajectories, race lines, time series and our replays.

Formats (:func:`read_trajectory_file` tells them apart by content, not by name):

(a) TUM's race trajectory CSV (``traj_race_cl.csv``: ``# s_m; x_m; y_m; psi_rad; kappa_radpm;
    vx_mps; ax_mps2``, semicolons, a closed loop), read by :mod:`nearlimits.storage.trajectory`
    (the one TUM reader); its x, y and v_x are used, heading and curvature are recomputed from the
    path by ``core.trajectory_check`` (so both heading conventions read the same).
    The racetrack database's race lines (``# x_m,y_m``, commas, a closed loop) have no speeds:
    ``speeds`` is then "none" and the caller supplies a speed profile (the command line uses the
    QSS profile of the approximation).
(b) A time series, CSV (a header row naming the columns, commas or semicolons) or JSON (an object
    of equal-length arrays, or a list of row objects): ``t_s``, ``x_m``, ``y_m`` and optionally
    ``psi_rad`` and ``vx_mps`` (the speed along the path; derived from the times when absent).
    ``psi_rad`` is checked but not used: the check judges the path's own tangent.
(c) Our own replay logs (the ``replay`` dict of a drive, ``core.replay``: ``t_s``, ``X``, ``Y``,
    ``psi``, ``vx``, ``vy``, ...; also inside a JSON object under ``"replay"``): speed = hypot(vx, vy).

Bad files get ONE NearLimitsError naming the file, the column and the row (or line): not a
number, NaN, unsorted time, a jump of more than 50 m between points, fewer than 10 points, a speed
beyond [0, 120] m/s.
"""

from __future__ import annotations

import dataclasses
import json
import os
from pathlib import Path

import numpy as np

from nearlimits.core import NearLimitsError, ParameterError
from nearlimits.core.trajectory_check import SMOOTHING_M, Trajectory, check_points

from .files import read_text
from .trajectory import TUM_COLUMNS, parse_race_trajectory, parse_raceline_xy

SERIES_COLUMNS = ("t_s", "x_m", "y_m", "psi_rad", "vx_mps")
"""Columns of a time series; t_s, x_m, y_m required."""
KINDS = ("tum", "raceline", "timeseries", "replay")


@dataclasses.dataclass(frozen=True, eq=False)
class TrajectoryFile:
    """The columns read from a trajectory file (numpy arrays, SI), before any smoothing."""

    kind: str
    """'tum', 'raceline', 'timeseries' or 'replay'."""
    x_m: np.ndarray
    y_m: np.ndarray
    v_mps: np.ndarray | None
    """Speed along the path, m/s, or None (derive it from t_s, or supply a profile)."""
    t_s: np.ndarray | None
    """Time, s, or None."""
    closed: bool | None
    """True for formats that are loops (TUM, race lines), None: decide from the points."""
    name: str

    @property
    def speeds(self) -> str:
        """'given', 'from_time' or 'none'."""
        return "given" if self.v_mps is not None else ("from_time" if self.t_s is not None else "none")

    def trajectory(self, v_mps=None, smoothing_m: float = SMOOTHING_M, closed: bool | None = None) -> Trajectory:
        """The :class:`Trajectory` of these points (``v_mps`` overrides the file's speeds)."""
        v = self.v_mps if v_mps is None else v_mps
        try:
            return Trajectory.from_path(
                self.x_m,
                self.y_m,
                v_mps=v,
                t_s=self.t_s,
                closed=self.closed if closed is None else closed,
                smoothing_m=smoothing_m,
            )
        except ParameterError as exc:
            raise ParameterError(f"{self.name}: {exc.field}", exc.reason) from None


def _data_lines(text: str) -> list[int]:
    """Line numbers (from 1) of the non-empty, non-comment lines."""
    return [i for i, raw in enumerate(text.splitlines(), start=1) if raw.strip() and not raw.strip().startswith("#")]


def _checked(name: str, cols: dict, where) -> None:
    try:
        check_points(cols, where)
    except ParameterError as exc:
        raise NearLimitsError(f"{name}: column {exc.field}: {exc.reason}") from None


def _parse_series_csv(text: str, name: str) -> TrajectoryFile:
    lines = text.splitlines()
    numbers = _data_lines(text)
    if not numbers:
        raise NearLimitsError(f"{name}: no data rows")
    head_no = numbers[0]
    header = lines[head_no - 1]
    sep = ";" if ";" in header else ","
    names = [h.strip() for h in header.split(sep)]
    unknown = [h for h in names if h not in SERIES_COLUMNS]
    if unknown or not {"t_s", "x_m", "y_m"} <= set(names):
        raise NearLimitsError(
            f"{name}: line {head_no}: header must name t_s, x_m, y_m and optionally psi_rad, vx_mps "
            f"(separated by {sep!r}), got {header.strip()!r}"
        )
    rows, where_line = [], []
    for no in numbers[1:]:
        parts = [p.strip() for p in lines[no - 1].split(sep)]
        if len(parts) != len(names):
            raise NearLimitsError(
                f"{name}: line {no}: expected {len(names)} columns ({sep.join(names)}), got {len(parts)}"
            )
        row = []
        for col, p in zip(names, parts, strict=True):
            try:
                row.append(float(p))
            except ValueError:
                raise NearLimitsError(f"{name}: line {no}, column {col}: not a number: {p!r}") from None
        rows.append(row)
        where_line.append(no)
    a = np.asarray(rows, dtype=float).reshape(-1, len(names))
    cols = {c: a[:, names.index(c)] for c in names}
    return _series(cols, name, lambda i: f"line {where_line[i]}" if i < len(where_line) else f"row {i}")


def _series(cols: dict, name: str, where) -> TrajectoryFile:
    """A time series from its columns (psi_rad checked and dropped; vx_mps the speed)."""
    checked = {k: cols[k] for k in ("x_m", "y_m", "t_s", "psi_rad", "vx_mps") if k in cols}
    _checked(name, checked, where)
    v = cols.get("vx_mps")
    return TrajectoryFile(
        "timeseries",
        np.asarray(cols["x_m"], float),
        np.asarray(cols["y_m"], float),
        None if v is None else np.asarray(v, float),
        np.asarray(cols["t_s"], float),
        None,
        name,
    )


def _column(data: dict, key: str, name: str) -> np.ndarray:
    values = data[key]
    if not isinstance(values, list):
        raise NearLimitsError(f"{name}: column {key}: must be a list of numbers")
    for i, v in enumerate(values):
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise NearLimitsError(f"{name}: column {key}, index {i}: not a number: {v!r}")
    return np.asarray(values, dtype=float)


def _parse_json(data, name: str) -> TrajectoryFile:
    if isinstance(data, dict) and isinstance(data.get("replay"), dict):
        data = data["replay"]
    if isinstance(data, list):  # a list of row objects
        if not data or not all(isinstance(r, dict) for r in data):
            raise NearLimitsError(f"{name}: a JSON list must hold row objects with t_s, x_m, y_m")
        keys = [k for k in SERIES_COLUMNS if k in data[0]]
        for i, r in enumerate(data):
            missing = [k for k in keys if k not in r]
            if missing:
                raise NearLimitsError(f"{name}: index {i}: row lacks {', '.join(missing)}")
        data = {k: [r[k] for r in data] for k in keys}
    if not isinstance(data, dict):
        raise NearLimitsError(f"{name}: must be a JSON object of columns, a list of rows or a replay")
    where = lambda i: f"index {i}"  # noqa: E731
    if {"t_s", "X", "Y", "vx", "vy"} <= set(data):
        cols = {k: _column(data, k, name) for k in ("t_s", "X", "Y", "vx", "vy")}
        speed = np.hypot(cols["vx"], cols["vy"])
        _checked(name, {"x_m": cols["X"], "y_m": cols["Y"], "t_s": cols["t_s"], "v_mps": speed}, where)
        return TrajectoryFile("replay", cols["X"], cols["Y"], speed, cols["t_s"], None, name)
    if {"t_s", "x_m", "y_m"} <= set(data):
        return _series({k: _column(data, k, name) for k in SERIES_COLUMNS if k in data}, name, where)
    raise NearLimitsError(
        f"{name}: JSON has neither a time series (t_s, x_m, y_m) nor a replay (t_s, X, Y, vx, vy); "
        f"keys: {', '.join(sorted(map(str, data))[:12])}"
    )


def _header_of(text: str) -> str:
    """The last comment line before the first data line (where TUM and the race lines name their columns)."""
    header = ""
    for raw in text.splitlines():
        line = raw.strip()
        if not line:
            continue
        if not line.startswith("#"):
            break
        header = line.lstrip("#").strip()
    return header


def parse_trajectory_text(text: str, name: str = "trajectory") -> TrajectoryFile:
    """Parse a trajectory file's text in any of the formats of the module doc."""
    stripped = text.lstrip()
    if stripped.startswith("{") or stripped.startswith("["):
        try:
            data = json.loads(text)
        except json.JSONDecodeError as exc:
            raise NearLimitsError(f"{name}: not valid JSON: {exc.msg} at line {exc.lineno}") from None
        return _parse_json(data, name)
    header = [h.strip() for h in _header_of(text).replace(";", ",").split(",")]
    lines = _data_lines(text)
    where = lambda i: f"line {lines[i]}" if i < len(lines) else f"row {i}"  # noqa: E731
    if header == list(TUM_COLUMNS):
        rt = parse_race_trajectory(text, name, heading="tum")
        _checked(name, {"x_m": rt.x_m, "y_m": rt.y_m, "vx_mps": rt.vx_mps}, where)
        return TrajectoryFile("tum", np.asarray(rt.x_m), np.asarray(rt.y_m), np.asarray(rt.vx_mps), None, True, name)
    if header == ["x_m", "y_m"]:
        x, y = parse_raceline_xy(text, name)
        _checked(name, {"x_m": x, "y_m": y}, where)
        return TrajectoryFile("raceline", x, y, None, None, True, name)
    return _parse_series_csv(text, name)


def read_trajectory_file(path: str | os.PathLike) -> TrajectoryFile:
    """Read a trajectory file (see the module doc); errors name the file, column and row."""
    p = Path(path)
    return parse_trajectory_text(read_text(p, "trajectory"), str(p))


__all__ = ["TrajectoryFile", "read_trajectory_file", "parse_trajectory_text", "SERIES_COLUMNS", "KINDS"]
