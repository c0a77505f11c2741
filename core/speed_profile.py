"""Quasi-steady-state (QSS) speed profile of any closed line on the paper's convex approximation.

The car is a point following the line at speed v(s) with its heading on the line (no side slip):
tangential acceleration a_x = v dv/ds, normal acceleration a_y = v^2 kappa, yaw rate v kappa and
yaw acceleration a_psi = d(v kappa)/dt = a_x kappa + v^2 dkappa/ds, of which the polytope sees
the transient part v^2 dkappa/ds. The a_x kappa part (|a_x| kappa, at most ~0.5 rad/s^2 against
b = 5.6-9.8) is left out: evaluated at a segment's start it makes the forward pass unstable where
a yaw row binds (on a circle the row 1.1 a_y + a_x kappa <= b gives a_x <= (b - 1.1 a_y) / kappa,
and at 1 m steps v^2 overshoots the steady speed by -1.2 times its last error each step: the
profile came out oscillating by 0.1 % round the steady speed). At each point the feasible a_x
form an interval [lo(v), hi(v)], the intersection of (all of them the approximation's, plus one
car limit):

    (a_x / alpha)^2 + (a_y / beta)^2 <= 1                 the ellipse
    a_X^min(v) <= a_x <= a_X^max(v)                        the speed-dependent bounds (drive)
    a_x <= a_0 - k v^2                                     the car's straight-line drive at speed
                                                           (with ``drive_curve``)
    A [a_x, a_y, a_psi] <= b                               the polytope, a_psi = v^2 dkappa/ds
    a_x >= -B sqrt(1 - (a_y / beta)^2)                     straight-line braking B of the car,
                                                           combined with cornering on an ellipse
    a_x |a_x| <= a_X^max(v)^2 (1 - (a_y / a_d)^2)          the drive left while cornering (only
                                                           with ``drive_lateral_mps2`` = a_d)
B is ``core.tracking.braking_capability`` (7.3 m/s^2 for the berline: the brakes' torque, not the
envelope's a_X^min, which the car reaches only while steering); a_0 - k v^2 is
``core.tracking_calibration.straight_line_drive``, the drive torque less rolling resistance and air
drag: the approximation's a_X^max(v) is fitted over its speed range (the paper's 5-40 m/s) and
does not know where the car's drag takes over (the paper's 3.7 m/s^2 at 70 m/s, the berline's
2.9). Wherever a_X^max(v) appears below (the traction ellipse too) it is the lower of the two
(:func:`smooth_min`).
The polynomials are evaluated at the local speed as they are (no clamp to their fitted range: the
same smooth functions as in the minimum-time OCP, so a QSS profile is a feasible point of it).

Discretisation: samples i at arc lengths s_i of the line (closed, the last joins the first), the
acceleration a_x constant on each segment i -> i+1 and constrained at the segment's START speed
and curvature (the paper's v_x0 convention): v_{i+1}^2 = v_i^2 + 2 a_x,i ds_i with
lo_i(v_i) <= a_x,i <= hi_i(v_i). The lateral limit v <= v_lat,i (the largest speed at which the
interval is not empty) comes from a vectorised bisection; then backward (braking) and forward
(drive) passes repeat round the lap until the profile no longer changes (to 1e-9 m/s), so the
profile is exactly periodic at the closing point. Lap time: sum of 2 ds_i / (v_i + v_{i+1}),
exact for constant acceleration on each segment.

Friction: :func:`grip_limits` builds the limits for a road friction mu with the project's one rule,
``ConvexApproximation.at_friction`` (every bound scaled by mu), and the car's braking at that mu.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ._errors import ParameterError, check_mu, check_number
from .approximation import ConvexApproximation
from .tracking import braking_capability
from .tracking_calibration import straight_line_drive
from .vehicle import VehicleParams

DRIVE_BLEND_MPS2 = 0.02
"""Width of :func:`smooth_min` where a_X^max(v) and the car's drive a_0 - k v^2 meet, m/s^2."""
V_MIN_MPS = 1.0
"""Lowest speed the profile may take, m/s (a QSS profile needs v > 0 everywhere)."""
CLOSURE_TOL_MPS = 1e-9
"""The passes repeat until no speed changes by more than this, m/s."""


