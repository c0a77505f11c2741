"""The viability speed profile v_max(s): the highest speed at each point of the track from which
the corners ahead can still be taken, bounding the planners' speed at every node.

Maximising progress alone over a 3 s horizon lets a plan reach a speed from which a corner just
beyond the horizon cannot be taken; this bound is a feasibility bound, not a reference speed (see
docs/planners.md). Two sources, one array per track sample either way:

- ``"centreline"``: a forward-backward pass on a friction ellipse along the centreline's curvature
  (:func:`viability_speed_profile`). The MPC cuts corners but never carries more speed than the
  centreline allows (Spielberg's centreline QSS lap is 8 % slower than its race line's).
- ``"raceline"``: the speed profile of the minimum-curvature race line (``core.raceline``), mapped
  onto the centreline's arc length: the race line's point at centreline s (its offset n(s)) has
  speed v_line(s), and v_max(s) = v_line(s) on the line. The MPC still chooses its own path; a
  plan that reaches a braking point off the line at the line's speed may not make the corner, so
  beside the line the bound is lowered by :class:`OffsetField` (v_max(s, n), from the line's
  parallel curves). Even so the car leaves the track at a few corners per lap (measured in
  docs/near-limit-laps.md): why "centreline" is still the planners' default.

The race line's QSS on the planner's own limits (the approximation with its margin, at the road's
friction, and the car's straight-line braking) takes a few seconds (the min-curvature QP and the
passes); :func:`raceline_profile` caches it per (track, vehicle, limits) in this process.
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Callable

import numpy as np

from .. import raceline as raceline_module
from .._errors import ParameterError
from .._result_cache import cached_array
from ..raceline import RaceLine, line_geometry, line_half_width, min_curvature_offsets, offset_line
from ..speed_profile import GripLimits
from ..track import Track
from ..vehicle import VehicleParams

VIABILITY_SOURCES = ("raceline", "centreline")
"""Named sources of the viability profile (or pass a RaceLine, or an array per track sample)."""
_CACHE_SIZE = 32
_RACELINES: dict[tuple, RaceLine] = {}


def ellipse_speed_profile(kappa_1pm, ds_m, lateral_mps2: float, braking_mps2: float,
                          accel_mps2: Callable[[float], float] | float, v_max_mps: float,
                          drive_lateral_mps2: float = math.inf) -> np.ndarray:
    """Maximum-speed profile (m/s at each sample, periodic) of a closed line given by its samples'
    curvatures ``kappa_1pm`` (1/m) and the lengths ``ds_m`` (m, a scalar or one per sample) from
    each sample to the next.

    ``lateral_mps2``: lateral acceleration limit, m/s^2; ``braking_mps2``: straight-line braking
    (positive), m/s^2; ``accel_mps2``: drive limit, m/s^2, a constant or a function of the speed in
    m/s; ``v_max_mps``: cap, m/s.

    The classic forward-backward pass on a friction ellipse with semi-axes (a_lon, a_lat):
    1. curvature limit v <= sqrt(a_lat / |kappa|) (and ``v_max_mps``);
    2. backward pass (braking into each corner), run twice round the lap so that it is periodic:
       v_i^2 <= v_{i+1}^2 + 2 ds a_brake sqrt(1 - (v_{i+1}^2 |kappa_i| / a_lat)^2), i.e. only the
       longitudinal grip left over by the cornering at that point brakes the car;
    3. forward pass (accelerating out of them) likewise with a_accel(v) (drive-limited), on the
       traction ellipse of ``drive_lateral_mps2`` where one is given (``speed_profile.GripLimits``;
       no drive beyond it).
    From any speed at or below this profile the corners ahead can still be taken with these limits
    (straight-line braking ``braking_mps2`` is the most the car can do); above it they cannot.
    """
    kappa = np.abs(np.asarray(kappa_1pm, float))
    v = np.minimum(np.sqrt(lateral_mps2 / np.maximum(kappa, 1e-9)), v_max_mps)
    k = len(v)
    ds = np.broadcast_to(np.asarray(ds_m, float), (k,))
    accel = accel_mps2 if callable(accel_mps2) else (lambda _v, a=float(accel_mps2): a)

    def share(vv, kap, limit=lateral_mps2):  # fraction of the longitudinal grip left while cornering
        return math.sqrt(max(0.0, 1.0 - (vv * vv * kap / limit) ** 2))

    drive_limit = min(lateral_mps2, drive_lateral_mps2)

    for _ in range(2):
        for i in range(k - 1, -1, -1):
            vn = v[(i + 1) % k]
            v[i] = min(v[i], math.sqrt(vn * vn + 2.0 * braking_mps2 * share(vn, kappa[i]) * ds[i]))
    for _ in range(2):
        for i in range(k):
            vp = v[i - 1]
            a = max(float(accel(vp)), 0.0) * share(vp, kappa[i], drive_limit)
            v[i] = min(v[i], math.sqrt(vp * vp + 2.0 * a * ds[i - 1]))
    return v


def viability_speed_profile(track: Track, lateral_mps2: float, braking_mps2: float,
                            accel_mps2: Callable[[float], float] | float, v_max_mps: float,
                            drive_lateral_mps2: float = math.inf) -> np.ndarray:
    """The centreline's maximum-speed profile v_max(s) (m/s at each track sample, periodic): the
    :func:`ellipse_speed_profile` of the centreline's curvature at the track's step."""
    return ellipse_speed_profile(track.kappa_1pm, track.step_m, lateral_mps2, braking_mps2, accel_mps2, v_max_mps,
                                 drive_lateral_mps2)


def line_speed_on_track(track: Track, line: RaceLine) -> np.ndarray:
    """A race line's speed at each of the track's samples, m/s: its point at centreline s has
    speed v(s) (periodic linear interpolation in the centreline arc length where the line was
    sampled on another grid)."""
    s_line = np.asarray(line.track_s_m, dtype=float)
    v_line = np.asarray(line.v_mps, dtype=float)
    if s_line.shape == track.s_m.shape and np.allclose(s_line, track.s_m, atol=1e-6):
        return v_line.copy()
    L = track.length_m
    order = np.argsort(np.mod(s_line, L))
    s_sorted, v_sorted = np.mod(s_line, L)[order], v_line[order]
    return np.interp(track.s_m, np.r_[s_sorted - L, s_sorted, s_sorted + L], np.r_[v_sorted, v_sorted, v_sorted])


def _track_key(track: Track) -> tuple:
    """What identifies a track's geometry (its name, length and a digest of its arrays)."""
    digest = hashlib.sha1()
    for arr in (track.s_m, track.x_m, track.y_m, track.w_left_m, track.w_right_m):
        digest.update(np.ascontiguousarray(arr, dtype=float).tobytes())
    return track.name, round(float(track.length_m), 6), digest.hexdigest()


