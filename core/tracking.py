"""Low-level tracking controller: turns a planned path and speed profile into wheel torques and steering.

The planners (``core.planners``) output a trajectory in Frenet coordinates; the closed loop turns
it into a dense Cartesian reference (:class:`Reference`) and this module follows it on the 9-DoF
plant (``core.model``), stepped at 1 ms inside one jitted ``lax.scan`` per replanning period.

Design (a vehicle-control engineer's textbook controller, every gain documented in
:class:`TrackingGains`):

- **Tracking by arc length, not by time.** At every 1 ms step the car's CoM is projected onto the
  reference polyline; path heading, curvature, planned speed and planned longitudinal acceleration
  are read at that point. The plan is replanned every 0.1 s from the measured state, so along-track
  lag never accumulates, and a car slightly behind its plan does not chase a time-indexed point.
- **Steering** = steady-state feedforward ``delta_ff = L kappa + alpha_f(a_y) - alpha_r(a_y)``,
  a_y = v^2 kappa, with each axle's slip angle read from the tire's nonlinear force curve at the
  static loads (:func:`axle_slip_tables`; the linear car, ``(L + K_us v^2) kappa`` with
  ``K_us = M/L (l_r/C_f - l_f/C_r)``, with ``nonlinear_slip=False``; the linear values are 35 %
  short near the limit and the plant fell 1.7 m/s^2 short of planned limit turns), plus state feedback on the lateral error ``e`` (left positive) and
  the heading error ``e_psi = psi + beta_ss - psi_path``, where beta_ss = l_r kappa - alpha_r is
  the side-slip the car holds on that path in a steady turn (so a steady turn needs no heading correction), not the measured one: a
  course-angle error is blind to a spin (the nose rotates while the velocity keeps its
  direction), a heading error counter-steers it. The
  gains place the poles of the kinematic lateral-error dynamics ``e'' = v^2/(L + K_us v^2) delta``
  at natural frequency ``omega_n`` and damping ``zeta`` at every speed (gain scheduling), plus a
  small integral on ``e`` (clamped) to remove the offset of tire saturation in long corners.
- **Longitudinal** = feedforward ``M a_x,plan`` + drag + rolling resistance + proportional speed
  feedback, turned into wheel torques. The steered front tires' lateral force has a component
  ``-F_yf sin(delta)`` against the motion: it is compensated. Drive torque goes to the driven axles
  in the ratio of their torque limits; braking is split by the dynamic axle loads (electronic brake
  force distribution), each axle capped by what its tires can still transmit beside the lateral
  force they carry (friction circle with a 0.9 margin), the unrealisable remainder moved to the
  other axle; drive gets only what is left inside 0.85 of the circle (lateral grip first). A wheel-slip limiter (ABS/traction control) scales an axle's torque down when its
  worst wheel's slip ratio exceeds ``slip_soft`` (to zero at ``slip_hard``).
- Everything is clipped to the vehicle's control box (``control_lower``/``control_upper``).

The controller uses only what a car measures (state: pose, velocities, wheel speeds) and the plan;
it never calls the tire model online. Its parameters (axle cornering stiffness) are computed once
from the vehicle's tire.
"""

from __future__ import annotations

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np

from .model import IOMEGA, IPSI, IVX, IVY, IX, IY, IYAW, derivatives, step
from .tire import magic_formula_forces
from .vehicle import GRAVITY_MPS2, VehicleParams

REF_FIELDS = ("x_m", "y_m", "heading_rad", "kappa_1pm", "v_mps", "ax_mps2", "dist_m")


