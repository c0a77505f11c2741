"""A trajectory to check: a path with a speed along it, from anyone's points.

Curvature: the points are smoothed by a cubic smoothing spline in chord length per coordinate
(penalty on the second derivative; its weight puts the half-power cut-off at a wavelength of
``smoothing_m``, 8 m by default: point noise goes, a 15 m hairpin keeps its curvature to 0.01 %),
periodic for closed paths (padded with the other end), and heading and curvature are the spline's
analytic derivatives. ``smoothing_m = 0`` interpolates the points exactly (cubic spline).

Files are read by ``nearlimits.storage.timeseries``; the checks are ``core.trajectory_check``
(no simulation) and ``core.trajectory_drive`` (the 9-DoF car follows it).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.interpolate import CubicSpline, make_smoothing_spline

from ._errors import NearLimitsError, ParameterError, check_number

MIN_POINTS = 10
"""Fewest points a trajectory may have."""
MAX_SPEED_MPS = 120.0
"""Highest speed a trajectory may ask, m/s (432 km/h: beyond it the file is not a car's)."""
MAX_GAP_M = 50.0
"""Largest distance between consecutive points, m (beyond it the file has a jump)."""
SMOOTHING_M = 8.0
"""Default half-power cut-off wavelength of the path smoothing, m."""


def check_points(columns: dict, where=lambda i: f"point {i}") -> None:
    """Refuse arrays that cannot be a trajectory, naming the column and the row (``where(i)``).

    ``columns``: name -> 1-D array; ``x_m``, ``y_m`` required, ``t_s`` and ``v_mps`` (or any name
    ending in ``_mps``, a speed) optional. Checks: equal lengths, at least MIN_POINTS, finite,
    strictly increasing time, consecutive points at most MAX_GAP_M apart, speeds in [0, 120] m/s.
    """
    n = None
    for name, arr in columns.items():
        a = np.asarray(arr, dtype=float)
        if a.ndim != 1:
            raise ParameterError(name, f"must be a 1-D array of numbers, got shape {a.shape}")
        if n is None:
            n = a.size
        elif a.size != n:
            raise ParameterError(name, f"has {a.size} values where x_m has {n}")
        bad = np.flatnonzero(~np.isfinite(a))
        if bad.size:
            raise ParameterError(name, f"{where(int(bad[0]))}: not a finite number ({a[bad[0]]})")
        if name.endswith("_mps"):
            out = np.flatnonzero((a < 0.0) | (a > MAX_SPEED_MPS))
            if out.size:
                raise ParameterError(
                    name, f"{where(int(out[0]))}: speed must be in [0, {MAX_SPEED_MPS:g}] m/s, got {a[out[0]]:g}"
                )
    if n is None or n < MIN_POINTS:
        raise ParameterError("x_m", f"a trajectory needs at least {MIN_POINTS} points, got {n or 0}")
    if "t_s" in columns:
        dt = np.diff(np.asarray(columns["t_s"], dtype=float))
        bad = np.flatnonzero(dt <= 0.0)
        if bad.size:
            raise ParameterError(
                "t_s",
                f"{where(int(bad[0]) + 1)}: time must increase strictly, "
                f"got {columns['t_s'][bad[0] + 1]:g} s after {columns['t_s'][bad[0]]:g} s",
            )
    gap = np.hypot(np.diff(np.asarray(columns["x_m"], float)), np.diff(np.asarray(columns["y_m"], float)))
    bad = np.flatnonzero(gap > MAX_GAP_M)
    if bad.size:
        raise ParameterError(
            "x_m",
            f"{where(int(bad[0]) + 1)}: jump of {gap[bad[0]]:.1f} m from the previous point (at most {MAX_GAP_M:g} m)",
        )


def _smooth_path(x, y, closed: bool, smoothing_m: float):
    """Splines (sx, sy) of the points in their chord length u, and u (and the loop length)."""
    chord = np.hypot(np.diff(x), np.diff(y))
    u = np.concatenate([[0.0], np.cumsum(chord)])
    close = float(math.hypot(x[0] - x[-1], y[0] - y[-1])) if closed else 0.0
    period = u[-1] + close
    if smoothing_m == 0.0:
        if closed:
            uu = np.append(u, period)
            return (
                CubicSpline(uu, np.append(x, x[0]), bc_type="periodic"),
                CubicSpline(uu, np.append(y, y[0]), bc_type="periodic"),
                u,
                period,
            )
        return CubicSpline(u, x), CubicSpline(u, y), u, period
    h = float(np.median(np.diff(u)))
    lam = (smoothing_m / (2.0 * math.pi)) ** 4 / h  # half-power at wavelength smoothing_m (uniform h)
    uu, xx, yy = u, x, y
    if closed:
        pad = min(len(u) - 1, int(math.ceil(4.0 * smoothing_m / h)) + 4)
        uu = np.concatenate([u[-pad:] - period, u, u[:pad] + period])
        xx = np.concatenate([x[-pad:], x, x[:pad]])
        yy = np.concatenate([y[-pad:], y, y[:pad]])
    return make_smoothing_spline(uu, xx, lam=lam), make_smoothing_spline(uu, yy, lam=lam), u, period


def derivative_along(f, s, closed: bool, length_m: float):
    """df/ds at each sample (second-order differences on the uneven grid; periodic when closed)."""
    if not closed:
        return np.gradient(f, s, edge_order=2)
    ss = np.concatenate([[s[-1] - length_m], s, [s[0] + length_m]])
    ff = np.concatenate([[f[-1]], f, [f[0]]])
    return np.gradient(ff, ss)[1:-1]


@dataclasses.dataclass(frozen=True, eq=False)
class Trajectory:
    """A path with a speed profile, one entry per point (numpy float arrays of equal length).

    Build it with :meth:`from_path`; a closed trajectory's last point joins its first.
    """

    s_m: np.ndarray
    """Arc length along the (smoothed) path, m, from 0."""
    x_m: np.ndarray
    """East position of the smoothed path, m."""
    y_m: np.ndarray
    """North position of the smoothed path, m."""
    psi_rad: np.ndarray
    """Path heading, rad (ENU: 0 = +x east, counter-clockwise positive), in (-pi, pi]."""
    kappa_1pm: np.ndarray
    """Path curvature, 1/m (positive = turning left)."""
    v_mps: np.ndarray
    """Speed, m/s."""
    ax_mps2: np.ndarray
    """Tangential acceleration v dv/ds, m/s^2."""
    t_s: np.ndarray
    """Time at each point, s (given, or integrated from the speeds at constant acceleration)."""
    closed: bool
    """True: a loop (the last point joins the first); False: an open segment."""
    length_m: float = 0.0
    """Length: the path's, with the closing segment when closed, m."""
    duration_s: float = 0.0
    """Time to drive it (with the closing segment when closed), s."""

    def __len__(self) -> int:
        return int(self.s_m.size)

    @property
    def point_length_m(self) -> np.ndarray:
        """Length each point stands for (half of each neighbouring segment), m; sums to length_m."""
        ds = np.diff(np.append(self.s_m, self.length_m)) if self.closed else np.diff(self.s_m)
        w = np.zeros(len(self))
        w[: ds.size] += 0.5 * ds
        w[1 : ds.size + 1] += 0.5 * ds[: len(self) - 1]
        if self.closed:
            w[0] += 0.5 * ds[-1]
        return w

    @classmethod
    def from_path(
        cls, x_m, y_m, v_mps=None, t_s=None, closed: bool | None = None, smoothing_m: float = SMOOTHING_M
    ) -> Trajectory:
        """A trajectory from points (m) and either speeds (m/s) or times (s) or both.

        Speeds absent: v = ds/dt from the times. Times absent: t integrated from the speeds, exact for
        constant acceleration on each segment. ``closed`` None: closed when the last point is within
        three median spacings of the first (a repeated first point is dropped). Consecutive points
        closer than 1 mm are merged (the first is kept). Bad arrays: ParameterError naming them.
        """
        smoothing_m = check_number("smoothing_m", smoothing_m, 0.0, 200.0, "m")
        cols = {"x_m": x_m, "y_m": y_m}
        if v_mps is not None:
            cols["v_mps"] = v_mps
        if t_s is not None:
            cols["t_s"] = t_s
        if v_mps is None and t_s is None:
            raise ParameterError("v_mps", "a trajectory needs speeds (v_mps) or times (t_s)")
        check_points(cols)
        arr = {k: np.asarray(v, dtype=float).copy() for k, v in cols.items()}
        keep = np.concatenate([[True], np.hypot(np.diff(arr["x_m"]), np.diff(arr["y_m"])) > 1e-3])
        arr = {k: v[keep] for k, v in arr.items()}
        x, y = arr["x_m"], arr["y_m"]
        spacing = float(np.median(np.hypot(np.diff(x), np.diff(y))))
        end_gap = float(math.hypot(x[-1] - x[0], y[-1] - y[0]))
        if closed is None:
            closed = end_gap <= 3.0 * spacing
        closed = bool(closed)
        if closed and end_gap <= 1e-3:
            arr = {k: v[:-1] for k, v in arr.items()}
            x, y = arr["x_m"], arr["y_m"]
        if len(x) < MIN_POINTS:
            raise ParameterError("x_m", f"a trajectory needs at least {MIN_POINTS} distinct points, got {len(x)}")
        sx, sy, u, period = _smooth_path(x, y, closed, smoothing_m)
        xs, ys = sx(u), sy(u)
        d1x, d1y, d2x, d2y = sx(u, 1), sy(u, 1), sx(u, 2), sy(u, 2)
        speed_u = np.hypot(d1x, d1y)
        if np.any(speed_u < 1e-6):
            raise NearLimitsError("the smoothed path has a cusp: points double back on themselves")
        psi = np.arctan2(d1y, d1x)
        kappa = (d1x * d2y - d1y * d2x) / speed_u**3
        # Arc length of the smoothed curve: Simpson on each chord interval.
        uu = np.append(u, period) if closed else u
        mid = 0.5 * (uu[1:] + uu[:-1])
        ends = np.hypot(sx(uu, 1), sy(uu, 1))
        ds = (np.diff(uu) / 6.0) * (ends[:-1] + 4.0 * np.hypot(sx(mid, 1), sy(mid, 1)) + ends[1:])
        s = np.concatenate([[0.0], np.cumsum(ds)])
        length = float(s[-1])
        s = s[: len(u)]
        if "v_mps" in arr:
            v = arr["v_mps"]
        else:
            v = np.maximum(derivative_along(s, arr["t_s"], False, 0.0), 0.0)
        if np.any(v > MAX_SPEED_MPS):
            raise ParameterError("t_s", f"times give speeds up to {v.max():.1f} m/s (at most {MAX_SPEED_MPS:g} m/s)")
        seg_v = v[:-1] + v[1:] if not closed else v + np.roll(v, -1)
        if "t_s" in arr:
            t = arr["t_s"] - arr["t_s"][0]
            duration = float(t[-1]) + (2.0 * ds[-1] / max(seg_v[-1], 1e-9) if closed else 0.0)
        else:
            stuck = np.flatnonzero(seg_v <= 1e-9)
            if stuck.size:
                raise ParameterError("v_mps", f"point {int(stuck[0])}: the car stops (v = 0 at both ends of a segment)")
            dt = 2.0 * ds / seg_v
            t = np.concatenate([[0.0], np.cumsum(dt)])[: len(u)]
            duration = float(np.sum(dt))
        ax = v * derivative_along(v, s, closed, length)
        return cls(
            s_m=s,
            x_m=np.asarray(xs, float),
            y_m=np.asarray(ys, float),
            psi_rad=psi,
            kappa_1pm=kappa,
            v_mps=v,
            ax_mps2=ax,
            t_s=t,
            closed=closed,
            length_m=length,
            duration_s=duration,
        )

    def asked_accelerations(self) -> np.ndarray:
        """(n, 3): the body-frame accelerations the trajectory asks, a_x, a_y (m/s^2), a_psi (rad/s^2)."""
        v, kap = self.v_mps, self.kappa_1pm
        yaw_rate = v * kap
        apsi = v * derivative_along(yaw_rate, self.s_m, self.closed, self.length_m)
        return np.column_stack([self.ax_mps2, v * v * kap, apsi])


def runs_over(mask: np.ndarray, closed: bool) -> list[tuple[int, int]]:
    """Maximal runs of True as (first, last) index pairs; on a closed loop a run may wrap (first > last)."""
    m = np.asarray(mask, dtype=bool)
    if not m.any():
        return []
    if m.all():
        return [(0, len(m) - 1)]
    edges = np.diff(np.concatenate([[0], m.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    runs = list(zip(starts.tolist(), ends.tolist(), strict=True))
    if closed and len(runs) > 1 and runs[0][0] == 0 and runs[-1][1] == len(m) - 1:
        runs = [(runs[-1][0], runs[0][1])] + runs[1:-1]
    return runs


def run_indices(first: int, last: int, n: int) -> np.ndarray:
    """Indices of a run from :func:`runs_over` (wrapping when first > last)."""
    return (
        np.arange(first, last + 1) if first <= last else np.concatenate([np.arange(first, n), np.arange(0, last + 1)])
    )


__all__ = [
    "Trajectory",
    "check_points",
    "derivative_along",
    "runs_over",
    "run_indices",
    "MIN_POINTS",
    "MAX_SPEED_MPS",
    "MAX_GAP_M",
    "SMOOTHING_M",
]
