"""Low-level tracking controller: turns a planned path and speed profile into wheel torques and steering.

The planners (``core.planners``) output a trajectory in Frenet coordinates; the closed loop turns
it into a dense Cartesian reference (:class:`Reference`) and this module follows it on the 9-DoF
plant (``core.model``), stepped at 1 ms inside one jitted ``lax.scan`` per replanning period
(:func:`nearlimits.core.tracking_period.run_period`). :func:`control_law` is the controller, in
named pieces:

- **Tracking by arc length, not by time** (:func:`reference_point`): at every step the CoM is
  projected onto the reference polyline and the path heading, curvature, planned speed and planned
  longitudinal acceleration are read there. Replanning from the measured state keeps along-track
  lag from accumulating, and a car slightly behind its plan does not chase a time-indexed point.
- **Errors** (:func:`tracking_errors`): lateral error e (left positive) and heading error
  e_psi = psi + beta_ss - psi_path, where beta_ss = l_r kappa - alpha_r is the side-slip the car
  holds on that path in a steady turn (so a steady turn needs no heading correction), not the
  measured one (a course-angle error is blind to a spin; a heading error counter-steers it).
- **Steering** (:func:`steering`): steady-state feedforward delta_ff = L kappa + alpha_f(a_y) -
  alpha_r(a_y), a_y = v^2 kappa, each axle's slip read from the tire's nonlinear force curve at the
  static loads (:func:`axle_slip_tables`; with ``nonlinear_slip=False`` the linear car
  (L + K_us v^2) kappa, K_us = M/L (l_r/C_f - l_f/C_r)), plus feedback on e and e_psi whose gains
  place the poles of the kinematic lateral-error dynamics e'' = v^2/(L + K_us v^2) delta at
  ``omega_n`` and ``zeta`` at every speed (gain scheduling), a small clamped integral on e (the
  offset of tire saturation in long corners) and yaw-rate damping. Braking moves load to the
  front and lowers the understeer gradient (:func:`dynamic_understeer_table`): the feedforward is
  shifted by (K_us(a_x) - K_us(0)) a_y, and where K_us(a_x) < 0 the yaw-rate gain is raised by
  -K_us(a_x) v, so that the loop's car is at least neutral, with no critical speed.
- **Longitudinal** (:func:`acceleration_command`, :func:`axle_forces`, :func:`wheel_torques`):
  feedforward M a_x,plan + drag + rolling resistance + speed feedback under a braking look-ahead,
  split into axle forces inside each axle's friction circle (loads from the demand clipped to what
  the car can reach, :func:`load_acceleration`; braking by the dynamic axle loads,
  drive by the torque limits, lateral grip first), turned into wheel torques with the steered
  wheels' -F_yf sin(delta) compensated, through a wheel-slip limiter (ABS / traction control) and a
  side-slip rear-brake release, clipped to the vehicle's control box.

The controller uses only what a car measures (pose, velocities, wheel speeds) and the plan; it
never calls the tire model online: its tables (axle cornering stiffness, steady-state slips) are
computed once from the vehicle's tire. Why each piece is there, and what was measured without it,
is in docs/closed-loop.md.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from .model import IPSI, IVX, IVY, IX, IY, IYAW

# the calibration's names are re-exported: the planners and tests import them from here
from .tracking_calibration import (
    SLIP_TABLE_POINTS,
    axle_cornering_stiffness,
    axle_slip_tables,
    braking_capability,
    drive_capability,
    dynamic_understeer_table,
    road_capabilities,
    side_slip_gradient,
    understeer_gradient,
)
from .tracking_longitudinal import acceleration_command, axle_forces, load_acceleration, wheel_torques
from .vehicle import GRAVITY_MPS2, VehicleParams

REF_FIELDS = ("x_m", "y_m", "heading_rad", "kappa_1pm", "v_mps", "ax_mps2", "dist_m")


@dataclasses.dataclass(frozen=True)
class TrackingGains:
    """Gains of the low-level controller (all SI)."""

    omega_n_radps: float = 1.6
    """Natural frequency of the lateral-error loop, rad/s: below the yaw/tire modes, above the
    replanning's correction rate."""
    zeta: float = 0.9
    """Damping ratio of the lateral-error loop (little overshoot on a corner exit)."""
    integral_rate_1ps: float = 0.3
    """Integral action as a fraction of the lateral gain per second: the integral's steer grows by
    k_e * integral_rate * e per second (a corner frequency well below omega_n)."""
    integral_limit_mps2: float = 0.8
    """Clamp on the integral's steer contribution, as the lateral acceleration it would command
    (steer = (L + K_us v^2) a / v^2), m/s^2 (anti-windup, speed independent in its effect)."""
    speed_gain_1ps: float = 2.0
    """Speed-error feedback, (m/s^2) per (m/s): a 0.5 s time constant on speed errors."""
    preview_s: float = 0.15
    """The curvature feedforward is read this far ahead along the reference (in the plan's time):
    steering -> slip angle -> lateral force takes about 0.1-0.2 s to build, and every new plan
    starts from the measured state assuming its lateral acceleration is available at once."""
    measured_slip_weight: float = 0.0
    """Share of the measured side-slip (rest: the linear model's beta_ss) in the heading error:
    1 is the course angle (exact in a steady turn at the limit, blind to a spin), 0 the pure
    model heading (counter-steers a spin, off by the model's side-slip error near the limit)."""
    yaw_damping_s: float = 0.1
    """Steer per yaw-rate excess over the path's v kappa, rad per rad/s (counter-steer, ESC-like)."""
    lateral_capability_mps2: float = 8.3
    """Lateral acceleration the plant holds in a steady turn on a road of mu = 1, m/s^2 (0.85 g, a
    little below the berline's steady limit), scaled by the road's mu (tire forces are). Planned
    speeds beyond sqrt(this mu / |kappa|) on the plan's path are lowered."""
    v_floor_mps: float = 5.0
    """Speed below which the scheduled lateral gains stop growing, m/s."""
    friction_estimate: float = 1.0
    """Friction the force distribution assumes, as a share of the road's mu (1: the controller
    knows the road, as the planner does); the slip limiter catches what it overestimates."""
    slip_soft: float = 0.10
    """Slip ratio magnitude where the slip limiter starts reducing an axle's torque."""
    slip_hard: float = 0.20
    """Slip ratio magnitude where the slip limiter has removed all of an axle's torque."""
    beta_soft_rad: float = 0.04
    """Side-slip angle where the rear brakes start to come off (their torque moving to the front
    wheels), rad (2.3 deg)."""
    beta_hard_rad: float = 0.08
    """Side-slip angle where the rear brakes are fully off, all their torque on the front, rad (4.6 deg)."""
    spin_soft_rad: float = 0.10
    """Side-slip angle where the front brakes start to come off too, rad (5.7 deg): past the rear's
    release the car is no longer cornering but starting to spin, and braking keeps the load off
    the rear axle that would stop it."""
    spin_hard_rad: float = 0.20
    """Side-slip angle where no brake is left on, rad (11.5 deg): the planners' own bound of a
    controllable side-slip, |v_y| <= 0.2 v_x (the paper's)."""
    drive_friction_share: float = 0.85
    """Drive force on an axle is limited to what is left inside this share of its friction circle
    beside the lateral force the turn needs (lateral grip first; braking keeps the full circle)."""
    yaw_stabilization: bool = True
    """Yaw-rate feedback raised where braking makes the car oversteer (:func:`steering`); False:
    ``yaw_damping_s`` alone."""
    nonlinear_slip: bool = True
    """Steering feedforward and model side-slip from the tire's nonlinear steady-state slip angles
    (:func:`axle_slip_tables`); False: the linear car (understeer gradient, cornering stiffness)."""


