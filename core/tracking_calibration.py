"""What the tracking controller knows about its car, computed once from the vehicle's parameters and tire.

Axle cornering stiffness, the linear understeer and side-slip gradients, the steady-state slip
tables of the nonlinear tire curve, and the straight-line braking and drive the plant can hold (also the
planners' default deceleration bound). All are cached per vehicle: the controller never calls the
tire model online.
"""

from __future__ import annotations

import functools

import numpy as np

from ._compiled_eval import pure_slip_forces
from .tire import TireParams
from .vehicle import GRAVITY_MPS2, VehicleParams


def lateral_forces(tire: TireParams, alpha_rad, fz_n) -> np.ndarray:
    """Pure-slip lateral force F_y (N, float64) of one tire at ISO slip angles ``alpha_rad`` (rad)
    under loads ``fz_n`` (N) on a dry road, through one compiled program (``core._compiled_eval``)."""
    return pure_slip_forces(tire, 0.0, alpha_rad, fz_n)[1]


def axle_cornering_stiffness(vehicle: VehicleParams) -> tuple[float, float]:
    """Front and rear axle cornering stiffness at the static loads, N/rad (two tires each)."""
    fzf, _, fzr, _ = vehicle.static_wheel_loads_n
    a = 1e-3
    fy_p, fy_m = lateral_forces(vehicle.tire, [a, a, -a, -a], [fzf, fzr, fzf, fzr]).reshape(2, 2)
    front, rear = 2.0 * np.abs(fy_p - fy_m) / (2 * a)
    return float(front), float(rear)