@dataclasses.dataclass(frozen=True)
class GripLimits:
    """The limits a speed profile (and the minimum-time OCP) obeys: the approximation for the
    road's friction (already scaled), the car's straight-line braking and a top speed."""

    approximation: ConvexApproximation
    braking_mps2: float
    """Straight-line braking capability B of the car on this road, m/s^2 (positive)."""
    v_max_mps: float = 90.0
    """Top speed of the profile, m/s."""
    drive_lateral_mps2: float = math.inf
    """Lateral acceleration at which the car has no drive left, m/s^2 (the traction ellipse
    a_x|a_x| <= a_X^max(v)^2 (1 - (a_y / this)^2), ``core.tracking.cornering_drive_limit``);
    inf: the approximation alone, as in the paper."""
    drive_curve: tuple[float, float] | None = None
    """The car's straight-line drive at speed v, a_0 - k v^2 m/s^2, as (a_0 in m/s^2, k in 1/m)
    (``core.tracking_calibration.straight_line_drive``); None: the approximation's a_X^max(v) alone."""

    def __post_init__(self) -> None:
        if not isinstance(self.approximation, ConvexApproximation):
            raise ParameterError("approximation",
                                 f"must be a ConvexApproximation, got {type(self.approximation).__name__}")
        check_number("braking_mps2", self.braking_mps2, 0.1, 50.0, "m/s^2")
        check_number("v_max_mps", self.v_max_mps, 2.0, 150.0, "m/s")
        if not math.isinf(self.drive_lateral_mps2):
            check_number("drive_lateral_mps2", self.drive_lateral_mps2, 0.1, 50.0, "m/s^2")
        if self.drive_curve is not None:
            if len(self.drive_curve) != 2:
                raise ParameterError("drive_curve", f"must be (a_0 m/s^2, k 1/m), got {self.drive_curve!r}")
            a0, k = (float(x) for x in self.drive_curve)
            check_number("drive_curve a_0", a0, 0.05, 50.0, "m/s^2")
            check_number("drive_curve k", k, 0.0, 0.1, "1/m")
            object.__setattr__(self, "drive_curve", (a0, k))

    def ax_max(self, v_mps, sqrt=np.sqrt):
        """a_X^max at speed v (m/s), m/s^2: the approximation's, capped by the car's straight-line
        drive where ``drive_curve`` is given (:func:`smooth_min`). Floats and numpy arrays, or CasADi
        symbols with ``sqrt=ca.sqrt`` (the minimum-time OCP's row)."""
        top = self.approximation.ax_max(v_mps)
        if self.drive_curve is None:
            return top
        a0, k = self.drive_curve
        return smooth_min(top, a0 - k * v_mps * v_mps, sqrt=sqrt)


def smooth_min(a, b, width=DRIVE_BLEND_MPS2, sqrt=np.sqrt):
    """(a + b)/2 - sqrt(((a - b)/2)^2 + width^2): within ``width`` below min(a, b), smooth. The drive
    bound is the lower of the approximation's a_X^max(v) and the car's a_0 - k v^2, and the two
    curves meet at a shallow angle (about 43 m/s for the berline, 0.95 x the paper's polynomial):
    as two rows of an NLP they are both active and nearly dependent there, which cost the
    interior-point solvers iterations; as this one smooth row they are not. ``sqrt``: np.sqrt,
    math.sqrt or ca.sqrt, so the QSS profile, the minimum-time OCP and the planners' NLP evaluate
    the same function."""
    half = 0.5 * (a - b)
    return 0.5 * (a + b) - sqrt(half * half + width * width)