def cornering_drive_limit(mu: float = 1.0, drive_friction_share: float | None = None) -> float:
    """Lateral acceleration at which this controller gives no more drive, m/s^2: k_d mu g, with k_d
    ``TrackingGains.drive_friction_share`` (default: the gains' default).

    The controller drives an axle only inside k_d of its friction circle beside the lateral force
    the turn needs (lateral grip first). With each axle's lateral force in proportion to its load,
    an axle carrying a_y needs the share a_y / (mu g) of its circle, so drive ends at a_y = k_d mu g
    whichever axles are driven, and below it follows a traction ellipse,
    a_x <= a_X^max(v) sqrt(1 - (a_y / (k_d mu g))^2): the g-g diagram of the berline's closed-loop
    laps follows it to within 0.1 m/s^2 (docs/near-limit-laps.md), where the convex approximation's
    ellipse allows 1-3 m/s^2 more at corner exits.
    """
    share = TrackingGains.drive_friction_share if drive_friction_share is None else drive_friction_share
    return float(share * mu * GRAVITY_MPS2)


@dataclasses.dataclass(frozen=True)
class Reference:
    """A dense reference path (arrays of equal length M, numpy float64)."""

    x_m: np.ndarray
    y_m: np.ndarray
    heading_rad: np.ndarray
    """Path tangent (course) angle, unwrapped, rad."""
    kappa_1pm: np.ndarray
    """Signed path curvature, 1/m (left turn positive)."""
    v_mps: np.ndarray
    """Planned speed, m/s."""
    ax_mps2: np.ndarray
    """Planned longitudinal (body-frame CoM) acceleration, m/s^2."""

    @property
    def dist_m(self) -> np.ndarray:
        """Cumulative length along the polyline, m."""
        return np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(self.x_m), np.diff(self.y_m)))])

    def stacked(self) -> np.ndarray:
        """(7, M) array in REF_FIELDS order, the layout the jitted loop takes."""
        return np.stack([np.asarray(getattr(self, f), float) for f in REF_FIELDS])