@dataclasses.dataclass(frozen=True)
class TrackingGains:
    """Gains of the low-level controller (all SI)."""

    omega_n_radps: float = 1.6
    """Natural frequency of the lateral-error loop, rad/s: well below the yaw/tire modes (~2-3 Hz
    at speed), above the 10 Hz replanning's correction rate (a new plan every 0.1 s)."""
    zeta: float = 0.9
    """Damping ratio of the lateral-error loop (little overshoot on a corner exit)."""
    integral_rate_1ps: float = 0.3
    """Integral action as a fraction of the lateral gain per second: the integral's steer grows by
    k_e * integral_rate * e per second (its corner frequency, 0.3 rad/s, sits well below omega_n =
    1.6 rad/s). With the nonlinear slip feedforward there is little offset left to remove, and 0.6
    wound up during the entry transient of a 0.6 g circle and overshot (0.24 m, 7 s period)."""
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
    """Lateral acceleration the plant holds in a steady turn, m/s^2 (0.85 g: the berline's steady
    limit with the book tire is about 8.6-8.7; the envelope's beta = 9.0 is the union over initial
    side-slip). Planned speeds beyond sqrt(this / |kappa|) on the plan's path are lowered."""
    v_floor_mps: float = 5.0
    """Speed below which the scheduled lateral gains stop growing, m/s."""
    friction_estimate: float = 1.0
    """Friction the force distribution assumes (the book tire's peak is 0.94-1.01 laterally and
    about 1.2 longitudinally), dimensionless; the slip limiter catches what it overestimates."""
    slip_soft: float = 0.10
    """Slip ratio magnitude where the slip limiter starts reducing an axle's torque."""
    slip_hard: float = 0.20
    """Slip ratio magnitude where the slip limiter has removed all of an axle's torque."""
    beta_soft_rad: float = 0.04
    """Side-slip angle where the rear brakes start to come off, rad (2.3 deg)."""
    beta_hard_rad: float = 0.08
    """Side-slip angle where the rear brakes are fully off, rad (4.6 deg)."""
    drive_friction_share: float = 0.85
    """Drive force on an axle is limited to what is left inside this share of its friction circle
    beside the lateral force the turn needs (lateral grip first; braking keeps the full circle)."""
    nonlinear_slip: bool = True
    """Steering feedforward and model side-slip from the tire's nonlinear steady-state slip angles
    (:func:`axle_slip_tables`); False: the linear car (understeer gradient, cornering stiffness)."""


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


def axle_cornering_stiffness(vehicle: VehicleParams) -> tuple[float, float]:
    """Front and rear axle cornering stiffness at the static loads, N/rad (two tires each)."""
    fzf, _, fzr, _ = vehicle.static_wheel_loads_n
    a = 1e-3
    out = []
    for fz in (fzf, fzr):
        _, fy_p = magic_formula_forces(jnp.asarray(0.0), jnp.asarray(a), jnp.asarray(fz), 1.0, vehicle.tire)
        _, fy_m = magic_formula_forces(jnp.asarray(0.0), jnp.asarray(-a), jnp.asarray(fz), 1.0, vehicle.tire)
        out.append(2.0 * abs(float(fy_p - fy_m)) / (2 * a))
    return out[0], out[1]


@functools.lru_cache(maxsize=16)
def braking_capability(vehicle: VehicleParams, mu: float = 1.0) -> float:
    """Straight-line deceleration the plant can hold, m/s^2 (positive), with a 5 % margin.

    Front: the brake torque limit 2 |T_f,min| / r_w or the front tires' grip under load transfer,
    whichever is lower; rear likewise (the rear unloads as the car pitches forward). For the
    berline the front brakes bind: 2 x 1500 / 0.313 = 9.6 kN + rear ~3.9 kN = 7.4 m/s^2, well
    short of the envelope's a_X^min = -9.3 m/s^2 (reached only with steering, see REFERENCE).
    """
    m, g, h, L = vehicle.mass_kg, GRAVITY_MPS2, vehicle.cog_height_m, vehicle.wheelbase_m
    a = mu * g
    for _ in range(30):  # fixed point: the loads depend on the deceleration
        fzf = m * (g * vehicle.lr_m + h * a) / L
        fzr = m * (g * vehicle.lf_m - h * a) / L
        ff = min(2.0 * -vehicle.torque_front_min_nm / vehicle.wheel_radius_m, mu * max(fzf, 0.0))
        fr = min(2.0 * -vehicle.torque_rear_min_nm / vehicle.wheel_radius_m, mu * max(fzr, 0.0))
        a = (ff + fr) / m
    return 0.95 * a