def grip_limits(approximation: ConvexApproximation, vehicle: VehicleParams, mu: float | None = None,
                v_max_mps: float = 90.0, drive_lateral_mps2: float = math.inf, drive_curve: bool = True) -> GripLimits:
    """The limits of ``vehicle`` on a road of friction ``mu`` (default: the approximation's own):
    the approximation scaled by ``at_friction(mu)``, the straight-line braking and (``drive_curve``;
    False: the approximation alone, as in the paper) drive at that mu (``drive_lateral_mps2``: see
    :class:`GripLimits`)."""
    if not isinstance(vehicle, VehicleParams):
        raise ParameterError("vehicle", f"must be a VehicleParams, got {type(vehicle).__name__}")
    if not isinstance(approximation, ConvexApproximation):
        raise ParameterError("approximation", f"must be a ConvexApproximation, got {type(approximation).__name__}")
    mu = approximation.mu if mu is None else check_mu(mu)
    return GripLimits(approximation.at_friction(mu), braking_capability(vehicle, mu), v_max_mps, drive_lateral_mps2,
                      straight_line_drive(vehicle, mu) if drive_curve else None)


def traction_bound(ax_max_mps2, ay_mps2, drive_lateral_mps2: float):
    """Highest a_x (m/s^2) on the traction ellipse a_x|a_x| <= a_X^max^2 (1 - (a_y / a_d)^2):
    a_X^max sqrt(1 - r^2) below a_d = ``drive_lateral_mps2``, and beyond it a deceleration (the
    tires' drag once no drive is left), -a_X^max sqrt(r^2 - 1), r = a_y / a_d."""
    q = 1.0 - (np.asarray(ay_mps2, dtype=float) / drive_lateral_mps2) ** 2
    return np.asarray(ax_max_mps2, dtype=float) * np.sign(q) * np.sqrt(np.abs(q))


def ax_interval(limits: GripLimits, v_mps, kappa_1pm, dkappa_1pm2):
    """Feasible tangential acceleration [lo, hi] (m/s^2, numpy arrays; lo > hi where none is) at
    speed v on a line of curvature kappa and curvature slope dkappa/ds (see the module doc)."""
    a = limits.approximation
    v = np.asarray(v_mps, dtype=float)
    kap = np.asarray(kappa_1pm, dtype=float)
    dkap = np.asarray(dkappa_1pm2, dtype=float)
    ay = v * v * kap
    r2 = 1.0 - (ay / a.beta_mps2) ** 2
    root = np.sqrt(np.maximum(r2, 0.0))
    lo = np.maximum(np.maximum(-a.alpha_mps2 * root, -limits.braking_mps2 * root), a.ax_min(v))
    top = limits.ax_max(v)
    hi = np.minimum(a.alpha_mps2 * root, top)
    if not math.isinf(limits.drive_lateral_mps2):
        hi = np.minimum(hi, traction_bound(top, ay, limits.drive_lateral_mps2))
    for (c0, c1, c2), bi in zip(a.A, a.b, strict=True):
        coef = np.full_like(kap, c0)  # row . (a_x, a_y, v^2 dkappa) <= b (a_x kappa left out: module doc)
        rhs = bi - c1 * ay - c2 * v * v * dkap
        safe = np.where(np.abs(coef) > 1e-12, coef, 1.0)
        bound = rhs / safe
        hi = np.where(coef > 1e-12, np.minimum(hi, bound), hi)
        lo = np.where(coef < -1e-12, np.maximum(lo, bound), lo)
        lo = np.where((np.abs(coef) <= 1e-12) & (rhs < 0.0), np.inf, lo)  # row violated whatever a_x
    lo = np.where(r2 < 0.0, np.inf, lo)
    return lo, hi


@dataclasses.dataclass(frozen=True, eq=False)
class SpeedProfile:
    """A QSS speed profile on a closed line: arrays per sample of the line (last joins first)."""

    s_m: np.ndarray
    """Arc length of the samples along the line, m."""
    v_mps: np.ndarray
    """Speed, m/s."""
    ax_mps2: np.ndarray
    """Tangential acceleration, m/s^2, constant from sample i to i+1 (the last to the first)."""
    ay_mps2: np.ndarray
    """Normal (lateral) acceleration v^2 kappa at the sample, m/s^2 (positive to the left)."""
    v_lateral_mps: np.ndarray
    """Lateral speed limit of each sample (before the braking and drive passes), m/s."""
    lap_time_s: float
    """Time of one lap at this profile, s."""
    length_m: float
    """Length of the closed line, m."""
    passes: int = 0
    """Backward-forward pass pairs run until the profile was periodic."""


