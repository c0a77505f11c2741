"""Fast check of anyone's trajectory against the car, without simulation.

A trajectory is a path with a speed along it. Assuming the car's body follows the path's tangent
(no side slip, the same assumption as the QSS speed profile of ``core.speed_profile``), the
accelerations it asks at each point are, in the body frame:

    a_x   = dv/dt = v dv/ds                      (tangential)
    a_y   = v^2 kappa                             (normal, positive to the left)
    a_psi = d(v kappa)/dt = v d(v kappa)/ds       (yaw acceleration: the curvature rate)

Their **usage** of each constraint is the scaling of the asked vector a = (a_x, a_y, a_psi) that
reaches the constraint's boundary: u = inf{lambda > 0 : a in lambda C}, the gauge function of the
constraint's set C (which contains 0). u = 1 is on the boundary, u = 0.8 leaves 20 % of the way
from zero acceleration to the limit unused, u > 1 asks the impossible. Constraints, in this order
(their names in reports):

- ``ellipse``: (a_x / alpha)^2 + (a_y / beta)^2 <= 1, u = sqrt((a_x / alpha)^2 + (a_y / beta)^2);
- ``ax_min``, ``ax_max``: a_X^min(v) <= a_x <= a_X^max(v) at the local speed (the polynomials as
  they are, as in the QSS profile), u = max(a_x, 0) / a_X^max(v) and max(-a_x, 0) / -a_X^min(v);
- ``polytope[i]``: row i of A a <= b, u = max(A_i . a, 0) / b_i;
- ``braking``: the car's straight-line braking, combined with cornering on an ellipse as in the
  QSS profile: (a_x / B(v))^2 + (a_y / beta)^2 <= 1 while braking (a_x < 0), u = 0 otherwise.
  B(v) = ``core.tracking.braking_capability`` (tires and brake torques, 7.3 m/s^2 for the berline,
  short of the envelope's a_X^min, which the car reaches only while steering) plus the deceleration
  aerodynamic drag and rolling resistance add at that speed (the asked a_x is the whole car's).

The approximation is taken at the road's friction with ``ConvexApproximation.at_friction(mu)``,
the one friction rule of nearlimits. Optionally each point is also compared with the convex hull
of a sampled envelope (Algorithm 1) at its speed bin and mu, v_y0 = 0: u = max_i n_i . a / -d_i
over the hull's facets n . a + d <= 0 (the gauge of the hull, which contains 0); the clouds are
sampled once per (vehicle, bin, mu, samples, seed) and kept in this process.

Curvature: the points are smoothed by a cubic smoothing spline in chord length per coordinate
(penalty on the second derivative; its weight puts the half-power cut-off at a wavelength of
``smoothing_m``, 8 m by default: point noise goes, a 15 m hairpin keeps its curvature to 0.01 %),
periodic for closed paths (padded with the other end), and heading and curvature are the spline's
analytic derivatives. ``smoothing_m = 0`` interpolates the points exactly (cubic spline).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.interpolate import CubicSpline, make_smoothing_spline
from scipy.spatial import ConvexHull, QhullError

from ._errors import NearLimitsError, ParameterError, check_number
from .approximation import ConvexApproximation
from .tracking import braking_capability
from .vehicle import GRAVITY_MPS2, VehicleParams

MIN_POINTS = 10
"""Fewest points a trajectory may have."""
MAX_SPEED_MPS = 120.0
"""Highest speed a trajectory may ask, m/s (432 km/h: beyond it the file is not a car's)."""
MAX_GAP_M = 50.0
"""Largest distance between consecutive points, m (beyond it the file has a jump)."""
SMOOTHING_M = 8.0
"""Default half-power cut-off wavelength of the path smoothing, m."""
HULL_BIN_MPS = 5.0
"""Width of the speed bins at which envelopes are sampled for the hull comparison, m/s."""
_HULL_CACHE: dict = {}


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
                raise ParameterError(name, f"{where(int(out[0]))}: speed must be in [0, {MAX_SPEED_MPS:g}] m/s, "
                                     f"got {a[out[0]]:g}")
    if n is None or n < MIN_POINTS:
        raise ParameterError("x_m", f"a trajectory needs at least {MIN_POINTS} points, got {n or 0}")
    if "t_s" in columns:
        dt = np.diff(np.asarray(columns["t_s"], dtype=float))
        bad = np.flatnonzero(dt <= 0.0)
        if bad.size:
            raise ParameterError("t_s", f"{where(int(bad[0]) + 1)}: time must increase strictly, "
                                 f"got {columns['t_s'][bad[0] + 1]:g} s after {columns['t_s'][bad[0]]:g} s")
    gap = np.hypot(np.diff(np.asarray(columns["x_m"], float)), np.diff(np.asarray(columns["y_m"], float)))
    bad = np.flatnonzero(gap > MAX_GAP_M)
    if bad.size:
        raise ParameterError("x_m", f"{where(int(bad[0]) + 1)}: jump of {gap[bad[0]]:.1f} m from the previous "
                             f"point (at most {MAX_GAP_M:g} m)")


def _smooth_path(x, y, closed: bool, smoothing_m: float):
    """Splines (sx, sy) of the points in their chord length u, and u (and the loop length)."""
    chord = np.hypot(np.diff(x), np.diff(y))
    u = np.concatenate([[0.0], np.cumsum(chord)])
    close = float(math.hypot(x[0] - x[-1], y[0] - y[-1])) if closed else 0.0
    period = u[-1] + close
    if smoothing_m == 0.0:
        if closed:
            uu = np.append(u, period)
            return (CubicSpline(uu, np.append(x, x[0]), bc_type="periodic"),
                    CubicSpline(uu, np.append(y, y[0]), bc_type="periodic"), u, period)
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
        w[:ds.size] += 0.5 * ds
        w[1:ds.size + 1] += 0.5 * ds[:len(self) - 1]
        if self.closed:
            w[0] += 0.5 * ds[-1]
        return w

    @classmethod
    def from_path(cls, x_m, y_m, v_mps=None, t_s=None, closed: bool | None = None,
                  smoothing_m: float = SMOOTHING_M) -> "Trajectory":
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
        s = s[:len(u)]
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
            t = np.concatenate([[0.0], np.cumsum(dt)])[:len(u)]
            duration = float(np.sum(dt))
        ax = v * derivative_along(v, s, closed, length)
        return cls(s_m=s, x_m=np.asarray(xs, float), y_m=np.asarray(ys, float), psi_rad=psi, kappa_1pm=kappa,
                   v_mps=v, ax_mps2=ax, t_s=t, closed=closed, length_m=length, duration_s=duration)

    def asked_accelerations(self) -> np.ndarray:
        """(n, 3): the body-frame accelerations the trajectory asks, a_x, a_y (m/s^2), a_psi (rad/s^2)."""
        v, kap = self.v_mps, self.kappa_1pm
        yaw_rate = v * kap
        apsi = v * derivative_along(yaw_rate, self.s_m, self.closed, self.length_m)
        return np.column_stack([self.ax_mps2, v * v * kap, apsi])


def constraint_names(approximation: ConvexApproximation) -> tuple[str, ...]:
    """Names of the usage columns, in order: ellipse, ax_min, ax_max, polytope[i]..., braking."""
    return ("ellipse", "ax_min", "ax_max", *(f"polytope[{i}]" for i in range(len(approximation.b))), "braking")


def resistance_mps2(vehicle: VehicleParams, v_mps) -> np.ndarray:
    """Deceleration of aerodynamic drag and rolling resistance at speed v, m/s^2 (positive)."""
    v = np.asarray(v_mps, dtype=float)
    drag = 0.5 * vehicle.air_density_kgpm3 * vehicle.drag_area_m2 * v * v / vehicle.mass_kg
    return drag + vehicle.tire.qsy1 * GRAVITY_MPS2


def usage_matrix(accel, v_mps, approximation: ConvexApproximation, braking_mps2: float,
                 vehicle: VehicleParams) -> np.ndarray:
    """(n, C) usage of each constraint (see the module doc) by accelerations (n, 3) at speeds v (m/s).

    ``approximation`` must already be at the road's friction; ``braking_mps2``: the car's
    straight-line braking from tires and brakes at that friction, m/s^2 (positive).
    """
    a = np.asarray(accel, dtype=float).reshape(-1, 3)
    v = np.broadcast_to(np.asarray(v_mps, dtype=float), a.shape[:1])
    ap = approximation
    ax, ay = a[:, 0], a[:, 1]
    # The polynomials' signs are guarded: far outside their fitted speeds they may cross zero.
    hi = np.maximum(ap.ax_max(v), 1e-6)
    lo = np.minimum(ap.ax_min(v), -1e-6)
    cols = [np.hypot(ax / ap.alpha_mps2, ay / ap.beta_mps2), np.maximum(-ax, 0.0) / -lo, np.maximum(ax, 0.0) / hi]
    rows = a @ np.asarray(ap.A).T / np.asarray(ap.b)
    cols.extend(np.maximum(rows, 0.0).T)
    brake = braking_mps2 + resistance_mps2(vehicle, v)
    cols.append(np.where(ax < 0.0, np.hypot(ax / brake, ay / ap.beta_mps2), 0.0))
    return np.column_stack(cols)


def hull_of(vehicle: VehicleParams, vx_mps: float, mu: float, n_samples: int, seed: int):
    """Facet equations (m, 4) of the convex hull of the sampled envelope at (vx, v_y0 = 0, mu), cached."""
    from .envelope import sample_envelope

    key = (vehicle, round(float(vx_mps), 6), round(float(mu), 6), int(n_samples), int(seed))
    if key not in _HULL_CACHE:
        cloud = sample_envelope(vehicle, vx_mps, 0.0, mu, n_samples=n_samples, seed=seed).accel
        try:
            eq = ConvexHull(cloud).equations
        except QhullError as exc:
            raise NearLimitsError(f"the envelope at {vx_mps:g} m/s spans no volume: {str(exc).splitlines()[0]}") from None
        if np.any(eq[:, 3] >= -1e-9):
            raise NearLimitsError(f"the sampled envelope at {vx_mps:g} m/s, mu {mu:g} does not contain zero acceleration")
        _HULL_CACHE[key] = eq
    return _HULL_CACHE[key]


def hull_usage(accel, v_mps, vehicle: VehicleParams, mu: float, n_samples: int = 4000, seed: int = 0):
    """Gauge of each acceleration (n, 3) w.r.t. the sampled hull of its speed bin; also the bins (m/s)."""
    a = np.asarray(accel, dtype=float).reshape(-1, 3)
    v = np.asarray(v_mps, dtype=float)
    centre = HULL_BIN_MPS * (np.floor(np.maximum(v, 0.0) / HULL_BIN_MPS) + 0.5)
    out = np.zeros(len(a))
    bins = sorted(set(float(c) for c in centre))
    for c in bins:
        eq = hull_of(vehicle, c, mu, n_samples, seed)
        sel = centre == c
        out[sel] = np.max((a[sel] @ eq[:, :3].T) / -eq[:, 3], axis=1).clip(min=0.0)
    return out, bins


def runs_over(mask: np.ndarray, closed: bool) -> list[tuple[int, int]]:
    """Maximal runs of True as (first, last) index pairs; on a closed loop a run may wrap (first > last)."""
    m = np.asarray(mask, dtype=bool)
    if not m.any():
        return []
    if m.all():
        return [(0, len(m) - 1)]
    edges = np.diff(np.concatenate([[0], m.astype(np.int8), [0]]))
    starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1) - 1
    runs = list(zip(starts.tolist(), ends.tolist()))
    if closed and len(runs) > 1 and runs[0][0] == 0 and runs[-1][1] == len(m) - 1:
        runs = [(runs[-1][0], runs[0][1])] + runs[1:-1]
    return runs