@functools.lru_cache(maxsize=16)
def side_slip_gradient(vehicle: VehicleParams) -> float:
    """M l_f / (L C_r), s^2/m: the linear car's CoM side-slip falls by this times a_y (rad)."""
    _, cr = axle_cornering_stiffness(vehicle)
    return vehicle.mass_kg * vehicle.lf_m / (vehicle.wheelbase_m * cr)


@functools.lru_cache(maxsize=16)
def understeer_gradient(vehicle: VehicleParams) -> float:
    """Linear understeer gradient K_us = M/L (l_r/C_f - l_f/C_r), rad per (m/s^2)."""
    cf, cr = axle_cornering_stiffness(vehicle)
    return vehicle.mass_kg / vehicle.wheelbase_m * (vehicle.lr_m / cf - vehicle.lf_m / cr)


SLIP_TABLE_POINTS = 48
"""Points of the steady-state slip-angle tables (see :func:`axle_slip_tables`)."""


@functools.lru_cache(maxsize=16)
def axle_slip_tables(vehicle: VehicleParams) -> tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]:
    """Steady-state slip angles of each axle against the lateral acceleration, from the tire curve.

    Returns (a_y grid m/s^2, front slip rad, rear slip rad): in a steady turn at lateral
    acceleration a_y the front axle carries M a_y l_r / L and the rear M a_y l_f / L; each slip is
    the inverse of the axle's pure-lateral force curve (two tires at the static loads) up to 99 %
    of the weaker axle's peak, the value there beyond it. At small a_y this is the linear car
    (alpha = M a_y l / (L C)); near the limit the slip grows much faster (the berline's rear axle
    needs 0.11 rad at 8.3 m/s^2 where the linear model says 0.07), which the steering feedforward
    (delta = L kappa + alpha_f - alpha_r) and the model side-slip (beta = l_r kappa - alpha_r) of
    :func:`control_law` need: with the linear values the heading feedback held the car's nose
    out of a limit turn and the plant delivered 6.6 of the 8.4 m/s^2 planned (Spielberg
    s = 2770 m).
    """
    fzf, _, fzr, _ = vehicle.static_wheel_loads_n
    alpha = np.linspace(0.0, np.radians(20.0), 401)
    m, L = vehicle.mass_kg, vehicle.wheelbase_m
    ay_axle = []
    for fz, lever in ((fzf, vehicle.lr_m), (fzr, vehicle.lf_m)):
        _, fy = magic_formula_forces(jnp.zeros_like(alpha), jnp.asarray(alpha), jnp.full_like(alpha, fz), 1.0, vehicle.tire)
        ay = 2.0 * np.abs(np.asarray(fy)) * L / (m * lever)  # a_y this axle supports at each slip
        peak = int(np.argmax(ay))
        ay_axle.append((np.maximum.accumulate(ay[:peak + 1]), alpha[:peak + 1]))
    ay_top = 0.99 * min(a[0][-1] for a in ay_axle)
    grid = np.linspace(0.0, ay_top, SLIP_TABLE_POINTS)
    tables = [np.interp(grid, a, al) for a, al in ay_axle]
    return tuple(map(float, grid)), tuple(map(float, tables[0])), tuple(map(float, tables[1]))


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