def _cached(key: tuple, make: Callable):
    """``make()`` once per ``key`` in this process (a small dict, oldest entry dropped first)."""
    if key not in _RACELINES:
        if len(_RACELINES) >= _CACHE_SIZE:
            _RACELINES.pop(next(iter(_RACELINES)))
        _RACELINES[key] = make()
    return _RACELINES[key]


def min_curvature_n(track: Track, vehicle: VehicleParams) -> np.ndarray:
    """Offsets (m, per track sample) of the minimum-curvature line for ``vehicle`` (its width plus
    ``core.raceline.MARGIN_M`` from each edge), cached in this process and on disk
    (``core._result_cache``): the QP takes a few seconds, and every drive on a race line needs it."""
    half_width_m = float(line_half_width(vehicle))
    key = ("offsets", _track_key(track), half_width_m)

    def solve() -> np.ndarray:
        return cached_array("racelines", repr(key).encode(), raceline_module,
                            lambda: min_curvature_offsets(track, half_width_m)[0])

    return _cached(key, solve)


def raceline_profile(track: Track, vehicle: VehicleParams, limits: GripLimits) -> RaceLine:
    """The minimum-curvature line of ``track`` for ``vehicle`` with its QSS profile under ``limits``
    (``core.speed_profile``: the convex approximation and the car's braking), cached per (track
    geometry, vehicle, limits) in this process."""
    key = ("qss", _track_key(track), vehicle, limits)
    return _cached(key, lambda: offset_line(track, min_curvature_n(track, vehicle), limits, "mincurv"))