def reference_from_samples(x_m, y_m, v_mps, ax_mps2, dt_s: float) -> Reference:
    """Build a reference from a path sampled uniformly in time (spacing dt_s, s).

    Heading and curvature come from central differences of the (smooth) samples.
    """
    x = np.asarray(x_m, float)
    y = np.asarray(y_m, float)
    dx, dy = np.gradient(x, dt_s, edge_order=2), np.gradient(y, dt_s, edge_order=2)
    ddx, ddy = np.gradient(dx, dt_s, edge_order=2), np.gradient(dy, dt_s, edge_order=2)
    speed = np.maximum(np.hypot(dx, dy), 1e-3)
    heading = np.unwrap(np.arctan2(dy, dx))
    kappa = (dx * ddy - dy * ddx) / speed**3
    return Reference(x, y, heading, kappa, np.asarray(v_mps, float), np.asarray(ax_mps2, float))


def _project(ref, x, y):
    """Closest point of the reference polyline to (x, y): (index k, fraction lam) on segment k..k+1."""
    rx, ry = ref[0], ref[1]
    m = rx.shape[0]
    d2 = (rx - x) ** 2 + (ry - y) ** 2
    i = jnp.argmin(d2)
    i_next = jnp.minimum(i + 1, m - 1)
    ahead = (x - rx[i]) * (rx[i_next] - rx[i]) + (y - ry[i]) * (ry[i_next] - ry[i])
    k = jnp.clip(jnp.where(ahead >= 0.0, i, i - 1), 0, m - 2)
    sx, sy = rx[k + 1] - rx[k], ry[k + 1] - ry[k]
    lam = jnp.clip(((x - rx[k]) * sx + (y - ry[k]) * sy) / jnp.maximum(sx * sx + sy * sy, 1e-12), 0.0, 1.0)
    return k, lam


def reference_point(gains: TrackingGains, ref, x, y, ref_dt_s: float):
    """The reference read at the car's projection: (x, y, heading, kappa, v, a_x, dist) in REF_FIELDS
    order, and the curvature ``gains.preview_s`` ahead (1/m) that the steering feedforward uses."""
    k, lam = _project(ref, x, y)
    here = tuple(ref[row, k] + lam * (ref[row, k + 1] - ref[row, k]) for row in range(7))
    m_ref = ref.shape[1]
    pos = jnp.clip(k + lam + gains.preview_s / ref_dt_s, 0.0, m_ref - 1.0)
    kp = jnp.clip(jnp.floor(pos).astype(jnp.int32), 0, m_ref - 2)
    kappa_ff = ref[3, kp] + (pos - kp) * (ref[3, kp + 1] - ref[3, kp])
    return here, kappa_ff