def run_indices(first: int, last: int, n: int) -> np.ndarray:
    """Indices of a run from :func:`runs_over` (wrapping when first > last)."""
    return np.arange(first, last + 1) if first <= last else np.concatenate([np.arange(first, n), np.arange(0, last + 1)])


def segments(traj: Trajectory, usage: np.ndarray, names, worst: np.ndarray, threshold: float = 1.0) -> list[dict]:
    """The pieces of ``traj`` where ``usage`` exceeds ``threshold``: start/end arc length (m), length (m),
    share of the lap (of length_m), peak usage, its arc length and the constraint named there."""
    w = traj.point_length_m
    out = []
    for first, last in runs_over(usage > threshold, traj.closed):
        idx = run_indices(first, last, len(traj))
        k = int(idx[np.argmax(usage[idx])])
        length = float(np.sum(w[idx]))
        out.append({"start_s_m": float(traj.s_m[first]), "end_s_m": float(traj.s_m[last]), "length_m": length,
                    "share": length / traj.length_m, "peak_usage": float(usage[k]), "peak_s_m": float(traj.s_m[k]),
                    "constraint": str(names[int(worst[k])])})
    return out


@dataclasses.dataclass(frozen=True, eq=False)
class FastCheck:
    """Usage of the limits along a trajectory (arrays, one entry per point of the trajectory)."""

    accel: np.ndarray
    """(n, 3) asked a_x, a_y (m/s^2), a_psi (rad/s^2)."""
    usage_by_constraint: np.ndarray
    """(n, C) usage of each constraint (columns named in ``names``)."""
    names: tuple[str, ...]
    usage: np.ndarray
    """Worst usage at each point (the maximum over the constraints)."""
    worst: np.ndarray
    """Index (into ``names``) of the worst constraint at each point."""
    segments: list
    """Pieces over 100 % usage (see :func:`segments`)."""
    braking_mps2: float
    """The car's straight-line braking from tires and brakes at this mu, m/s^2."""
    mu: float
    hull_usage: np.ndarray | None = None
    """Gauge of each asked acceleration w.r.t. the sampled hull at its speed bin, or None."""
    hull_bins_mps: tuple = ()


