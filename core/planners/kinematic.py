"""Kinematic bicycle baseline (Kong, Pfeiffer, Schildbach & Borrelli, IV 2015) as a Frenet MPC.

A planner model, not vehicle physics: no tires, no slip beyond the geometric side-slip angle
beta = atan(l_r tan(delta) / (l_f + l_r)) at the CoM.

State x = (s, n, xi, v) (m, m, rad, m/s; v is the CoM speed, xi = psi - theta_track(s) the body
heading error); control u = (a, delta) (m/s^2 along the velocity, front steering angle rad):

    s_dot  = v cos(xi + beta) / (1 - n kappa(s))
    n_dot  = v sin(xi + beta)
    xi_dot = v sin(beta) / l_r - kappa(s) s_dot
    v_dot  = a

Bounds (documented choices, as usual in the literature):
- a in [a_min, a_max]: a_max = drive torque limit 2 T_f,max / (r_w M) capped at g (about 4.4 m/s^2
  for the berline, the paper's a_X^max(0) = 4.3), a_min = -min(mu g, straight-line braking of the
  car) (``core.tracking.braking_capability``: 7.3 m/s^2 for the berline, front-brake limited).
- The same viability bound v <= v_max(s) at every node as the 2DI planner (``viability``: the
  minimum-curvature race line's or the centreline's speed profile), computed with this planner's
  own friction ellipse: lateral bound (0.5 mu g), braking a_min and drive a_max.
- |delta| <= vehicle.steer_max_rad (30 deg) and a steering-rate bound
  |delta_k - delta_{k-1}| <= ``steer_rate_max_radps`` * step (default 0.7 rad/s, a typical EPS rate).
- combined (default True): (a / a_lim)^2 + (a_lat / a_lat,max)^2 <= 1, a_lim = a_max or -a_min by
  the sign of a (a friction ellipse with the box bounds as semi-axes, as in many kinematic MPCs).
  With the box bounds alone the plans braked at 7.3 m/s^2 while turning in, which the car cannot
  do, and the car left Spielberg at T1 and T3 by 2-9 m (s ~ 424, 458, 1389 m; both solvers);
  with it, none on the first 1600 m. ``combined=False`` gives Kong et al.'s box bounds.
- |a_lat| = v^2 cos(beta) tan(delta) / L <= ``lateral_limit_g`` mu g, default 0.5 mu g. Without any lateral
  bound the kinematic model corners at any speed (it has no tire saturation), and its plans are
  not drivable. Polack, Altche, d'Andrea-Novel & de La Fortelle (IV 2017, same group as the paper)
  show the kinematic bicycle stays consistent with a dynamic car only below about 0.5 mu g, which
  is why this baseline is slower in corners than the constrained double integrator
  (the paper's Fig. 8). ``lateral_limit_g=None`` removes the bound (steering bounds only).

Solver: compiled IPOPT by default (``default_solver``; fatrop's restoration phase ran away on this
NLP, see ``HorizonOptions.solver``).

The Plan reports v_x = v cos(beta), v_y = v sin(beta), psi_dot = v sin(beta) / l_r,
a_x = a, a_y = v^2 cos(beta) tan(delta) / L (the centripetal acceleration of the CoM, the
quantity bounded above) and a_psi as the finite difference of psi_dot over each step.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from .._errors import ParameterError, check_mu, check_number
from ..tracking import braking_capability
from ..vehicle import GRAVITY_MPS2, VehicleParams
from .base import Plan, PlannerState
from .frenet_mpc import FrenetMPC
from .options import TRACK_MARGIN_M, HorizonOptions
from .viability import ellipse_raceline


class KinematicBicyclePlanner(FrenetMPC):
    """MPC on the kinematic bicycle (the paper's baseline, Kong et al. 2015)."""

    name = "kinematic"
    default_solver = "ipopt"
    nx = 4
    nu = 2
    _guess_controls = (0.0, 0.0)

    def __init__(
        self,
        track,
        vehicle: VehicleParams,
        horizon_s: float = 3.0,
        step_s: float = 0.2,
        *,
        mu: float = 1.0,
        lateral_limit_g: float | None = 0.5,
        steer_rate_max_radps: float = 0.7,
        v_min_mps: float = 1.0,
        rate_weights: tuple[float, float] = (2e-3, 1.0),
        approximation=None,
        straight_braking_mps2: float | None = None,
        combined: bool = True,
        viability="centreline",
        **options,
    ):
        if not isinstance(vehicle, VehicleParams):
            raise ParameterError("vehicle", f"must be a VehicleParams, got {type(vehicle).__name__}")
        self.vehicle = vehicle
        self.mu = check_mu(mu)
        if lateral_limit_g is None:
            self.ay_max_mps2 = None
        else:
            share = check_number("lateral_limit_g", lateral_limit_g, 0.05, 3.0, "(fraction of mu g)")
            self.ay_max_mps2 = share * self.mu * GRAVITY_MPS2
        self.combined = bool(combined)
        self.steer_rate_max_radps = check_number("steer_rate_max_radps", steer_rate_max_radps, 0.01, 20.0, "rad/s")
        self.v_min_mps = check_number("v_min_mps", v_min_mps, 0.1, 20.0, "m/s")
        if len(rate_weights) != 2:
            raise ParameterError("rate_weights", "must be 2 weights (a, delta)")
        self.rate_weights = tuple(check_number("rate_weights", float(w), 0.0, 1e3) for w in rate_weights)
        self.a_max_mps2 = min(2.0 * vehicle.torque_front_max_nm / vehicle.wheel_radius_m / vehicle.mass_kg
                              + 2.0 * vehicle.torque_rear_max_nm / vehicle.wheel_radius_m / vehicle.mass_kg,
                              self.mu * GRAVITY_MPS2)
        if straight_braking_mps2 is None:
            straight_braking_mps2 = braking_capability(vehicle, self.mu)
        straight_braking_mps2 = check_number("straight_braking_mps2", straight_braking_mps2, 0.5, 30.0, "m/s^2")
        self.a_min_mps2 = -min(self.mu * GRAVITY_MPS2, straight_braking_mps2)
        options.setdefault("half_width_m", vehicle.half_track_m + vehicle.tire_half_width_m + TRACK_MARGIN_M)
        options.setdefault("half_length_m", 0.5 * vehicle.wheelbase_m + 0.9)
        options.setdefault("footprint_front_m", vehicle.lf_m)
        options.setdefault("footprint_rear_m", vehicle.lr_m)
        opts = HorizonOptions(horizon_s=horizon_s, step_s=step_s, **options)
        self._viability_lateral_mps2 = self.ay_max_mps2 if self.ay_max_mps2 is not None else self.mu * GRAVITY_MPS2
        super().__init__(track, opts, lateral_mps2=self._viability_lateral_mps2, braking_mps2=-self.a_min_mps2,
                         accel_mps2=self.a_max_mps2, viability=viability)

    def _raceline(self):
        return ellipse_raceline(self.track, self.vehicle, self._viability_lateral_mps2, -self.a_min_mps2,
                                self.a_max_mps2, self.options.v_max_mps, self.mu)

    # --- model hooks -------------------------------------------------------------------------
    def _beta(self, delta):
        L = self.vehicle.wheelbase_m
        return ca.atan(self.vehicle.lr_m * ca.tan(delta) / L)

    def rhs(self, x, u, kappa):
        _s, n, xi, v = (x[i] for i in range(4))
        a, delta = u[0], u[1]
        beta = self._beta(delta)
        s_dot = v * ca.cos(xi + beta) / (1.0 - n * kappa)
        return ca.vertcat(s_dot, v * ca.sin(xi + beta), v * ca.sin(beta) / self.vehicle.lr_m - kappa * s_dot, a)

    def state_bounds(self):
        return ([-ca.inf, -ca.inf, -ca.pi / 2, self.v_min_mps], [ca.inf, ca.inf, ca.pi / 2, self.options.v_max_mps])

    def control_bounds(self):
        d = self.vehicle.steer_max_rad
        return ([self.a_min_mps2, -d], [self.a_max_mps2, d])

    n_limits = 3

    def limit_values(self) -> np.ndarray:
        """The NLP's limit parameters, m/s^2: braking a_min, drive a_max, lateral a_lat,max (all
        depend on mu; as parameters, one compiled NLP serves every road)."""
        return np.array([self.a_min_mps2, self.a_max_mps2, self.ay_max_mps2 or 0.0])

    def stage_constraints(self, x, u, limits):
        v, delta = x[3], u[1]
        L = self.vehicle.wheelbase_m
        ay = v**2 * ca.cos(self._beta(delta)) * ca.tan(delta) / L
        if self.ay_max_mps2 is None:
            return []
        cons = [(ay, -self.ay_max_mps2, self.ay_max_mps2)]  # numeric bounds: not in the compiled code
        if self.combined:
            # friction ellipse on (a, a_lat) with the same semi-axes as the box bounds
            a = u[0]
            a_lon = ca.if_else(a < 0, -limits[0], limits[1])
            cons.append(((a / a_lon) ** 2 + (ay / limits[2]) ** 2, -ca.inf, 1.0))
        return cons

    def rate_constraints(self, du):
        m = self.steer_rate_max_radps * self.options.step_s
        return [(du[1], -m, m)]

    def speed(self, x):
        return x[3]

    def _x0(self, state: PlannerState) -> np.ndarray:
        v = max(math.hypot(state.vx_mps, state.vy_mps), self.v_min_mps)
        return np.array([state.s_m, state.n_m, state.xi_rad, v], dtype=float)

    def _cold_state_fill(self, X: np.ndarray, v: np.ndarray) -> None:
        X[1:, 3] = v[1:]

    def _plan_from(self, X, U, solve_time_s, ok, status) -> Plan:
        veh = self.vehicle
        L = veh.wheelbase_m
        delta = np.append(U[:, 1], U[-1, 1])
        beta = np.arctan(veh.lr_m * np.tan(delta) / L)
        v = X[:, 3]
        r = v * np.sin(beta) / veh.lr_m
        ay = v[:-1] ** 2 * np.cos(beta[:-1]) * np.tan(delta[:-1]) / L
        apsi = np.diff(r) / self.options.step_s
        return self._make_plan(X, U, U[:, 0], ay, apsi, v * np.cos(beta), v * np.sin(beta), r, solve_time_s, ok, status)
