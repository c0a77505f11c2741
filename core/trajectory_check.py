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
- ``ax_min``, ``ax_max``: a_X^min(v) <= a_x <= a_X^max(v) at the local speed held inside the
  approximation's fitted range ``v_range_mps`` (the polynomials are fits over it: the paper's a_X^min
  quadratic extrapolated to 61 m/s allows 7.4 m/s^2 of braking where the car braked 7.9 m/s^2 in
  our own closed-loop replay, Spielberg s = 1031 m; the QSS profile and the planners evaluate them
  unclamped, which is stricter there), u = max(a_x, 0) / a_X^max and max(-a_x, 0) / -a_X^min;
- ``polytope[i]``: row i of A a <= b, u = max(A_i . a, 0) / b_i;
- ``braking``: the car's straight-line braking, combined with cornering on an ellipse as in the
  QSS profile: (a_x / B(v))^2 + (a_y / beta)^2 <= 1 while braking (a_x < 0), u = 0 otherwise.
  B(v) = ``core.tracking.braking_capability`` (tires and brake torques, 7.3 m/s^2 for the berline,
  short of the envelope's a_X^min, which the car reaches only while steering) plus the deceleration
  aerodynamic drag and rolling resistance add at that speed (the asked a_x is the whole car's);
- ``drive``: the car's straight-line drive at speed, a_x <= a_0 - k v^2
  (``core.tracking_calibration.straight_line_drive`` at the road's mu: drive torque or traction
  less rolling resistance and air drag), u = max(a_x, 0) / (a_0 - k v^2). The approximation's
  a_X^max is held at its fitted range's top above it (the paper's 3.94 m/s^2 from 40 m/s); the
  berline gives 2.9 at 70 m/s.

The approximation is taken at the road's friction with ``ConvexApproximation.at_friction(mu)``,
the one friction rule of nearlimits. Optionally each point is also compared with the convex hull
of sampled envelopes (Algorithm 1) at its speed bin and mu: u = max_i n_i . a / -d_i
over the hull's facets n . a + d <= 0 (the gauge of the hull, which contains 0). The cloud of a bin
is the paper's complete set: the union over initial lateral speeds v_y0 = -0.2 ... 0.2 v_x (a turning
car has side slip; see HULL_VY_SHARES). Clouds are sampled once per (vehicle, bin, mu, samples,
seed) and kept in this process.

The trajectory itself (points, smoothing, curvature) is :mod:`core.trajectory_path`.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ._errors import NearLimitsError, ParameterError, check_mu
from .approximation import ConvexApproximation
from .tracking import braking_capability
from .tracking_calibration import straight_line_drive
from .trajectory_path import (
    MAX_GAP_M,
    MAX_SPEED_MPS,
    MIN_POINTS,
    SMOOTHING_M,
    Trajectory,
    check_points,
    derivative_along,
    run_indices,
    runs_over,
)
from .vehicle import GRAVITY_MPS2, VehicleParams

HULL_BIN_MPS = 5.0
"""Width of the speed bins at which envelopes are sampled for the hull comparison, m/s."""
HULL_VY_SHARES = (-0.2, -0.1, 0.0, 0.1, 0.2)
"""Initial lateral speeds of the hull's samples, as shares of v_x (the complete set of Fig. 6). From
v_y0 = 0 alone (no side slip, no yaw rate) a lateral acceleration comes only with a matching yaw
acceleration: a steady 4.5 m/s^2 turn at 12.5 m/s used 11 x that hull, 0.50 x the union's."""
_HULL_CACHE: dict = {}


def constraint_names(approximation: ConvexApproximation) -> tuple[str, ...]:
    """Names of the usage columns, in order: ellipse, ax_min, ax_max, polytope[i]..., braking, drive."""
    return ("ellipse", "ax_min", "ax_max", *(f"polytope[{i}]" for i in range(len(approximation.b))), "braking",
            "drive")


def resistance_mps2(vehicle: VehicleParams, v_mps) -> np.ndarray:
    """Deceleration of aerodynamic drag and rolling resistance at speed v, m/s^2 (positive)."""
    v = np.asarray(v_mps, dtype=float)
    drag = 0.5 * vehicle.air_density_kgpm3 * vehicle.drag_area_m2 * v * v / vehicle.mass_kg
    return drag + vehicle.tire.qsy1 * GRAVITY_MPS2