def fast_check(traj: Trajectory, vehicle: VehicleParams, approximation: ConvexApproximation, mu: float = 1.0,
               hull: bool = False, hull_samples: int = 4000, seed: int = 0) -> FastCheck:
    """Usage of every constraint at every point of ``traj`` (see the module doc); ``hull``: also the
    sampled envelope's hull (costs one envelope sampling per new speed bin)."""
    if not isinstance(traj, Trajectory):
        raise ParameterError("trajectory", f"must be a Trajectory, got {type(traj).__name__}")
    if not isinstance(vehicle, VehicleParams):
        raise ParameterError("vehicle", f"must be a VehicleParams, got {type(vehicle).__name__}")
    if not isinstance(approximation, ConvexApproximation):
        raise ParameterError("approximation", f"must be a ConvexApproximation, got {type(approximation).__name__}")
    mu = check_number("mu", mu, 0.05, 1.5)
    approx = approximation.at_friction(mu)
    brake = float(braking_capability(vehicle, mu))
    accel = traj.asked_accelerations()
    names = constraint_names(approx)
    mat = usage_matrix(accel, traj.v_mps, approx, brake, vehicle)
    worst = np.argmax(mat, axis=1)
    usage = mat[np.arange(len(mat)), worst]
    hu, bins = (None, ())
    if hull:
        hu, bins = hull_usage(accel, traj.v_mps, vehicle, mu, hull_samples, seed)
    return FastCheck(accel=accel, usage_by_constraint=mat, names=names, usage=usage, worst=worst,
                     segments=segments(traj, usage, names, worst), braking_mps2=brake, mu=mu,
                     hull_usage=hu, hull_bins_mps=tuple(bins))


__all__ = ["Trajectory", "FastCheck", "fast_check", "check_points", "usage_matrix", "constraint_names",
           "hull_usage", "segments", "runs_over", "run_indices", "resistance_mps2", "derivative_along",
           "MIN_POINTS", "MAX_SPEED_MPS", "MAX_GAP_M", "SMOOTHING_M"]