def ellipse_raceline(track: Track, vehicle: VehicleParams, lateral_mps2: float, braking_mps2: float,
                     accel_mps2: float, v_max_mps: float, mu: float) -> RaceLine:
    """The minimum-curvature line with the :func:`ellipse_speed_profile` of its own curvature (for a
    planner whose limits are a friction ellipse, not the convex approximation: the kinematic
    bicycle), cached; ``mu`` is only recorded on the line."""
    key = ("ellipse", _track_key(track), vehicle, lateral_mps2, braking_mps2, accel_mps2, v_max_mps, mu)

    def make() -> RaceLine:
        n = min_curvature_n(track, vehicle)
        x, y = track.from_frenet(track.s_m, n)
        s, psi, kappa, length = line_geometry(x, y)
        ds = np.diff(np.append(s, length))
        v = ellipse_speed_profile(kappa, ds, lateral_mps2, braking_mps2, accel_mps2, v_max_mps)
        v_next = np.roll(v, -1)
        return RaceLine(track_s_m=np.asarray(track.s_m, dtype=float), n_m=n, s_m=s, x_m=np.asarray(x),
                        y_m=np.asarray(y), psi_rad=psi, kappa_1pm=kappa, v_mps=v, ax_mps2=(v_next**2 - v**2) / (2 * ds),
                        ay_mps2=v * v * kappa, length_m=length, lap_time_s=float(np.sum(2 * ds / (v + v_next))),
                        method="mincurv", mu=mu, info={"speed_profile": "friction ellipse"})

    return _cached(key, make)


def profile_from(track: Track, source, line_of: Callable[[], RaceLine],
                 centreline_of: Callable[[], np.ndarray]) -> tuple[np.ndarray, RaceLine | None]:
    """(v_max per track sample in m/s, the race line it came from or None) for a viability
    ``source``: "raceline" (``line_of()``), "centreline" (``centreline_of()``), a :class:`RaceLine`
    (its speed mapped onto the track) or an array of speeds per track sample (m/s)."""
    if isinstance(source, str):
        if source == "centreline":
            return np.asarray(centreline_of(), dtype=float), None
        if source == "raceline":
            line = line_of()
            return line_speed_on_track(track, line), line
        raise ParameterError("viability", f"must be one of {', '.join(VIABILITY_SOURCES)}, a RaceLine or "
                                          f"an array of speeds per track sample, got {source!r}")
    if isinstance(source, RaceLine):
        return line_speed_on_track(track, source), source
    v = np.asarray(source, dtype=float)
    if v.shape != track.s_m.shape or not np.all(np.isfinite(v)) or np.any(v <= 0.0) or np.any(v > 150.0):
        raise ParameterError("viability", f"an array must hold one speed in (0, 150] m/s per track sample "
                                          f"({len(track.s_m)}), got shape {v.shape}")
    return v.copy(), None


def periodic_speed(track: Track, profile_mps: np.ndarray, s_m):
    """``profile_mps`` (one value per track sample, m/s) interpolated at arc lengths ``s_m`` (m,
    any lap: the profile is periodic)."""
    L = track.length_m
    return np.interp(np.mod(s_m, L), np.append(track.s_m, L), np.append(profile_mps, profile_mps[0]))


OFFSET_STEP_M = 1.0
"""Spacing of the offsets from the race line at which :class:`OffsetField` holds a profile, m."""


