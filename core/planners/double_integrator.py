"""The paper's constrained second-order integrator (Section IV) as a Frenet MPC.

This is a planner model, not vehicle physics: the car is a point with a heading whose body-frame
accelerations are bounded by the convex approximation of the feasible set.

State x = (s, n, xi, v_x, v_y, psi_dot) (m, m, rad, m/s, m/s, rad/s); control
u = (a_x, a_y, a_psi): the PHYSICAL CoM accelerations in the body frame and the yaw acceleration.
The paper writes v_x_dot = u_x, v_y_dot = u_y, but its Algorithm 1 measures the acceleration of the
CoM (ground frame at psi_0 = 0), i.e. a_x = v_x_dot - psi_dot v_y and a_y = v_y_dot + psi_dot v_x.
Bounding the literal v_dot would leave the centripetal term psi_dot v_x free and let the planner
corner at any speed, so the constrained quantities here are (a_x, a_y) and

    s_dot   = (v_x cos xi - v_y sin xi) / (1 - n kappa(s))
    n_dot   =  v_x sin xi + v_y cos xi
    xi_dot  =  psi_dot - kappa(s) s_dot
    v_x_dot =  a_x + psi_dot v_y
    v_y_dot =  a_y - psi_dot v_x
    psi_ddot = a_psi

Constraints on each interval k (v = v_x at the interval's start, the paper's v_x0):
(a_x / alpha)^2 + (a_y / beta)^2 <= 1,  a_X^min(v) <= a_x <= a_X^max(v),  A [a_x a_y a_psi] <= b;
|v_y| <= ``vy_ratio_max`` v_x at the nodes (soft) and v_x >= ``vx_min_mps``.

The measured state and the side-slip (documented choices, figures in docs/near-limit-laps.md):
- The paper bounds |v_y| <= 0.2 v_x (beyond it its sampling finds no extra acceleration). In this
  model every limit is on the body-frame (a_x, a_y) and v_x, so a plan may crab: it drove a whole
  lap of its own model at v_y / v_x = -0.19 (11 deg), 1.8 % more ground speed than its speed bound,
  which no car does. The default ``vy_ratio_max`` is 0.05 (3 deg), which leaves at most
  sqrt(1 + 0.05^2) - 1 = 0.12 % of such speed; 0 leaves none but made the solves 4.5x slower.
- The plan starts from the car's velocity vector: heading xi + atan(v_y / v_x) (the course angle),
  speed sqrt(v_x^2 + v_y^2), v_y = 0, and the vector's turn rate as the yaw rate when the state
  has it (``PlannerState.course_rate_radps``; else the yaw rate). The model has no side-slip
  dynamics, so the plant's body side-slip at the limit, read as the model's v_y, only made each
  plan spend lateral grip undoing it; and while the side-slip changes (a direction change under
  braking: yaw rate -0.26 rad/s, path turning at -0.03) the body's yaw rate is not the path's.

Consistency with the car (documented choices):
- ``straight_braking_mps2`` (default: ``core.tracking.braking_capability(vehicle)``, 7.3 m/s^2
  for the berline, front brakes torque-limited at 2 x 1500 N m with a 5 % margin) bounds a_x
  from below. The envelope's a_X^min = -9.3 m/s^2 is reached only with steering (REFERENCE);
  a plan braking at 9.3 in a straight line asks 25 % more than the car has.
- ``drive_curve`` (default True) bounds a_x from above by the car's straight-line drive at speed,
  a_0 - k v^2 (``core.tracking_calibration.straight_line_drive`` at mu: the drive torque less rolling
  resistance and air drag), in the NLP, the viability profiles and the race line's speed profile
  alike, as ``straight_braking_mps2`` bounds it from below. The approximation's a_X^max(v) is a
  polynomial fitted over its speed range (the paper's, 4.3 - 0.009 v, over 5-40 m/s): at 60-85 m/s,
  times the margin, it asks 3.6-3.4 m/s^2 of a berline that gives 3.3-2.3 there, so plans and the
  race line's speed profile were faster on the straights than the car. False: the approximation
  alone (the paper).
- ``drive_lateral_mps2`` (default inf: none; ``core.tracking.cornering_drive_limit(mu)`` is the
  plant's, 8.34 m/s^2 at mu = 1) bounds the drive while cornering: a_x |a_x| <= a_X^max(v)^2
  (1 - (a_y / a_d)^2), in the NLP and in the race line's speed profile alike. The plant's
  controller keeps each axle's lateral grip first, so above ~0.85 g it has no drive left and the
  tires' drag slows the car, where the approximation's ellipse still allows +1 to +3 m/s^2 at a
  corner exit. With it the speed profile is the one the car can drive (Spielberg's QSS lap 119.06 s
  instead of 116.91 s), but the closed-loop laps were no faster and not cleaner on five circuits
  (docs/near-limit-laps.md), so it is an option, not the default.
- ``approximation_margin`` (default 0.95) scales alpha, beta, a_X^min, a_X^max and b: the
  approximation's beta = 9.0 m/s^2 is the union over initial side-slip angles, while the plant
  holds ~8.7 m/s^2 in a steady turn and its tracking controller needs some grip to correct.
  1.0 gives the paper's constants unchanged.
- ``mu`` (road friction, default: the approximation's own): the approximation becomes
  ``approximation.at_friction(mu)`` (the one friction rule: every bound scaled), the straight-line
  braking ``braking_capability(vehicle, mu)`` and the viability profile follows both.
- The viability profile (``viability``): "raceline" is the QSS speed profile
  (``core.speed_profile``) of the minimum-curvature line on the planner's own limits (the
  approximation times ``approximation_margin`` at mu, the straight-line braking), mapped onto the
  track's s, lowered beside the line (``viability.OffsetField``); "centreline" (the default: with
  the race line's bound the car still leaves the track at a few corners, docs/near-limit-laps.md)
  is the friction-ellipse pass along the centreline with a_lat = margin * beta, braking =
  min(margin alpha, -margin a_X^min(v_mid), straight_braking) and a_X^max(v) * margin.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from .._errors import ParameterError, check_mu, check_number
from ..approximation import ConvexApproximation, paper_approximation
from ..speed_profile import GripLimits, smooth_min
from ..tracking import braking_capability
from ..tracking_calibration import straight_line_drive
from ..vehicle import berline
from .base import Plan, PlannerState
from .frenet_mpc import FrenetMPC
from .options import TRACK_MARGIN_M, HorizonOptions
from .viability import raceline_profile


class DoubleIntegratorPlanner(FrenetMPC):
    """MPC on the constrained double integrator (the paper's proposed model)."""

    name = "2di"
    nx = 6
    nu = 3
    _guess_controls = (0.0, 0.0, 0.0)

    def __init__(
        self,
        track,
        approximation: ConvexApproximation | None = None,
        horizon_s: float = 3.0,
        step_s: float = 0.2,
        *,
        vy_ratio_max: float = 0.05,
        vx_min_mps: float = 1.0,
        rate_weights: tuple[float, float, float] = (2e-3, 2e-3, 1e-3),
        vehicle=None,
        approximation_margin: float = 0.95,
        straight_braking_mps2: float | None = None,
        drive_lateral_mps2: float = math.inf,
        drive_curve: bool = True,
        mu: float | None = None,
        viability="centreline",
        **options,
    ):
        if approximation is None:
            approximation = paper_approximation()
        if not isinstance(approximation, ConvexApproximation):
            raise ParameterError("approximation", f"must be a ConvexApproximation, got {type(approximation).__name__}")
        self.mu = approximation.mu if mu is None else check_mu(mu)
        """Road friction the planner's limits are for."""
        self._given_approximation = approximation
        self.approximation = approximation.at_friction(self.mu)
        self.approximation_margin = check_number("approximation_margin", approximation_margin, 0.5, 1.0)
        self.vehicle = vehicle if vehicle is not None else berline()
        if straight_braking_mps2 is None:
            straight_braking_mps2 = braking_capability(self.vehicle, self.mu)
        self.straight_braking_mps2 = check_number("straight_braking_mps2", straight_braking_mps2, 0.5, 30.0, "m/s^2")
        self.drive_lateral_mps2 = (math.inf if math.isinf(drive_lateral_mps2) else
                                   check_number("drive_lateral_mps2", drive_lateral_mps2, 0.1, 50.0, "m/s^2"))
        """Lateral acceleration with no drive left, m/s^2 (inf: none; module doc)."""
        if not isinstance(drive_curve, bool):
            raise ParameterError("drive_curve", f"must be true or false, got {drive_curve!r}")
        self.drive_curve = straight_line_drive(self.vehicle, self.mu) if drive_curve else None
        """The car's straight-line drive a_0 - k v^2 as (a_0 m/s^2, k 1/m), or None (module doc)."""
        self.vy_ratio_max = check_number("vy_ratio_max", vy_ratio_max, 0.0, 1.0)
        self.vx_min_mps = check_number("vx_min_mps", vx_min_mps, 0.1, 20.0, "m/s")
        if len(rate_weights) != 3:
            raise ParameterError("rate_weights", "must be 3 weights (a_x, a_y, a_psi)")
        self.rate_weights = tuple(check_number("rate_weights", float(w), 0.0, 1e3) for w in rate_weights)
        if vehicle is not None and "half_width_m" not in options:
            options["half_width_m"] = vehicle.half_track_m + vehicle.tire_half_width_m + TRACK_MARGIN_M
            options.setdefault("half_length_m", 0.5 * vehicle.wheelbase_m + 0.9)
        if vehicle is not None:
            options.setdefault("footprint_front_m", vehicle.lf_m)
            options.setdefault("footprint_rear_m", vehicle.lr_m)
        opts = HorizonOptions(horizon_s=horizon_s, step_s=step_s, **options)
        a, m = self.approximation, self.approximation_margin
        lateral = m * a.beta_mps2
        braking = min(m * a.alpha_mps2, -m * a.ax_min(0.5 * sum(a.v_range_mps)), self.straight_braking_mps2)
        super().__init__(track, opts, lateral_mps2=lateral, braking_mps2=braking, accel_mps2=self._viability_drive,
                         viability=viability, drive_lateral_mps2=self.drive_lateral_mps2)

    def _viability_drive(self, v: float) -> float:
        """The drive the viability profiles assume at speed v (m/s), m/s^2: the margin times
        a_X^max (held at its fitted range's low end below it), capped as in the NLP."""
        a, m = self.approximation, self.approximation_margin
        top = m * float(a.ax_max(max(v, a.v_range_mps[0])))
        if self.drive_curve is None:
            return top
        a0, k = self.drive_curve
        return float(smooth_min(top, a0 - k * v * v, sqrt=math.sqrt))

    @property
    def grip_limits(self) -> GripLimits:
        """The planner's own limits as a speed profile sees them: the approximation at mu times the
        margin, the straight-line braking, the top speed."""
        a = self.approximation
        return GripLimits(a.at_friction(a.mu * self.approximation_margin), self.straight_braking_mps2,
                          self.options.v_max_mps, self.drive_lateral_mps2, self.drive_curve)

    def _raceline(self):
        return raceline_profile(self.track, self.vehicle, self.grip_limits)

    # --- model hooks -------------------------------------------------------------------------
    def rhs(self, x, u, kappa):
        _s, n, xi, vx, vy, r = (x[i] for i in range(6))
        ax, ay, apsi = u[0], u[1], u[2]
        s_dot = (vx * ca.cos(xi) - vy * ca.sin(xi)) / (1.0 - n * kappa)
        return ca.vertcat(
            s_dot,
            vx * ca.sin(xi) + vy * ca.cos(xi),
            r - kappa * s_dot,
            ax + r * vy,
            ay - r * vx,
            apsi,
        )

    def state_bounds(self):
        v = self.options.v_max_mps
        return ([-ca.inf, -ca.inf, -ca.pi / 2, self.vx_min_mps, -0.5 * v, -3.0],
                [ca.inf, ca.inf, ca.pi / 2, v, 0.5 * v, 3.0])

    def control_bounds(self):
        a = self.approximation
        big = 2.0 * max(a.alpha_mps2, a.beta_mps2)
        # straight-line braking: the car cannot brake harder than its brakes and axle loads allow
        # (the envelope's a_X^min needs steering; see the module docstring)
        return ([-self.straight_braking_mps2, -big, -50.0], [big, big, 50.0])

    n_limits = 4

    def limit_values(self) -> np.ndarray:
        """The NLP's limit parameters: the friction scale mu / mu_0 of the given approximation
        (``at_friction``'s factor), the drive-while-cornering limit, m/s^2 (unused when inf), and the
        straight-line drive's a_0 (m/s^2; 1e3 when off, a row that never binds) and k (1/m)."""
        drive = 0.0 if math.isinf(self.drive_lateral_mps2) else self.drive_lateral_mps2
        a0, k = self.drive_curve if self.drive_curve is not None else (1e3, 0.0)  # smooth_min then 4e-7 below
        return np.array([self.mu / self._given_approximation.mu, drive, a0, k])

    def stage_constraints(self, x, u, limits):
        # the given approximation's bounds on the accelerations divided by the friction scale: the
        # approximation at mu without mu in the expressions, so one compiled NLP serves every road
        a, m = self._given_approximation, self.approximation_margin
        vx = x[3]
        ax, ay, apsi = u[0] / limits[0], u[1] / limits[0], u[2] / limits[0]
        # a_X^max(v) and the car's drive at speed as one smooth bound (speed_profile.smooth_min), in
        # physical units: min(mu-scaled margin a_X^max(v), a_0 - k v^2)
        drive = smooth_min(limits[0] * m * a.ax_max(vx), limits[2] - limits[3] * vx * vx, sqrt=ca.sqrt)
        cons = [
            ((ax / (m * a.alpha_mps2)) ** 2 + (ay / (m * a.beta_mps2)) ** 2, -ca.inf, 1.0),
            (ax - m * a.ax_min(vx), 0.0, ca.inf),
            (u[0] - drive, -ca.inf, 0.0),
        ]
        for row, bi in zip(a.A, a.b, strict=True):
            cons.append((row[0] * ax + row[1] * ay + row[2] * apsi, -ca.inf, m * bi))
        if not math.isinf(self.drive_lateral_mps2):  # the traction ellipse (module doc)
            traction = u[0] * ca.fabs(u[0]) / drive**2 + (u[1] / limits[1]) ** 2
            cons.append((traction, -ca.inf, 1.0))
        return cons

    def soft_state_constraints(self, x):
        vx, vy = x[3], x[4]
        return [(vy - self.vy_ratio_max * vx, -ca.inf, 0.0), (-vy - self.vy_ratio_max * vx, -ca.inf, 0.0)]

    def speed(self, x):
        return x[3]

    def _x0(self, state: PlannerState) -> np.ndarray:
        # the car's velocity vector, not its body axis (module doc: "the measured state")
        course = state.xi_rad + math.atan2(state.vy_mps, max(state.vx_mps, 1e-6))
        speed = math.hypot(state.vx_mps, state.vy_mps)
        # v_y = 0: the model's yaw rate is its path's turn rate, the velocity vector's when measured
        r = state.yaw_rate_radps if state.course_rate_radps is None else state.course_rate_radps
        return np.array([state.s_m, state.n_m, course, max(speed, self.vx_min_mps), 0.0, r], dtype=float)

    def _cold_state_fill(self, X: np.ndarray, v: np.ndarray) -> None:
        X[1:, 3] = v[1:]
        X[1:, 4] = 0.0
        X[1:, 5] = v[1:] * self.track.curvature(X[1:, 0])

    def _plan_from(self, X, U, solve_time_s, ok, status) -> Plan:
        return self._make_plan(X, U, U[:, 0], U[:, 1], U[:, 2], X[:, 3], X[:, 4], X[:, 5], solve_time_s, ok, status)
