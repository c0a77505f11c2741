"""The viability speed profile v_max(s): the highest speed at each point of the track from which
the corners ahead can still be taken, bounding the planners' speed at every node.

Maximising progress alone over a 3 s horizon lets a plan reach a speed from which a corner just
beyond the horizon cannot be taken; this bound is a feasibility bound, not a reference speed (see
docs/planners.md). It is a plain function of the track and the limits so that another profile
(a race line's, a measured one) can replace it by an array.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from ..track import Track


def viability_speed_profile(track: Track, lateral_mps2: float, braking_mps2: float,
                            accel_mps2: Callable[[float], float] | float, v_max_mps: float) -> np.ndarray:
    """Maximum-speed profile v_max(s) of the centreline (m/s at each track sample, periodic).

    ``lateral_mps2``: lateral acceleration limit, m/s^2; ``braking_mps2``: straight-line braking
    (positive), m/s^2; ``accel_mps2``: drive limit, m/s^2, a constant or a function of the speed in
    m/s; ``v_max_mps``: cap, m/s.

    The classic forward-backward pass on a friction ellipse with semi-axes (a_lon, a_lat):
    1. curvature limit v <= sqrt(a_lat / |kappa|) (and ``v_max_mps``);
    2. backward pass (braking into each corner), run twice round the lap so that it is periodic:
       v_i^2 <= v_{i+1}^2 + 2 ds a_brake sqrt(1 - (v_{i+1}^2 |kappa_i| / a_lat)^2), i.e. only the
       longitudinal grip left over by the cornering at that point brakes the car;
    3. forward pass (accelerating out of them) likewise with a_accel(v) (drive-limited).
    From any speed at or below this profile the corners ahead can still be taken with these limits
    (straight-line braking ``braking_mps2`` is the most the car can do); above it they cannot.
    """
    kappa = np.abs(np.asarray(track.kappa_1pm, float))
    v = np.minimum(np.sqrt(lateral_mps2 / np.maximum(kappa, 1e-9)), v_max_mps)
    ds = track.step_m
    k = len(v)
    accel = accel_mps2 if callable(accel_mps2) else (lambda _v, a=float(accel_mps2): a)

    def share(vv, kap):  # fraction of the longitudinal grip left while cornering
        return math.sqrt(max(0.0, 1.0 - (vv * vv * kap / lateral_mps2) ** 2))

    for _ in range(2):
        for i in range(k - 1, -1, -1):
            vn = v[(i + 1) % k]
            v[i] = min(v[i], math.sqrt(vn * vn + 2.0 * braking_mps2 * share(vn, kappa[i]) * ds))
    for _ in range(2):
        for i in range(k):
            vp = v[i - 1]
            a = max(float(accel(vp)), 0.0) * share(vp, kappa[i])
            v[i] = min(v[i], math.sqrt(vp * vp + 2.0 * a * ds))
    return v


def periodic_speed(track: Track, profile_mps: np.ndarray, s_m):
    """``profile_mps`` (one value per track sample, m/s) interpolated at arc lengths ``s_m`` (m,
    any lap: the profile is periodic)."""
    L = track.length_m
    return np.interp(np.mod(s_m, L), np.append(track.s_m, L), np.append(profile_mps, profile_mps[0]))