@functools.lru_cache(maxsize=16)
def braking_capability(vehicle: VehicleParams, mu: float = 1.0) -> float:
    """Straight-line deceleration the plant can hold, m/s^2 (positive), with a 5 % margin.

    Front: the brake torque limit 2 |T_f,min| / r_w or the front tires' grip under load transfer,
    whichever is lower; rear likewise (the rear unloads as the car pitches forward).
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
def drive_capability(vehicle: VehicleParams, mu: float = 1.0) -> float:
    """Straight-line acceleration the plant's drive can give, m/s^2 (positive), before drag and rolling.

    Each driven axle gives 2 T_max / r_w or its tires' grip under load transfer (the rear loads up
    as the car pitches back), whichever is lower; the sum over the axles, divided by the mass.
    """
    m, g, h, L = vehicle.mass_kg, GRAVITY_MPS2, vehicle.cog_height_m, vehicle.wheelbase_m
    a = 0.0
    for _ in range(30):  # fixed point: the loads depend on the acceleration
        fzf = m * (g * vehicle.lr_m - h * a) / L
        fzr = m * (g * vehicle.lf_m + h * a) / L
        ff = min(2.0 * vehicle.torque_front_max_nm / vehicle.wheel_radius_m, mu * max(fzf, 0.0))
        fr = min(2.0 * vehicle.torque_rear_max_nm / vehicle.wheel_radius_m, mu * max(fzr, 0.0))
        a = (ff + fr) / m
    return a


@functools.lru_cache(maxsize=16)
def straight_line_drive(vehicle: VehicleParams, mu: float = 1.0) -> tuple[float, float]:
    """The car's full-drive acceleration on a straight at speed v, a_0 - k v^2 (m/s^2): returns
    (a_0 in m/s^2, k in 1/m).

    :func:`drive_capability` (the drive torques or the driven tires' grip) less the rolling
    resistance, less the air drag 0.5 rho C_d A v^2, all over the mass plus the four wheels' inertia
    (I_w / r_w^2 each, spun up with the car). This is the engine's side of a_X^max(v): a convex
    approximation's polynomial is fitted over its speed range (the paper's over 5-40 m/s) and,
    extrapolated to a fast circuit's 60-85 m/s, asks 0.5-1.2 m/s^2 more than the berline's drive
    gives against its drag.
    """
    m, g = vehicle.mass_kg, GRAVITY_MPS2
    m_eff = m + 4.0 * vehicle.wheel_inertia_kgm2 / vehicle.wheel_radius_m**2
    a0 = (m * drive_capability(vehicle, mu) - vehicle.tire.qsy1 * m * g) / m_eff
    k = 0.5 * vehicle.air_density_kgpm3 * vehicle.drag_area_m2 / m_eff
    return float(a0), float(k)


def road_capabilities(vehicle: VehicleParams, mu: float, friction_estimate: float = 1.0) -> tuple[float, float]:
    """(braking, drive) straight-line capabilities the tracking controller uses on a road of
    friction ``mu``, m/s^2, to the mm/s^2: :func:`braking_capability` at mu and
    :func:`drive_capability` at ``friction_estimate`` (``TrackingGains.friction_estimate``) times mu."""
    return (round(float(braking_capability(vehicle, mu)), 3),
            round(float(drive_capability(vehicle, friction_estimate * mu)), 3))


UNDERSTEER_TABLE_POINTS = 25
"""Points of the dynamic understeer-gradient table (see :func:`dynamic_understeer_table`)."""


@functools.lru_cache(maxsize=16)
def dynamic_understeer_table(vehicle: VehicleParams) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """Linear understeer gradient against the longitudinal acceleration: (a_x grid m/s^2, K_us rad per m/s^2).

    Braking moves load M h a_x / L to the front: the axles' cornering stiffness follows their
    loads through the tire's load sensitivity, and K_us = M/L (l_r/C_f - l_f/C_r) falls. A car
    that is neutral at rest (a tire whose cornering stiffness is proportional to its load) is
    then oversteering, with a critical speed sqrt(L / -K_us). Grid: +-1 g.
    """
    m, g, h, L = vehicle.mass_kg, GRAVITY_MPS2, vehicle.cog_height_m, vehicle.wheelbase_m
    fzf, _, fzr, _ = vehicle.static_wheel_loads_n
    grid = np.linspace(-g, g, UNDERSTEER_TABLE_POINTS)
    shift = m * h * grid / (2.0 * L)  # per wheel, N
    a = 1e-3
    stiffness = []
    for fz in (np.maximum(fzf - shift, 1.0), np.maximum(fzr + shift, 1.0)):
        fy_p, fy_m = lateral_forces(vehicle.tire, np.r_[np.full(fz.size, a), np.full(fz.size, -a)],
                                    np.r_[fz, fz]).reshape(2, -1)
        stiffness.append(2.0 * np.abs(fy_p - fy_m) / (2 * a))
    k_us = m / L * (vehicle.lr_m / stiffness[0] - vehicle.lf_m / stiffness[1])
    return tuple(map(float, grid)), tuple(map(float, k_us))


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
    (alpha = M a_y l / (L C)); near the limit the slip grows much faster, which the steering
    feedforward (delta = L kappa + alpha_f - alpha_r) and the model side-slip (beta = l_r kappa -
    alpha_r) of :func:`control_law` need.
    """
    fzf, _, fzr, _ = vehicle.static_wheel_loads_n
    alpha = np.linspace(0.0, np.radians(20.0), 401)
    m, L = vehicle.mass_kg, vehicle.wheelbase_m
    ay_axle = []
    for fz, lever in ((fzf, vehicle.lr_m), (fzr, vehicle.lf_m)):
        fy = lateral_forces(vehicle.tire, alpha, fz)
        ay = 2.0 * np.abs(fy) * L / (m * lever)  # a_y this axle supports at each slip
        peak = int(np.argmax(ay))
        ay_axle.append((np.maximum.accumulate(ay[: peak + 1]), alpha[: peak + 1]))
    ay_top = 0.99 * min(a[0][-1] for a in ay_axle)
    grid = np.linspace(0.0, ay_top, SLIP_TABLE_POINTS)
    tables = [np.interp(grid, a, al) for a, al in ay_axle]
    return tuple(map(float, grid)), tuple(map(float, tables[0])), tuple(map(float, tables[1]))


__all__ = [
    "SLIP_TABLE_POINTS",
    "lateral_forces",
    "UNDERSTEER_TABLE_POINTS",
    "axle_cornering_stiffness",
    "axle_slip_tables",
    "braking_capability",
    "drive_capability",
    "dynamic_understeer_table",
    "road_capabilities",
    "side_slip_gradient",
    "straight_line_drive",
    "understeer_gradient",
]