def control_law(vehicle: VehicleParams, gains: TrackingGains, k_us: float, state, ref, integral, mu_dt,
                ref_dt_s: float = 0.01, brake_cap_mps2: float = 7.0, k_beta: float = 0.0, slip_tables=None):
    """One evaluation of the controller: returns (control (3,), new integral, diagnostics (2,) = e, e_chi).

    ``mu_dt`` = controller period dt (s) for the integral; ``ref_dt_s`` the time spacing of the
    reference samples (s), used for the feedforward's preview. ``slip_tables``: the output of
    :func:`axle_slip_tables` (nonlinear steady-state slips); None uses the linear car
    (``k_us``, ``k_beta``).
    """
    x, y, psi = state[IX], state[IY], state[IPSI]
    vx, vy, r = state[IVX], state[IVY], state[IYAW]
    k, lam = _project(ref, x, y)
    at = lambda row: ref[row, k] + lam * (ref[row, k + 1] - ref[row, k])  # noqa: E731
    xr, yr, hr, kappa, v_ref, ax_ref, dist = (at(j) for j in range(7))
    m_ref = ref.shape[1]
    pos = jnp.clip(k + lam + gains.preview_s / ref_dt_s, 0.0, m_ref - 1.0)
    kp = jnp.clip(jnp.floor(pos).astype(jnp.int32), 0, m_ref - 2)
    kappa_ff = ref[3, kp] + (pos - kp) * (ref[3, kp + 1] - ref[3, kp])
    e = -(x - xr) * jnp.sin(hr) + (y - yr) * jnp.cos(hr)
    # Heading error against the path tangent, corrected by the side-slip a linear car holds on this
    # path (beta_ss = l_r kappa - M l_f v^2 kappa / (L C_r)). Using the measured side-slip instead
    # (the course angle) makes the loop blind to a spin: the nose rotates while the course stays.
    if slip_tables is None:
        alpha_r = k_beta * vx * vx * kappa
    else:
        grid, slip_f, slip_r = (jnp.asarray(t) for t in slip_tables)
        ay_here = vx * vx * kappa
        alpha_r = jnp.sign(ay_here) * jnp.interp(jnp.abs(ay_here), grid, slip_r)
    beta_ss = vehicle.lr_m * kappa - alpha_r
    beta_meas = jnp.arctan2(vy, jnp.maximum(vx, 0.1))
    w = gains.measured_slip_weight
    beta_used = w * beta_meas + (1.0 - w) * beta_ss
    e_chi = jnp.arctan2(jnp.sin(psi + beta_used - hr), jnp.cos(psi + beta_used - hr))

    # ---- steering: feedforward + pole placement on e'' = v^2/(L + K_us v^2) delta ----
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
        ay_ff = vx * vx * kappa_ff
        mag = jnp.abs(ay_ff)
        delta_ff = L * kappa_ff + jnp.sign(ay_ff) * (jnp.interp(mag, grid, slip_f) - jnp.interp(mag, grid, slip_r))
    delta = delta_ff - k_e * e - k_chi * e_chi + integral - gains.yaw_damping_s * (r - vx * kappa)
    delta = jnp.clip(delta, -vehicle.steer_max_rad, vehicle.steer_max_rad)

    # ---- longitudinal: force demand ----
    m, rw, h, g = vehicle.mass_kg, vehicle.wheel_radius_m, vehicle.cog_height_m, GRAVITY_MPS2
    # Braking look-ahead: the highest speed from which every planned speed ahead on this plan can
    # still be met braking at the plant's own capability. A planner whose model brakes harder than
    # the plant (the envelope's a_X^min needs steering) is followed by braking earlier.
    # The planned speeds are first capped where the plan's path curvature asks more lateral
    # acceleration than the plant holds (path first, speed second).
    ahead = ref[6] - dist
    v_lat = jnp.sqrt(gains.lateral_capability_mps2 / jnp.maximum(jnp.abs(ref[3]), 1e-6))
    v_plan = jnp.minimum(ref[4], v_lat)
    v_reach = jnp.sqrt(v_plan**2 + 2.0 * brake_cap_mps2 * jnp.maximum(ahead, 0.0))
    # Only points at least 1 m ahead: nearer ones (and those just behind) are the speed loop's job.
    # With points from 0.5 m behind, a car a few cm/s above an accelerating plan's speed at the
    # point it had just passed got full braking, then full drive the next period (bang-bang):
    # the kinematic planner's car sat at 3.9 m/s for 400 s on Spielberg.
    v_allow = jnp.min(jnp.where(ahead >= 1.0, v_reach, jnp.inf))
    v_target = jnp.minimum(v_ref, v_allow)
    a_cmd = ax_ref + gains.speed_gain_1ps * (v_target - vx)
    a_cmd = jnp.where(vx > v_allow, jnp.minimum(a_cmd, -brake_cap_mps2 - gains.speed_gain_1ps * (vx - v_allow)), a_cmd)
    ay_est = vx * vx * kappa
    drag = 0.5 * vehicle.air_density_kgpm3 * vehicle.drag_area_m2 * vx * jnp.abs(vx)
    rolling = vehicle.tire.qsy1 * m * g
    f_total = m * a_cmd + drag + rolling  # body-frame force the tires must give, N
    fyf = m * ay_est * vehicle.lr_m / L   # front axle lateral force the turn needs, N
    fyr = m * ay_est * vehicle.lf_m / L
    fzf = m * (g * vehicle.lr_m - h * a_cmd) / L
    fzr = m * (g * vehicle.lf_m + h * a_cmd) / L
    mu_e = gains.friction_estimate
    cap_f = 0.9 * jnp.sqrt(jnp.maximum((mu_e * fzf) ** 2 - fyf**2, 0.0))
    cap_r = 0.9 * jnp.sqrt(jnp.maximum((mu_e * fzr) ** 2 - fyr**2, 0.0))
    # Drive (not braking) gets only what is left inside a smaller circle: lateral grip first. At the
    # full circle the front-driven berline pulled 1.9 m/s^2 out of a limit turn and its lateral
    # acceleration fell 1 m/s^2 short of the plan, taking it off the track at the exit.
    k_d = gains.drive_friction_share
    drive_cap_f = jnp.sqrt(jnp.maximum((k_d * mu_e * fzf) ** 2 - fyf**2, 0.0))
    drive_cap_r = jnp.sqrt(jnp.maximum((k_d * mu_e * fzr) ** 2 - fyr**2, 0.0))
    # The actuators' own limits (two wheels per axle) bound what an axle can take, so a front brake
    # at its torque limit hands the rest to the rear (up to the rear's friction cap).
    drive_now = f_total >= 0.0
    lim_f = 2.0 * jnp.where(drive_now, vehicle.torque_front_max_nm, -vehicle.torque_front_min_nm) / rw
    lim_r = 2.0 * jnp.where(drive_now, vehicle.torque_rear_max_nm, -vehicle.torque_rear_min_nm) / rw
    cap_f = jnp.minimum(jnp.where(drive_now, jnp.minimum(cap_f, drive_cap_f), cap_f), lim_f)
    cap_r = jnp.minimum(jnp.where(drive_now, jnp.minimum(cap_r, drive_cap_r), cap_r), lim_r)

    # Drive: split by the axles' torque limits (front-wheel drive: all front).
    tmax_f, tmax_r = vehicle.torque_front_max_nm, vehicle.torque_rear_max_nm
    share_drive_f = tmax_f / max(tmax_f + tmax_r, 1e-9)
    # Brake: split by the dynamic axle loads, each capped by its friction remainder.
    share_brake_f = jnp.clip(fzf / (fzf + fzr), 0.0, 1.0)
    share_f = jnp.where(f_total >= 0.0, share_drive_f, share_brake_f)
    ff_raw = f_total * share_f
    fr_raw = f_total - ff_raw
    ff = jnp.clip(ff_raw, -cap_f, cap_f)
    fr = jnp.clip(fr_raw, -cap_r, cap_r)
    # Move what one axle cannot transmit to the other (braking only: drive goes where the motor is).
    braking = f_total < 0.0
    fr = jnp.where(braking, jnp.clip(fr + (ff_raw - ff), -cap_r, cap_r), fr)
    ff = jnp.where(braking, jnp.clip(ff + (fr_raw - jnp.clip(fr_raw, -cap_r, cap_r)), -cap_f, cap_f), ff)
    # Steered front wheels: F_x,body = F_xw cos(delta) - F_yw sin(delta).
    ffw = (ff + fyf * jnp.sin(delta)) / jnp.cos(delta)
    inertia = vehicle.wheel_inertia_kgm2 * a_cmd / rw  # torque to spin each wheel up with the car
    t_f = 0.5 * ffw * rw + inertia
    t_r = 0.5 * fr * rw + inertia

    # Slip limiter (ABS / traction control) from the wheel-speed sensors.
    omega = state[IOMEGA]
    cs, sn = jnp.cos(delta), jnp.sin(delta)
    lw = vehicle.half_track_m
    vxw = jnp.stack([
        (vx + r * lw) * cs + (vy + r * vehicle.lf_m) * sn,
        (vx - r * lw) * cs + (vy + r * vehicle.lf_m) * sn,
        vx + r * lw,
        vx - r * lw,
    ])
    slip = jnp.abs(rw * omega - vxw) / jnp.maximum(jnp.abs(vxw), 1.0)
    span = gains.slip_hard - gains.slip_soft
    scale_f = jnp.clip((gains.slip_hard - jnp.maximum(slip[0], slip[1])) / span, 0.0, 1.0)
    scale_r = jnp.clip((gains.slip_hard - jnp.maximum(slip[2], slip[3])) / span, 0.0, 1.0)
    # Stability: rear brakes come off as the side-slip angle grows (a sliding rear axle has no
    # lateral grip to spare), from full at beta_soft to none at beta_hard.
    beta = jnp.abs(jnp.arctan2(vy, jnp.maximum(vx, 0.1)))
    scale_beta = jnp.clip((gains.beta_hard_rad - beta) / (gains.beta_hard_rad - gains.beta_soft_rad), 0.0, 1.0)
    t_f = t_f * scale_f
    t_r = t_r * scale_r * jnp.where(t_r < 0.0, scale_beta, 1.0)

    lo, hi = vehicle.control_lower, vehicle.control_upper
    t_f = jnp.clip(t_f, lo[0], hi[0])
    t_r = jnp.clip(t_r, lo[1], hi[1])
    control = jnp.stack([t_f, t_r, delta])
    return control, integral, jnp.stack([e, e_chi])


