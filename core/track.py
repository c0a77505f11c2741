"""Closed circuits: a smooth centreline with left/right widths, and Frenet coordinates on it.

Input is the TUM racetrack-database format (``# x_m,y_m,w_tr_right_m,w_tr_left_m``, one row per
centreline point, closed loop, widths measured from the centreline to each edge). The points are
fitted with a periodic smoothing spline (scipy ``splprep``, per=1, a smoothing budget of about
``smoothing_m`` RMS per point, so that the surveyed points' millimetre noise does not turn into
curvature spikes) and resampled at a uniform arc-length step; a periodic cubic spline through those
samples is the centreline used everywhere (heading and curvature are its exact derivatives, so the
Frenet map and its inverse agree to well under a millimetre).

Frenet coordinates: s = arc length along the centreline (m, periodic with ``length_m``), n = signed
lateral offset (m, positive to the LEFT of the driving direction). The map (s, n) -> (X, Y) is
one-to-one only while 1 - n kappa(s) > 0: on the inside of a corner the offset must stay below the
radius. Inner widths with |kappa| w > ``FOLD_LIMIT`` are clipped (and recorded in ``notes``);
a circuit whose corners are too sharp even for that is rejected.

Self-crossing circuits (a figure-eight with a bridge, Suzuka): the centreline may cross itself
where the two parts are far apart in arc length (``BRIDGE_MIN_GAP_M``); the edges of both levels
then overlap near the crossing, and that is accepted there only. A crossing of nearby parts is a
fold of a broken file and is rejected, as are edges crossing anywhere else. Nothing here depends
on the turning number (a figure-eight turns 0 times): s, n and the lap closure are defined by the
arc length alone. At a bridge a ground point lies on two parts of the track: ``to_frenet``
without ``s_guess_m`` picks the nearest centreline sample, so callers that follow a car should
pass the previous s as the guess.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.interpolate import CubicSpline, splev, splprep
from scipy.ndimage import gaussian_filter1d
from scipy.spatial import cKDTree

from ._errors import TrackError
from .track_crossings import (  # noqa: F401 (first_self_intersection: public here since before the split)
    BRIDGE_MIN_GAP_M,
    bridge_zone,
    find_bridges,
    first_self_intersection,
    self_intersections,
)

FOLD_LIMIT = 0.9
"""Largest |kappa| * inner width kept: beyond it the Frenet map (nearly) folds over itself."""
MIN_RADIUS_M = 4.0
"""Tighter centreline radii than this are not a circuit (or a digitisation error)."""
MIN_POINTS = 10
"""Fewest centreline points accepted."""


def _uniform_resample(curve, n_dense: int, step_m: float):
    """Sample a closed parametric curve u in [0, 1] -> [x, y, *others] at a uniform arc-length step."""
    u = np.linspace(0.0, 1.0, n_dense + 1)
    xy = curve(u)
    seg = np.hypot(np.diff(xy[0]), np.diff(xy[1]))
    arc = np.concatenate([[0.0], np.cumsum(seg)])
    length = float(arc[-1])
    k = max(MIN_POINTS, int(round(length / step_m)))
    s_grid = np.arange(k) * (length / k)
    cols = [np.asarray(c, dtype=float) for c in curve(np.interp(s_grid, arc, u))]
    return s_grid, cols, length


@dataclasses.dataclass(frozen=True, eq=False)
class Track:
    """A closed circuit sampled at a uniform arc-length step (arrays of length k, last != first).

    Use :meth:`from_arrays` or :func:`parse_tum_csv` to build one (they smooth and validate).
    """

    name: str
    s_m: np.ndarray
    """Arc length of the samples, m (0 ... length_m - ds)."""
    x_m: np.ndarray
    """Centreline X, m."""
    y_m: np.ndarray
    """Centreline Y, m."""
    theta_rad: np.ndarray
    """Centreline heading (unwrapped), rad."""
    kappa_1pm: np.ndarray
    """Centreline curvature, 1/m (positive = turning left)."""
    w_left_m: np.ndarray
    """Distance from the centreline to the left edge, m (after any fold clipping)."""
    w_right_m: np.ndarray
    """Distance from the centreline to the right edge, m (after any fold clipping)."""
    length_m: float
    """Lap length, m."""
    notes: tuple[str, ...] = ()
    """What the loader changed (e.g. inner widths clipped where the Frenet map would fold)."""

    def __post_init__(self) -> None:
        for f in ("s_m", "x_m", "y_m", "theta_rad", "kappa_1pm", "w_left_m", "w_right_m"):
            arr = np.asarray(getattr(self, f), dtype=float)
            arr.setflags(write=False)
            object.__setattr__(self, f, arr)
        xs = np.append(self.x_m, self.x_m[0])
        ys = np.append(self.y_m, self.y_m[0])
        ss = np.append(self.s_m, self.length_m)
        object.__setattr__(self, "_sx", CubicSpline(ss, xs, bc_type="periodic"))
        object.__setattr__(self, "_sy", CubicSpline(ss, ys, bc_type="periodic"))
        object.__setattr__(self, "_tree", cKDTree(np.column_stack([self.x_m, self.y_m])))

    # --- construction -------------------------------------------------------------------------
    @classmethod
    def from_arrays(
        cls,
        x_m,
        y_m,
        w_right_m,
        w_left_m,
        name: str = "track",
        *,
        step_m: float = 1.0,
        smoothing_m: float = 2.0,
    ) -> Track:
        """Smooth, resample and validate a closed centreline given as raw points (m).

        ``step_m``: arc-length step of the stored samples; ``smoothing_m``: standard deviation (m of
        arc length) of the periodic Gaussian filter applied to the interpolated centreline and
        widths (0 = interpolate the points exactly).
        """
        cols = {"x_m": x_m, "y_m": y_m, "w_tr_right_m": w_right_m, "w_tr_left_m": w_left_m}
        arrs = {}
        for key, val in cols.items():
            try:
                a = np.asarray(val, dtype=float).reshape(-1)
            except (TypeError, ValueError):
                raise TrackError(f"{name}: column {key} is not numeric") from None
            arrs[key] = a
        n = len(arrs["x_m"])
        if any(len(a) != n for a in arrs.values()):
            raise TrackError(f"{name}: columns have different lengths {[len(a) for a in arrs.values()]}")
        for key, a in arrs.items():
            bad = ~np.isfinite(a)
            if np.any(bad):
                raise TrackError(f"{name}: column {key} has a NaN or infinite value at point {int(np.argmax(bad))}")
        for key in ("w_tr_right_m", "w_tr_left_m"):
            bad = arrs[key] <= 0.0
            if np.any(bad):
                i = int(np.argmax(bad))
                raise TrackError(f"{name}: width {key} must be positive, got {arrs[key][i]:g} m at point {i}")
        if not (0.1 <= step_m <= 10.0):
            raise TrackError(f"{name}: step_m must be in [0.1, 10] m, got {step_m}")
        x, y, wr, wl = (arrs[k] for k in ("x_m", "y_m", "w_tr_right_m", "w_tr_left_m"))
        # A closed loop may or may not repeat its first point; consecutive duplicates carry nothing.
        keep = np.hypot(np.diff(x, append=x[0]), np.diff(y, append=y[0])) > 1e-6
        x, y, wr, wl = x[keep], y[keep], wr[keep], wl[keep]
        if len(x) < MIN_POINTS:
            raise TrackError(f"{name}: too few points: {len(x)} distinct centreline points, need at least {MIN_POINTS}")
        spacing = np.hypot(np.diff(x, append=x[0]), np.diff(y, append=y[0]))
        if spacing[-1] > 20.0 * np.median(spacing[:-1]) + 1e-9:
            raise TrackError(
                f"{name}: not a closed loop: the last point is {spacing[-1]:.1f} m from the first "
                f"(median spacing {np.median(spacing[:-1]):.2f} m)"
            )

        try:
            # per=1 ignores the last point (taken as the repeat of the first): close the loop
            closed = [np.append(c, c[0]) for c in (x, y, wr, wl)]
            tck, _ = splprep(closed, s=0.0, per=1, k=3, quiet=2)
        except Exception as exc:  # scipy raises several types on degenerate input
            raise TrackError(f"{name}: centreline cannot be fitted by a closed spline: {exc}") from None
        s_grid, cols, length = _uniform_resample(lambda u: splev(u, tck), 20 * len(x), step_m)
        if smoothing_m > 0.0:
            # periodic Gaussian filter: a circle only shrinks by sigma^2 / (2 R) and keeps a constant
            # curvature, where a knot-reducing smoothing spline makes curvature ripple
            sigma = smoothing_m / (length / len(s_grid))
            cols = [gaussian_filter1d(c, sigma, mode="wrap") for c in cols]
            spl = [CubicSpline(np.append(s_grid, length), np.append(c, c[0]), bc_type="periodic") for c in cols]
            s_grid, cols, length = _uniform_resample(lambda u: [f(u * length) for f in spl], 4 * len(s_grid), step_m)
        xs, ys, wrs, wls = cols
        return cls._finish(name, s_grid, xs, ys, wrs, wls, length)

    @classmethod
    def _finish(cls, name, s_grid, xs, ys, wr, wl, length) -> Track:
        ss = np.append(s_grid, length)
        sx = CubicSpline(ss, np.append(xs, xs[0]), bc_type="periodic")
        sy = CubicSpline(ss, np.append(ys, ys[0]), bc_type="periodic")
        d1x, d1y, d2x, d2y = sx(s_grid, 1), sy(s_grid, 1), sx(s_grid, 2), sy(s_grid, 2)
        kappa = (d1x * d2y - d1y * d2x) / np.hypot(d1x, d1y) ** 3
        theta = np.unwrap(np.arctan2(d1y, d1x))
        if not np.all(np.isfinite(kappa)):
            raise TrackError(f"{name}: centreline has a cusp (zero-length tangent)")
        closing = (np.arctan2(d1y[0], d1x[0]) - theta[-1] + math.pi) % (2 * math.pi) - math.pi
        turns = (theta[-1] - theta[0] + closing) / (2 * math.pi)
        bridges = find_bridges(name, s_grid, xs, ys, np.asarray(wl) + np.asarray(wr), float(length))
        if len(bridges) == 0 and abs(abs(turns) - 1.0) > 0.05:
            raise TrackError(f"{name}: centreline self-intersects (it turns {turns:.2f} times instead of once)")

        kmax = float(np.max(np.abs(kappa)))
        if kmax > 1.0 / MIN_RADIUS_M:
            i = int(np.argmax(np.abs(kappa)))
            raise TrackError(
                f"{name}: curvature too sharp to represent: radius {1.0 / kmax:.2f} m at s = {s_grid[i]:.1f} m "
                f"(smallest accepted {MIN_RADIUS_M:g} m)"
            )
        notes = []
        wl = np.asarray(wl, dtype=float).copy()
        wr = np.asarray(wr, dtype=float).copy()
        for side, w, mask in (("left", wl, kappa > 0), ("right", wr, kappa < 0)):
            limit = FOLD_LIMIT / np.maximum(np.abs(kappa), 1e-12)
            fold = mask & (w > limit)
            if np.any(fold):
                lost = w[fold] - limit[fold]
                if np.any(limit[fold] < 0.5 * w[fold]):
                    i = int(np.flatnonzero(fold)[np.argmax(lost)])
                    raise TrackError(
                        f"{name}: curvature too sharp to represent: |kappa| * w_{side} = "
                        f"{abs(kappa[i]) * w[i]:.2f} at s = {s_grid[i]:.1f} m (the Frenet map folds; at most "
                        f"{FOLD_LIMIT} is accepted and clipping would remove over half the width)"
                    )
                w[fold] = limit[fold]
                notes.append(
                    f"{side} width clipped at {int(fold.sum())} samples (max {lost.max():.2f} m) where "
                    f"|kappa| * w > {FOLD_LIMIT} on the inside of a corner"
                )
        if np.any(wl <= 0) or np.any(wr <= 0):
            raise TrackError(f"{name}: a width became non-positive after smoothing (widths must be positive)")

        normal = np.column_stack([-np.sin(theta), np.cos(theta)])
        centre = np.column_stack([xs, ys])
        zone = bridge_zone(s_grid, wl + wr, bridges, float(length))
        for side, edge in (("left", centre + wl[:, None] * normal), ("right", centre - wr[:, None] * normal)):
            hits = self_intersections(edge)
            hits = hits[~(zone[hits[:, 0]] & zone[hits[:, 1]])]
            if len(hits):
                i, j = hits[0]
                raise TrackError(
                    f"{name}: self-intersecting edges: the {side} edge crosses itself near "
                    f"s = {s_grid[i]:.1f} m and s = {s_grid[j]:.1f} m"
                )
        return cls(
            name=name,
            s_m=s_grid,
            x_m=xs,
            y_m=ys,
            theta_rad=theta,
            kappa_1pm=kappa,
            w_left_m=wl,
            w_right_m=wr,
            length_m=float(length),
            notes=tuple(notes) + tuple(f"bridge: the centreline crosses itself between s = {s_grid[i]:.1f} m and "
                                       f"s = {s_grid[j]:.1f} m" for i, j in bridges),
        )

    # --- geometry ----------------------------------------------------------------------------
    @property
    def step_m(self) -> float:
        """Arc-length step between samples, m."""
        return self.length_m / len(self.s_m)

    @property
    def left_edge(self) -> np.ndarray:
        """(k, 2) left edge polyline, m."""
        return np.column_stack(self.from_frenet(self.s_m, self.w_left_m))

    @property
    def right_edge(self) -> np.ndarray:
        """(k, 2) right edge polyline, m."""
        return np.column_stack(self.from_frenet(self.s_m, -self.w_right_m))

    def wrap(self, s_m):
        """s modulo the lap length, m."""
        return np.mod(np.asarray(s_m, dtype=float), self.length_m)

    def _interp(self, values: np.ndarray, s_m):
        s = self.wrap(s_m)
        return np.interp(s, np.append(self.s_m, self.length_m), np.append(values, values[0]))

    def position(self, s_m):
        """Centreline (X, Y) at arc length s (any real s), m."""
        s = self.wrap(s_m)
        return self._sx(s), self._sy(s)

    def heading(self, s_m):
        """Centreline heading at s, rad (in (-pi, pi])."""
        s = self.wrap(s_m)
        return np.arctan2(self._sy(s, 1), self._sx(s, 1))

    def curvature(self, s_m):
        """Centreline curvature at s, 1/m (positive = left turn)."""
        s = self.wrap(s_m)
        d1x, d1y, d2x, d2y = self._sx(s, 1), self._sy(s, 1), self._sx(s, 2), self._sy(s, 2)
        return (d1x * d2y - d1y * d2x) / np.hypot(d1x, d1y) ** 3

    def frenet_pinch(self) -> tuple[float, float]:
        """(largest kappa w over the lap with w the inside edge's offset, the s where it is, m): how
        near the inside edge comes to the centreline's centre of curvature. The planners' Frenet
        dynamics divide by the metric 1 - n kappa, which is 1 - kappa w at the inside edge: at 0.5
        every error of their curvature model is doubled there, at 1 the frame is singular (widths
        that would fold are clipped by the loader, see ``notes``). On a 0.5 m grid."""
        s = np.arange(0.0, self.length_m, 0.5)
        kappa = self.curvature(s)
        pinch = np.abs(kappa) * np.where(kappa > 0.0, self.width_left(s), self.width_right(s))
        i = int(np.argmax(pinch))
        return float(pinch[i]), float(s[i])

    def width_left(self, s_m):
        """Left width at s, m (linear between samples)."""
        return self._interp(self.w_left_m, s_m)

    def width_right(self, s_m):
        """Right width at s, m (linear between samples)."""
        return self._interp(self.w_right_m, s_m)

    def from_frenet(self, s_m, n_m):
        """(X, Y) of the point at arc length s and left offset n, m (vectorised, periodic in s)."""
        s = self.wrap(s_m)
        n = np.asarray(n_m, dtype=float)
        dx, dy = self._sx(s, 1), self._sy(s, 1)
        norm = np.hypot(dx, dy)
        return self._sx(s) - n * dy / norm, self._sy(s) + n * dx / norm

    def to_frenet(self, X_m, Y_m, s_guess_m=None):
        """(s, n) of ground points, m: s in [0, length_m), n positive to the left (vectorised).

        The nearest centreline sample (or ``s_guess_m``) seeds a Newton solve of
        (P - c(s)) . c'(s) = 0, so the result is the exact foot of the perpendicular.
        """
        X = np.asarray(X_m, dtype=float)
        Y = np.asarray(Y_m, dtype=float)
        shape = np.broadcast(X, Y).shape
        P = np.column_stack([np.broadcast_to(X, shape).ravel(), np.broadcast_to(Y, shape).ravel()])
        if s_guess_m is None:
            _, idx = self._tree.query(P)
            s = self.s_m[idx].astype(float)
        else:
            s = self.wrap(np.broadcast_to(np.asarray(s_guess_m, dtype=float), shape).ravel()).copy()
        for _ in range(8):
            cx, cy = self._sx(s), self._sy(s)
            d1x, d1y, d2x, d2y = self._sx(s, 1), self._sy(s, 1), self._sx(s, 2), self._sy(s, 2)
            ex, ey = P[:, 0] - cx, P[:, 1] - cy
            f = ex * d1x + ey * d1y
            fp = -(d1x * d1x + d1y * d1y) + ex * d2x + ey * d2y
            step = np.where(fp < -1e-9, -f / np.where(fp < -1e-9, fp, -1.0), f)
            step = np.clip(step, -2.0 * self.step_m, 2.0 * self.step_m)
            s = self.wrap(s + step)
            if np.max(np.abs(step)) < 1e-10:
                break
        dx, dy = self._sx(s, 1), self._sy(s, 1)
        norm = np.hypot(dx, dy)
        n = ((P[:, 0] - self._sx(s)) * -dy + (P[:, 1] - self._sy(s)) * dx) / norm
        return s.reshape(shape), n.reshape(shape)


def parse_tum_csv(text: str, name: str = "track", **options) -> Track:
    """Parse TUM racetrack-database CSV text (``x_m,y_m,w_tr_right_m,w_tr_left_m`` rows, '#'
    comments) into a :class:`Track`; any problem raises TrackError naming the line or field."""
    if not isinstance(text, str):
        raise TrackError(f"{name}: track text must be a string")
    rows = []
    for lineno, raw in enumerate(text.splitlines(), start=1):
        line = raw.strip()
        if not line or line.startswith("#"):
            continue
        parts = [p.strip() for p in line.split(",")]
        if len(parts) != 4:
            raise TrackError(
                f"{name}: line {lineno}: wrong column count: expected 4 columns "
                f"(x_m,y_m,w_tr_right_m,w_tr_left_m), got {len(parts)}"
            )
        try:
            rows.append([float(p) for p in parts])
        except ValueError:
            if not rows:  # an uncommented header line
                if all(p.replace("_", "").isalpha() or p.isidentifier() for p in parts):
                    continue
            raise TrackError(f"{name}: line {lineno}: not a number in {line!r}") from None
    if len(rows) < MIN_POINTS:
        raise TrackError(f"{name}: too few points: {len(rows)} rows, need at least {MIN_POINTS}")
    a = np.asarray(rows)
    return Track.from_arrays(a[:, 0], a[:, 1], a[:, 2], a[:, 3], name=name, **options)