def tracking_errors(vehicle: VehicleParams, gains: TrackingGains, state, xr, yr, hr, kappa, k_beta, slip_tables):
    """Lateral error e (m, left positive) and heading error e_chi (rad) against the path.

    The heading error is taken against the path tangent corrected by the side-slip the car holds
    on this path in a steady turn, beta_ss = l_r kappa - alpha_r (the rear slip from the tire
    tables, or the linear car's k_beta v^2 kappa), blended with the measured side-slip by
    ``gains.measured_slip_weight``. The measured side-slip alone (the course angle) makes the loop
    blind to a spin: the nose rotates while the course stays.
    """
    x, y, psi = state[IX], state[IY], state[IPSI]
    vx, vy = state[IVX], state[IVY]
    e = -(x - xr) * jnp.sin(hr) + (y - yr) * jnp.cos(hr)
    if slip_tables is None:
        alpha_r = k_beta * vx * vx * kappa
    else:
        grid, _, slip_r = (jnp.asarray(t) for t in slip_tables)
        ay_here = vx * vx * kappa
        alpha_r = jnp.sign(ay_here) * jnp.interp(jnp.abs(ay_here), grid, slip_r)
    beta_ss = vehicle.lr_m * kappa - alpha_r
    beta_meas = jnp.arctan2(vy, jnp.maximum(vx, 0.1))
    w = gains.measured_slip_weight
    beta_used = w * beta_meas + (1.0 - w) * beta_ss
    e_chi = jnp.arctan2(jnp.sin(psi + beta_used - hr), jnp.cos(psi + beta_used - hr))
    return e, e_chi


def steering(
    vehicle: VehicleParams,
    gains: TrackingGains,
    k_us: float,
    state,
    kappa,
    kappa_ff,
    e,
    e_chi,
    integral,
    mu_dt,
    slip_tables,
    us_table=None,
    ax_mps2=0.0,
):
    """Steer angle (rad) and new integral: feedforward + pole placement on e'' = v^2/(L + K_us v^2) delta.

    The feedforward is the steady-state steer L kappa + alpha_f - alpha_r at a_y = v^2 kappa (tire
    tables) or (L + K_us v^2) kappa (linear car); the feedback gains are scheduled with speed; the
    yaw-rate excess over v kappa is damped (counter-steer), more where the car oversteers at the
    longitudinal acceleration ``ax_mps2`` (m/s^2; ``us_table``: :func:`dynamic_understeer_table`).
    """
    vx, r = state[IVX], state[IYAW]
    L = vehicle.wheelbase_m
    v = jnp.maximum(vx, gains.v_floor_mps)
    eff_len = L + k_us * vx * vx
    k_e = eff_len * gains.omega_n_radps**2 / (v * v)
    k_chi = 2.0 * gains.zeta * gains.omega_n_radps * eff_len / v
    # ``integral`` holds the integral's steer contribution, rad (clamped: anti-windup).
    # The clamp is a lateral acceleration (a fixed steer angle would be a large a_y at speed).
    i_lim = eff_len * gains.integral_limit_mps2 / (v * v)
    integral = jnp.clip(integral - gains.integral_rate_1ps * k_e * e * mu_dt, -i_lim, i_lim)
    if slip_tables is None:
        delta_ff = eff_len * kappa_ff
    else:
        grid, slip_f, slip_r = (jnp.asarray(t) for t in slip_tables)
        ay_ff = vx * vx * kappa_ff
        mag = jnp.abs(ay_ff)
        delta_ff = L * kappa_ff + jnp.sign(ay_ff) * (jnp.interp(mag, grid, slip_f) - jnp.interp(mag, grid, slip_r))
    if us_table is not None:
        # The tables are the car at rest; braking (driving) lowers (raises) the understeer
        # gradient by K_us(a_x) - K_us(0), which the steady turn asks times its a_y.
        ax_grid, k_us_ax = (jnp.asarray(t) for t in us_table)
        # ``gains.yaw_stabilization`` is 1 or 0 (a switch, an input of the period program): off
        # adds exactly zero.
        k_shift = jnp.interp(ax_mps2, ax_grid, k_us_ax) - jnp.interp(0.0, ax_grid, k_us_ax)
        delta_ff = delta_ff + gains.yaw_stabilization * k_shift * vx * vx * kappa_ff
    # Yaw-rate feedback: steer k_r (r - v kappa) adds k_r / v to the understeer gradient. A car
    # that oversteers (braking moves load to the front: K_us(a_x) < 0, ``us_table``) diverges in
    # yaw beyond its critical speed sqrt(L / -K_us); the gain is raised by -K_us(a_x) v, which
    # makes the loop's car neutral at any speed (docs/closed-loop.md, "Second car").
    k_r = gains.yaw_damping_s
    if us_table is not None:
        k_r = k_r + gains.yaw_stabilization * jnp.maximum(-jnp.interp(ax_mps2, ax_grid, k_us_ax), 0.0) * v
    delta = delta_ff - k_e * e - k_chi * e_chi + integral - k_r * (r - vx * kappa)
    return jnp.clip(delta, -vehicle.steer_max_rad, vehicle.steer_max_rad), integral