LOG_FIELDS = ("lateral_error_m", "course_error_rad", "ax_mps2", "ay_mps2")
"""Per-step diagnostics the period integrator returns beside states and controls."""


@functools.partial(jax.jit, static_argnames=("vehicle", "gains", "k_us", "n_steps", "dt_s", "ref_dt_s", "brake_cap_mps2"))
def run_period(vehicle: VehicleParams, gains: TrackingGains, k_us: float, state0, integral0, ref, mu,
               n_steps: int, dt_s: float = 1e-3, ref_dt_s: float = 0.01, brake_cap_mps2: float = 7.0):
    with jax.ensure_compile_time_eval():  # a constant of the vehicle, not traced
        k_beta = side_slip_gradient(vehicle)
        slip_tables = axle_slip_tables(vehicle) if gains.nonlinear_slip else None
    """Integrate the plant n_steps of dt_s (s) with the controller in the loop (both at dt_s).

    Returns (final state, final integral, states (n_steps, 14) after each step, controls
    (n_steps, 3) applied during each step, logs (n_steps, 4) in LOG_FIELDS order: lateral and
    course errors at the start of the step, physical body-frame CoM accelerations during it).
    """
    ref = jnp.asarray(ref, state0.dtype)
    mu = jnp.asarray(mu, state0.dtype)

    def body(carry, _):
        s, integ = carry
        u, integ, diag = control_law(vehicle, gains, k_us, s, ref, integ, dt_s, ref_dt_s, brake_cap_mps2, k_beta,
                                      slip_tables)
        d = derivatives(vehicle, s, u, mu)
        ax = d[IVX] - s[IYAW] * s[IVY]
        ay = d[IVY] + s[IYAW] * s[IVX]
        s_next = step(vehicle, s, u, mu, dt_s)
        return (s_next, integ), (s_next, u, jnp.concatenate([diag, jnp.stack([ax, ay])]))

    (s_end, integ_end), (states, controls, logs) = jax.lax.scan(body, (state0, integral0), None, length=n_steps)
    return s_end, integ_end, states, controls, logs


__all__ = ["TrackingGains", "Reference", "reference_from_samples", "understeer_gradient", "braking_capability",
           "axle_cornering_stiffness", "axle_slip_tables", "control_law", "run_period", "LOG_FIELDS", "REF_FIELDS"]
