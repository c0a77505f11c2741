"""The longitudinal half of the tracking controller: the acceleration it asks for, the axle forces
that deliver it within each axle's friction circle, and the wheel torques (split, slip limiter,
rear-brake release on side-slip). Pure jnp, jitted inside :func:`nearlimits.core.tracking_period.run_period`;
:func:`nearlimits.core.tracking.control_law` calls these after the steering pieces.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import jax.numpy as jnp

from .model import IOMEGA, IVX, IVY, IYAW
from .vehicle import GRAVITY_MPS2, VehicleParams

if TYPE_CHECKING:  # the gains are defined beside the controller that imports this module
    from .tracking import TrackingGains


def acceleration_command(gains: TrackingGains, ref, vx, v_ref, ax_ref, dist, brake_cap_mps2: float, road_mu=1.0):
    """Longitudinal acceleration demand, m/s^2: planned a_x + speed feedback, under a braking look-ahead.

    The look-ahead is the highest speed from which every planned speed ahead on this plan can still
    be met braking at the plant's own capability ``brake_cap_mps2`` (a planner whose model brakes
    harder than the plant is followed by braking earlier). Planned speeds are first capped where
    the plan's path curvature asks more lateral acceleration than the plant holds on this road
    (``lateral_capability_mps2`` times ``road_mu``; path first, speed second). Only points at least
    1 m ahead count: nearer ones are the speed loop's job.
    """
    ahead = ref[6] - dist
    v_lat = jnp.sqrt(gains.lateral_capability_mps2 * road_mu / jnp.maximum(jnp.abs(ref[3]), 1e-6))
    v_plan = jnp.minimum(ref[4], v_lat)
    v_reach = jnp.sqrt(v_plan**2 + 2.0 * brake_cap_mps2 * jnp.maximum(ahead, 0.0))
    v_allow = jnp.min(jnp.where(ahead >= 1.0, v_reach, jnp.inf))
    v_target = jnp.minimum(v_ref, v_allow)
    a_cmd = ax_ref + gains.speed_gain_1ps * (v_target - vx)
    return jnp.where(vx > v_allow, jnp.minimum(a_cmd, -brake_cap_mps2 - gains.speed_gain_1ps * (vx - v_allow)), a_cmd)


def load_acceleration(a_cmd, brake_cap_mps2, drive_cap_mps2):
    """The longitudinal acceleration the load transfer is estimated from, m/s^2: the demand clipped
    to what the car can reach on this road (its braking and drive capabilities,
    :func:`braking_capability` and :func:`drive_capability` at the road's mu). Far behind its plan
    the demand reached ~26 m/s^2, which put all the load on one axle (no drive for the berline)."""
    return jnp.clip(a_cmd, -brake_cap_mps2, drive_cap_mps2)


def axle_forces(vehicle: VehicleParams, gains: TrackingGains, vx, kappa, a_cmd, brake_cap_mps2, road_mu,
                drive_cap_mps2):
    """Longitudinal forces (front, rear, N) that deliver ``a_cmd`` against drag and rolling
    resistance, and the front axle's lateral force (N) the turn needs. ``brake_cap_mps2`` and
    ``drive_cap_mps2`` are the car's straight-line capabilities on this road (m/s^2, positive),
    ``road_mu`` its friction coefficient.

    Each axle is capped by what its tires can still transmit beside the lateral force they carry
    (friction circle at ``gains.friction_estimate`` times ``road_mu`` with a 0.9 margin; drive only inside
    ``gains.drive_friction_share`` of it, lateral grip first) and by its actuators' limits. Drive
    is split in the ratio of the axles' torque limits, braking by the dynamic axle loads with what
    one axle cannot transmit moved to the other (drive goes where the motor is).
    """
    m, rw, h, g = vehicle.mass_kg, vehicle.wheel_radius_m, vehicle.cog_height_m, GRAVITY_MPS2
    L = vehicle.wheelbase_m
    ay_est = vx * vx * kappa
    drag = 0.5 * vehicle.air_density_kgpm3 * vehicle.drag_area_m2 * vx * jnp.abs(vx)
    rolling = vehicle.tire.qsy1 * m * g
    f_total = m * a_cmd + drag + rolling  # body-frame force the tires must give, N
    fyf = m * ay_est * vehicle.lr_m / L  # front axle lateral force the turn needs, N
    fyr = m * ay_est * vehicle.lf_m / L
    a_load = load_acceleration(a_cmd, brake_cap_mps2, drive_cap_mps2)
    fzf = m * (g * vehicle.lr_m - h * a_load) / L
    fzr = m * (g * vehicle.lf_m + h * a_load) / L
    mu_e = gains.friction_estimate * road_mu
    cap_f = 0.9 * jnp.sqrt(jnp.maximum((mu_e * fzf) ** 2 - fyf**2, 0.0))
    cap_r = 0.9 * jnp.sqrt(jnp.maximum((mu_e * fzr) ** 2 - fyr**2, 0.0))
    k_d = gains.drive_friction_share
    drive_cap_f = jnp.sqrt(jnp.maximum((k_d * mu_e * fzf) ** 2 - fyf**2, 0.0))
    drive_cap_r = jnp.sqrt(jnp.maximum((k_d * mu_e * fzr) ** 2 - fyr**2, 0.0))
    drive_now = f_total >= 0.0
    lim_f = 2.0 * jnp.where(drive_now, vehicle.torque_front_max_nm, -vehicle.torque_front_min_nm) / rw
    lim_r = 2.0 * jnp.where(drive_now, vehicle.torque_rear_max_nm, -vehicle.torque_rear_min_nm) / rw
    cap_f = jnp.minimum(jnp.where(drive_now, jnp.minimum(cap_f, drive_cap_f), cap_f), lim_f)
    cap_r = jnp.minimum(jnp.where(drive_now, jnp.minimum(cap_r, drive_cap_r), cap_r), lim_r)
    tmax_f, tmax_r = vehicle.torque_front_max_nm, vehicle.torque_rear_max_nm
    share_drive_f = tmax_f / jnp.maximum(tmax_f + tmax_r, 1e-9)
    share_brake_f = jnp.clip(fzf / (fzf + fzr), 0.0, 1.0)
    share_f = jnp.where(f_total >= 0.0, share_drive_f, share_brake_f)
    ff_raw = f_total * share_f
    fr_raw = f_total - ff_raw
    ff = jnp.clip(ff_raw, -cap_f, cap_f)
    fr = jnp.clip(fr_raw, -cap_r, cap_r)
    braking = f_total < 0.0
    fr = jnp.where(braking, jnp.clip(fr + (ff_raw - ff), -cap_r, cap_r), fr)
    ff = jnp.where(braking, jnp.clip(ff + (fr_raw - jnp.clip(fr_raw, -cap_r, cap_r)), -cap_f, cap_f), ff)
    return ff, fr, fyf


def _kept(x, soft, hard):
    """The share of a torque a limiter keeps at ``x``: 1 up to ``soft``, 0 from ``hard``, linear between."""
    return jnp.clip((hard - x) / (hard - soft), 0.0, 1.0)


def wheel_torques(vehicle: VehicleParams, gains: TrackingGains, state, delta, ff, fr, fyf, a_cmd):
    """Per-wheel torques (front, rear, N m) for the axle forces, through the slip limiter.

    The steered front wheels' lateral force has a component -F_yf sin(delta) against the motion:
    compensated. The wheels' own inertia is spun up with the car. A slip limiter (ABS / traction
    control, from the wheel-speed sensors) scales an axle's torque down between ``slip_soft`` and
    ``slip_hard``; the rear brakes come off as the side-slip angle grows from ``beta_soft_rad`` to
    ``beta_hard_rad`` (a sliding rear axle has no lateral grip to spare), and the brake torque they
    release goes to the front wheels, before the front slip limiter (brake-force distribution, as a
    car's EBD does): the deceleration the plan needs then still comes from the axle that has grip,
    instead of the car arriving at the corner too fast. Past ``spin_soft_rad`` the car is starting
    to spin: the front brakes come off too, fully at ``spin_hard_rad``, so that the load they move
    forward returns to the rear tires (stability before deceleration, as a car's ESC decides; at
    the end of Sochi's curved back straight, braking from 62 m/s, the car spun with them on).
    Clipped to the control box.
    """
    vx, vy, r = state[IVX], state[IVY], state[IYAW]
    rw = vehicle.wheel_radius_m
    # Steered front wheels: F_x,body = F_xw cos(delta) - F_yw sin(delta).
    ffw = (ff + fyf * jnp.sin(delta)) / jnp.cos(delta)
    inertia = vehicle.wheel_inertia_kgm2 * a_cmd / rw  # torque to spin each wheel up with the car
    t_f = 0.5 * ffw * rw + inertia
    t_r = 0.5 * fr * rw + inertia
    omega = state[IOMEGA]
    cs, sn = jnp.cos(delta), jnp.sin(delta)
    lw = vehicle.half_track_m
    vxw = jnp.stack(
        [
            (vx + r * lw) * cs + (vy + r * vehicle.lf_m) * sn,
            (vx - r * lw) * cs + (vy + r * vehicle.lf_m) * sn,
            vx + r * lw,
            vx - r * lw,
        ]
    )
    slip = jnp.abs(rw * omega - vxw) / jnp.maximum(jnp.abs(vxw), 1.0)
    scale_f = _kept(jnp.maximum(slip[0], slip[1]), gains.slip_soft, gains.slip_hard)
    scale_r = _kept(jnp.maximum(slip[2], slip[3]), gains.slip_soft, gains.slip_hard)
    beta = jnp.abs(jnp.arctan2(vy, jnp.maximum(vx, 0.1)))
    # the side-slip takes brake torque off the rear ...
    rear_kept = jnp.where(t_r < 0.0, _kept(beta, gains.beta_soft_rad, gains.beta_hard_rad), 1.0)
    t_f = (t_f + t_r * (1.0 - rear_kept)) * scale_f  # ... and the front wheels take it
    t_r = t_r * scale_r * rear_kept
    lo, hi = vehicle.control_lower, vehicle.control_upper
    t_f = jnp.clip(t_f, lo[0], hi[0])
    spin_kept = _kept(beta, gains.spin_soft_rad, gains.spin_hard_rad)  # then the front's, once the car spins
    return jnp.where(t_f < 0.0, t_f * spin_kept, t_f), jnp.clip(t_r, lo[1], hi[1])