class OffsetField:
    """v_max(s, n): the race line's speed, lowered off the line by what a parallel curve of the
    line through (s, n) allows, m/s.

    A plan that reaches a braking point beside the line at the line's speed may not make the
    corner: on the inside of a corner the path is tighter, kappa / (1 - delta kappa) at an offset
    delta from the line (positive to the left). For each offset on a grid the friction-ellipse
    profile (:func:`ellipse_speed_profile`) of the line's parallel curve at that offset is
    computed; the field is the line's own QSS speed times the ratio of that profile to the one at
    delta = 0. A car |delta| beside the line on either side gets the lower of the two curves at
    -+|delta| (the inside one, where there is a corner): the outside curve is wider, but it may
    leave the track later, and a car that has to rejoin the line from the outside turns tighter
    than the line does. The ratio is then made non-increasing away from the line. On the line the
    field is the line's speed exactly; beside it, it falls with how much tighter the corners ahead
    are from there.
    """

    def __init__(self, track: Track, line: RaceLine, v_line_mps: np.ndarray, lateral_mps2: float,
                 braking_mps2: float, accel_mps2, v_max_mps: float, drive_lateral_mps2: float = math.inf):
        self.track = track
        self.n_line_m = np.asarray(line.n_m, dtype=float)
        span = float(np.max(track.w_left_m + track.w_right_m))
        self.deltas_m = np.arange(-np.ceil(span), np.ceil(span) + 0.5 * OFFSET_STEP_M, OFFSET_STEP_M)
        kappa = np.asarray(line.kappa_1pm, dtype=float)
        ds = np.diff(np.append(np.asarray(line.s_m, dtype=float), line.length_m))
        profiles = []
        for delta in self.deltas_m:
            stretch = np.maximum(1.0 - delta * kappa, 0.05)  # a parallel curve folds where it reaches 0
            profiles.append(ellipse_speed_profile(kappa / stretch, ds * stretch, lateral_mps2, braking_mps2,
                                                  accel_mps2, v_max_mps, drive_lateral_mps2))
        P = np.array(profiles)  # (n_delta, k)
        j0 = int(np.argmin(np.abs(self.deltas_m)))
        ratio = np.minimum(P / P[j0], 1.0)
        ratio = np.minimum(ratio, ratio[::-1])  # either side gets the tighter (inside) curve's speed
        ratio[j0:] = np.minimum.accumulate(ratio[j0:], axis=0)
        ratio[: j0 + 1] = np.minimum.accumulate(ratio[: j0 + 1][::-1], axis=0)[::-1]
        self.v_mps = np.asarray(v_line_mps, dtype=float)[None, :] * ratio
        """(n_delta, k) speeds, m/s, at offsets ``deltas_m`` from the line and track samples."""

    def __call__(self, s_m, n_m):
        """v_max at arc lengths ``s_m`` and offsets ``n_m`` from the centreline (m; arrays broadcast), m/s."""
        s = np.mod(np.asarray(s_m, dtype=float), self.track.length_m)
        k = len(self.track.s_m)
        pos = s / self.track.step_m
        i0 = np.floor(pos).astype(int) % k
        fs = pos - np.floor(pos)
        i1 = (i0 + 1) % k
        n_line = (1.0 - fs) * self.n_line_m[i0] + fs * self.n_line_m[i1]
        q = (np.asarray(n_m, dtype=float) - n_line - self.deltas_m[0]) / OFFSET_STEP_M
        q = np.clip(q, 0.0, len(self.deltas_m) - 1.000001)
        j0 = np.floor(q).astype(int)
        fq = q - j0
        V = self.v_mps
        at_i0 = (1.0 - fq) * V[j0, i0] + fq * V[j0 + 1, i0]
        at_i1 = (1.0 - fq) * V[j0, i1] + fq * V[j0 + 1, i1]
        return (1.0 - fs) * at_i0 + fs * at_i1