def lateral_speed_limit(limits: GripLimits, kappa_1pm, dkappa_1pm2, iterations: int = 60) -> np.ndarray:
    """Largest speed at which each point's a_x interval is not empty, m/s (bisection, vectorised;
    the constraints tighten monotonically with speed as |a_y| = v^2 |kappa| grows)."""
    kap = np.asarray(kappa_1pm, dtype=float)
    dkap = np.asarray(dkappa_1pm2, dtype=float)
    lo_v = np.zeros_like(kap)
    hi_v = np.full_like(kap, limits.v_max_mps)
    lo, hi = ax_interval(limits, hi_v, kap, dkap)
    done = lo <= hi
    for _ in range(iterations):
        mid = 0.5 * (lo_v + hi_v)
        lo, hi = ax_interval(limits, mid, kap, dkap)
        ok = lo <= hi
        lo_v = np.where(ok, mid, lo_v)
        hi_v = np.where(ok, hi_v, mid)
    return np.where(done, limits.v_max_mps, lo_v)


def _scalar_bounds(limits: GripLimits):
    """A fast scalar version of :func:`ax_interval` for the sequential passes: the polytope's rows
    sorted once by the sign of their a_x coefficient, the polynomials in Horner form."""
    a = limits.approximation
    alpha, beta, brake = a.alpha_mps2, a.beta_mps2, limits.braking_mps2
    upper = tuple((1.0 / c0, c1, c2, bi) for (c0, c1, c2), bi in zip(a.A, a.b, strict=True) if c0 > 1e-12)
    lower = tuple((1.0 / c0, c1, c2, bi) for (c0, c1, c2), bi in zip(a.A, a.b, strict=True) if c0 < -1e-12)
    free = tuple((c1, c2, bi) for (c0, c1, c2), bi in zip(a.A, a.b, strict=True) if abs(c0) <= 1e-12)
    cmin, cmax = tuple(reversed(a.ax_min_coeffs)), tuple(reversed(a.ax_max_coeffs))
    drive_lat = limits.drive_lateral_mps2
    cornering_drive = not math.isinf(drive_lat)
    drive_a0, drive_k = limits.drive_curve if limits.drive_curve is not None else (math.inf, 0.0)
    inv_beta = 1.0 / beta
    empty = (math.inf, -math.inf)

    def bounds(v: float, kap: float, dkap: float) -> tuple[float, float]:
        v2 = v * v
        ay = v2 * kap
        yaw = v2 * dkap
        r2 = 1.0 - (ay * inv_beta) ** 2
        if r2 < 0.0:
            return empty
        root = math.sqrt(r2)
        ax_min = 0.0
        for c in cmin:
            ax_min = ax_min * v + c
        ax_max = 0.0
        for c in cmax:
            ax_max = ax_max * v + c
        if limits.drive_curve is not None:
            ax_max = smooth_min(ax_max, drive_a0 - drive_k * v2, sqrt=math.sqrt)
        lo = max(-alpha * root, -brake * root, ax_min)
        hi = min(alpha * root, ax_max)
        if cornering_drive:
            q = 1.0 - (ay / drive_lat) ** 2  # traction_bound() on floats
            hi = min(hi, ax_max * math.sqrt(abs(q)) * (1.0 if q > 0.0 else -1.0 if q < 0.0 else 0.0))
        for c1, c2, bi in free:
            if bi - c1 * ay - c2 * yaw < 0.0:
                return empty
        for inv, c1, c2, bi in upper:
            hi = min(hi, (bi - c1 * ay - c2 * yaw) * inv)
        for inv, c1, c2, bi in lower:
            lo = max(lo, (bi - c1 * ay - c2 * yaw) * inv)
        return lo, hi

    return bounds