def usage_matrix(
    accel, v_mps, approximation: ConvexApproximation, braking_mps2: float, vehicle: VehicleParams
) -> np.ndarray:
    """(n, C) usage of each constraint (see the module doc) by accelerations (n, 3) at speeds v (m/s).

    ``approximation`` must already be at the road's friction (its ``mu``, at which the car's drive
    is taken too); ``braking_mps2``: the car's straight-line braking from tires and brakes at that
    friction, m/s^2 (positive).
    """
    a = np.asarray(accel, dtype=float).reshape(-1, 3)
    v = np.broadcast_to(np.asarray(v_mps, dtype=float), a.shape[:1])
    ap = approximation
    ax, ay = a[:, 0], a[:, 1]
    v_fit = np.clip(v, *ap.v_range_mps)  # the a_X polynomials are fits over v_range_mps only
    hi = np.maximum(ap.ax_max(v_fit), 1e-6)  # signs guarded: a custom fit may cross zero
    lo = np.minimum(ap.ax_min(v_fit), -1e-6)
    cols = [np.hypot(ax / ap.alpha_mps2, ay / ap.beta_mps2), np.maximum(-ax, 0.0) / -lo, np.maximum(ax, 0.0) / hi]
    rows = a @ np.asarray(ap.A).T / np.asarray(ap.b)
    cols.extend(np.maximum(rows, 0.0).T)
    brake = braking_mps2 + resistance_mps2(vehicle, v)
    cols.append(np.where(ax < 0.0, np.hypot(ax / brake, ay / ap.beta_mps2), 0.0))
    a0, k = straight_line_drive(vehicle, ap.mu)
    drive = np.maximum(a0 - k * v * v, 1e-6)  # beyond the car's top speed any drive is too much
    cols.append(np.maximum(ax, 0.0) / drive)
    return np.column_stack(cols)


def hull_of(vehicle: VehicleParams, vx_mps: float, mu: float, n_samples: int, seed: int):
    """Facet equations (m, 4) of the convex hull of the complete sampled set at (vx, mu), cached: the
    union of n_samples / 5 samples from each v_y0 in HULL_VY_SHARES x vx (the paper's complete set)."""
    from .envelope import sample_envelope

    key = (vehicle, round(float(vx_mps), 6), round(float(mu), 6), int(n_samples), int(seed))
    if key not in _HULL_CACHE:
        each = max(int(n_samples) // len(HULL_VY_SHARES), 10)
        cloud = np.concatenate(
            [sample_envelope(vehicle, vx_mps, f * vx_mps, mu, n_samples=each, seed=seed).accel for f in HULL_VY_SHARES]
        )
        try:
            eq = ConvexHull(cloud).equations
        except QhullError as exc:
            raise NearLimitsError(
                f"the envelope at {vx_mps:g} m/s spans no volume: {str(exc).splitlines()[0]}"
            ) from None
        if np.any(eq[:, 3] >= -1e-9):
            raise NearLimitsError(
                f"the sampled envelope at {vx_mps:g} m/s, mu {mu:g} does not contain zero acceleration"
            )
        _HULL_CACHE[key] = eq
    return _HULL_CACHE[key]


def hull_usage(accel, v_mps, vehicle: VehicleParams, mu: float, n_samples: int = 5000, seed: int = 0):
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


def segments(traj: Trajectory, usage: np.ndarray, names, worst: np.ndarray, threshold: float = 1.0) -> list[dict]:
    """The pieces of ``traj`` where ``usage`` exceeds ``threshold``: start/end arc length (m), length (m),
    share of the lap (of length_m), peak usage, its arc length and the constraint named there."""
    w = traj.point_length_m
    out = []
    for first, last in runs_over(usage > threshold, traj.closed):
        idx = run_indices(first, last, len(traj))
        k = int(idx[np.argmax(usage[idx])])
        length = float(np.sum(w[idx]))
        out.append(
            {
                "start_s_m": float(traj.s_m[first]),
                "end_s_m": float(traj.s_m[last]),
                "length_m": length,
                "share": length / traj.length_m,
                "peak_usage": float(usage[k]),
                "peak_s_m": float(traj.s_m[k]),
                "constraint": str(names[int(worst[k])]),
            }
        )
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


def fast_check(
    traj: Trajectory,
    vehicle: VehicleParams,
    approximation: ConvexApproximation,
    mu: float = 1.0,
    hull: bool = False,
    hull_samples: int = 5000,
    seed: int = 0,
) -> FastCheck:
    """Usage of every constraint at every point of ``traj`` (see the module doc); ``hull``: also the
    sampled envelope's hull (costs one envelope sampling per new speed bin)."""
    if not isinstance(traj, Trajectory):
        raise ParameterError("trajectory", f"must be a Trajectory, got {type(traj).__name__}")
    if not isinstance(vehicle, VehicleParams):
        raise ParameterError("vehicle", f"must be a VehicleParams, got {type(vehicle).__name__}")
    if not isinstance(approximation, ConvexApproximation):
        raise ParameterError("approximation", f"must be a ConvexApproximation, got {type(approximation).__name__}")
    mu = check_mu(mu)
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
    return FastCheck(
        accel=accel,
        usage_by_constraint=mat,
        names=names,
        usage=usage,
        worst=worst,
        segments=segments(traj, usage, names, worst),
        braking_mps2=brake,
        mu=mu,
        hull_usage=hu,
        hull_bins_mps=tuple(bins),
    )


__all__ = [
    "Trajectory",
    "FastCheck",
    "fast_check",
    "check_points",
    "usage_matrix",
    "constraint_names",
    "hull_usage",
    "segments",
    "runs_over",
    "run_indices",
    "resistance_mps2",
    "derivative_along",
    "MIN_POINTS",
    "MAX_SPEED_MPS",
    "MAX_GAP_M",
    "SMOOTHING_M",
]