def control_law(
    vehicle: VehicleParams,
    gains: TrackingGains,
    k_us: float,
    state,
    ref,
    integral,
    mu_dt,
    ref_dt_s: float,
    brake_cap_mps2,
    k_beta: float,
    slip_tables,
    us_table,
    road_mu,
    drive_cap_mps2,
):
    """One evaluation of the controller: returns (control (3,), new integral, diagnostics (2,) = e, e_chi).

    ``mu_dt`` = controller period dt (s) for the integral; ``ref_dt_s`` the time spacing of the
    reference samples (s), used for the feedforward's preview. ``slip_tables``: the output of
    :func:`axle_slip_tables` (nonlinear steady-state slips); None uses the linear car
    (``k_us``, ``k_beta``). ``road_mu``, ``brake_cap_mps2`` and ``drive_cap_mps2``: the road's
    friction coefficient and the car's straight-line braking and drive on it (m/s^2).
    """
    (xr, yr, hr, kappa, v_ref, ax_ref, dist), kappa_ff = reference_point(gains, ref, state[IX], state[IY], ref_dt_s)
    e, e_chi = tracking_errors(vehicle, gains, state, xr, yr, hr, kappa, k_beta, slip_tables)
    vx = state[IVX]
    a_cmd = acceleration_command(gains, ref, vx, v_ref, ax_ref, dist, brake_cap_mps2, road_mu)
    a_load = load_acceleration(a_cmd, brake_cap_mps2, drive_cap_mps2)
    delta, integral = steering(
        vehicle, gains, k_us, state, kappa, kappa_ff, e, e_chi, integral, mu_dt, slip_tables, us_table, a_load
    )
    ff, fr, fyf = axle_forces(vehicle, gains, vx, kappa, a_cmd, brake_cap_mps2, road_mu, drive_cap_mps2)
    t_f, t_r = wheel_torques(vehicle, gains, state, delta, ff, fr, fyf, a_cmd)
    return jnp.stack([t_f, t_r, delta]), integral, jnp.stack([e, e_chi])


__all__ = [
    "REF_FIELDS",
    "SLIP_TABLE_POINTS",
    "Reference",
    "TrackingGains",
    "acceleration_command",
    "axle_cornering_stiffness",
    "axle_forces",
    "axle_slip_tables",
    "braking_capability",
    "control_law",
    "cornering_drive_limit",
    "drive_capability",
    "dynamic_understeer_table",
    "load_acceleration",
    "reference_from_samples",
    "reference_point",
    "road_capabilities",
    "side_slip_gradient",
    "steering",
    "tracking_errors",
    "understeer_gradient",
    "wheel_torques",
]