def _brake_into(bounds, v_cap: float, v_next: float, ds: float, kap: float, dkap: float) -> float:
    """Largest v <= v_cap from which braking at lo(v) over ds reaches at most v_next, to 1e-12 m/s.

    g(v) = v^2 + 2 ds lo(v) - v_next^2 grows with v, so the answer is its root in [V_MIN_MPS, v_cap]
    (or an end). The root is bracketed by a (g <= 0) and b (g > 0) and found by false position with
    the Illinois correction: g is smooth but for the kinks where another bound of lo takes over,
    so this needs 5-14 evaluations of the bounds where bisection needed about 45."""
    target = v_next * v_next
    lo, _ = bounds(v_cap, kap, dkap)
    gb = v_cap * v_cap + 2.0 * ds * lo - target
    if gb <= 0.0:
        return v_cap
    a, b = V_MIN_MPS, v_cap
    lo, _ = bounds(a, kap, dkap)
    ga = a * a + 2.0 * ds * lo - target
    if not ga <= 0.0:
        return a
    side = 0
    for _ in range(200):
        if b - a < 1e-12:
            break
        m = b - gb * (b - a) / (gb - ga)
        if not a <= m <= b:  # NaN or rounding out of the bracket (an infinite lo): bisect
            m = 0.5 * (a + b)
        # At least a quarter of the tolerance from either end (Dekker's rule): once the root is
        # that close to one end, the step lands beyond it and closes the bracket.
        m = min(max(m, a + 2.5e-13), b - 2.5e-13)
        lo, _ = bounds(m, kap, dkap)
        gm = m * m + 2.0 * ds * lo - target
        if gm == 0.0:
            return m
        if gm < 0.0:
            a, ga = m, gm
            if side == -1:
                gb *= 0.5  # Illinois: the end kept twice in a row gets half its weight
            side = -1
        else:
            b, gb = m, gm
            if side == 1:
                ga *= 0.5
            side = 1
    return a


def qss_speed_profile(s_m, kappa_1pm, length_m: float, limits: GripLimits, max_passes: int = 50) -> SpeedProfile:
    """QSS speed profile of a closed line given by its samples' arc lengths ``s_m`` (m, increasing,
    from 0, below ``length_m``) and curvatures ``kappa_1pm`` (1/m); see the module doc."""
    s = np.asarray(s_m, dtype=float)
    kap = np.asarray(kappa_1pm, dtype=float)
    length_m = float(length_m)
    if s.ndim != 1 or s.shape != kap.shape or len(s) < 3:
        raise ParameterError("s_m", "s_m and kappa_1pm must be 1-D arrays of the same length (at least 3)")
    if not (np.all(np.isfinite(s)) and np.all(np.isfinite(kap))):
        raise ParameterError("kappa_1pm", "s_m and kappa_1pm must be finite")
    ds = np.diff(np.append(s, length_m))
    if np.any(ds <= 0.0):
        raise ParameterError("s_m", f"must increase strictly and stay below length_m = {length_m:g} m")
    k = len(s)
    dkap = (np.roll(kap, -1) - kap) / ds  # slope over each segment (the segment's start sample)
    v_lat = np.maximum(lateral_speed_limit(limits, kap, dkap), V_MIN_MPS)
    # The passes are sequential: plain Python floats (numpy scalars are several times slower).
    v = v_lat.tolist()
    kap_l, dkap_l, ds_l = kap.tolist(), dkap.tolist(), ds.tolist()
    bounds = _scalar_bounds(limits)
    passes = 0
    for passes in range(1, max_passes + 1):  # noqa: B007 (the count is reported)
        before = list(v)
        for i in range(k - 1, -1, -1):
            v[i] = _brake_into(bounds, v[i], v[(i + 1) % k], ds_l[i], kap_l[i], dkap_l[i])
        for i in range(k):
            j = (i + 1) % k
            _, hi = bounds(v[i], kap_l[i], dkap_l[i])
            reach = math.sqrt(max(v[i] * v[i] + 2.0 * ds_l[i] * hi, V_MIN_MPS**2))
            if reach < v[j]:
                v[j] = reach
        if max(abs(x - y) for x, y in zip(v, before, strict=True)) <= CLOSURE_TOL_MPS:
            break
    else:
        raise ParameterError("max_passes", f"the speed profile did not close after {max_passes} passes")
    v = np.asarray(v)
    v_next = np.roll(v, -1)
    ax = (v_next**2 - v**2) / (2.0 * ds)
    lap = float(np.sum(2.0 * ds / (v + v_next)))
    return SpeedProfile(s_m=s, v_mps=v, ax_mps2=ax, ay_mps2=v * v * kap, v_lateral_mps=v_lat,
                        lap_time_s=lap, length_m=length_m, passes=passes)
