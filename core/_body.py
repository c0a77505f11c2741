"""The 9-DoF body (the paper's Section II): state layout, wheel forces, the equations of motion
(eqs. (1)-(3)) and the states the model accepts. Time integration is in ``_integration``; the
public API is re-exported by ``core.model``."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np

from . import _fastmath
from ._errors import StateError
from .tire import magic_formula_forces
from .vehicle import VehicleParams

STATE_NAMES = (
    "X", "Y", "psi", "vx", "vy", "yaw_rate", "roll", "roll_rate", "pitch", "pitch_rate",
    "omega_fl", "omega_fr", "omega_rl", "omega_rr",
)  # fmt: skip
"""Names of the 14 state components, in order."""
STATE_SIZE = len(STATE_NAMES)
WHEEL_NAMES = ("FL", "FR", "RL", "RR")
CONTROL_NAMES = ("torque_front_nm", "torque_rear_nm", "steer_rad")

IX, IY, IPSI, IVX, IVY, IYAW, IROLL, IROLLD, IPITCH, IPITCHD = range(10)
IOMEGA = slice(10, 14)

V_MIN_MPS = 0.5
"""Slowest initial longitudinal speed the model accepts, m/s."""
V_STOP_MPS = 0.3
"""Below this longitudinal speed a rollout freezes (standstill is outside the model), m/s."""
_OMEGA_BRAKE_RAD_S = 1.0
"""Brake and rolling-resistance torques are regularised over |omega| below this, rad/s."""
_V_EPS_MPS = 0.1
"""Guard on the slip-ratio and slip-angle denominators, m/s (the state never gets that slow)."""


def _wheel_geometry(vehicle: VehicleParams):
    """Wheel positions (x (4,), y (4,)) from the CoM, m, as tuples: plain floats for a
    VehicleParams, traced scalars for the sampler's traced vehicle (core.envelope)."""
    lf, lr, lw = vehicle.lf_m, vehicle.lr_m, vehicle.half_track_m
    return (lf, lf, -lr, -lr), (lw, -lw, lw, -lw)


def _fields_first(a):
    """(..., n) -> (n, ...). The kernels work field-major: each state field is one contiguous
    array over the batch, which XLA vectorises (a batch-major (B, 14) array would be read with a
    stride of 14). A single state (14,) is left as it is."""
    return jnp.moveaxis(a, -1, 0) if a.ndim > 1 else a


def _fields_last(a):
    return jnp.moveaxis(a, 0, -1) if a.ndim > 1 else a


def _per_wheel(values, dtype, batch_ndim: int):
    """A (4,) per-wheel constant shaped (4, 1, ..., 1) to broadcast against (4, *batch)."""
    return jnp.asarray(values, dtype).reshape((4,) + (1,) * batch_ndim)


def _wheel_forces_t(vehicle: VehicleParams, s, u, mu):
    """Field-major kernel of :func:`wheel_forces`: s (14, *batch), u (3, *batch) or (3,), mu scalar
    or (*batch); per-wheel results are (4, *batch)."""
    m = _fastmath.ops()
    dtype = s.dtype
    nb = s.ndim - 1
    x_np, y_np = _wheel_geometry(vehicle)
    x_w = _per_wheel(x_np, dtype, nb)
    y_w = _per_wheel(y_np, dtype, nb)
    vx, vy, r = s[IVX], s[IVY], s[IYAW]
    roll, roll_d, pitch, pitch_d = s[IROLL], s[IROLLD], s[IPITCH], s[IPITCHD]
    omega = s[IOMEGA]
    delta = u[2]

    # Suspension: corner i rises by zeta_i = y_i sin(theta) - x_i sin(phi) (positive extension).
    zeta = y_w * m.sin(roll) - x_w * m.sin(pitch)
    zeta_d = y_w * m.cos(roll) * roll_d - x_w * m.cos(pitch) * pitch_d
    fz_static = _per_wheel(vehicle.static_wheel_loads_n, dtype, nb)
    fz = jnp.maximum(
        fz_static - vehicle.suspension_stiffness_npm * zeta - vehicle.suspension_damping_nspm * zeta_d, 0.0
    )

    # Contact-point velocity in the body frame: V + psi_dot x r_i.
    vcx = vx - r * y_w
    vcy = vy + r * x_w
    # Only the front wheels steer: the rear ones get cos 0 = 1 and sin 0 = 0 exactly.
    cd, sd = m.cos(delta), m.sin(delta)
    one, zero = jnp.ones_like(cd), jnp.zeros_like(cd)
    cs = jnp.stack([cd, cd, one, one])
    sn = jnp.stack([sd, sd, zero, zero])
    vxw = vcx * cs + vcy * sn
    vyw = -vcx * sn + vcy * cs
    vxw_abs = jnp.maximum(jnp.abs(vxw), _V_EPS_MPS)
    # ISO slip angle (tan alpha = V_yw / |V_xw|); the paper's alpha = delta - atan(...) is its negative.
    if m.fast:
        inv_vxw = 1.0 / vxw_abs
        kappa = (vehicle.wheel_radius_m * omega - vxw) * inv_vxw
        alpha_iso = m.atan(vyw * inv_vxw)
    else:
        kappa = (vehicle.wheel_radius_m * omega - vxw) / vxw_abs
        alpha_iso = m.atan(vyw / vxw_abs)

    if vehicle.mirror_right_tires:
        # A right-hand tire is the left one mounted mirrored: F_y(alpha) = -F_y_left(-alpha).
        side = _per_wheel([1.0, -1.0, 1.0, -1.0], dtype, nb)
        fxw, fyw = magic_formula_forces(kappa, side * alpha_iso, fz, mu, vehicle.tire)
        fyw = side * fyw
    else:
        fxw, fyw = magic_formula_forces(kappa, alpha_iso, fz, mu, vehicle.tire)

    fx = fxw * cs - fyw * sn
    fy = fxw * sn + fyw * cs
    return {"fz": fz, "kappa": kappa, "alpha": -alpha_iso, "fxw": fxw, "fyw": fyw, "fx": fx, "fy": fy, "vxw": vxw}


def wheel_forces(vehicle: VehicleParams, state, control, mu):
    """Per-wheel quantities of a state: a dict of (4,) arrays, FL, FR, RL, RR.

    Keys: ``fz`` (normal load, N), ``kappa`` (slip ratio), ``alpha`` (paper-convention slip angle,
    rad, positive pushes the wheel left), ``fxw``/``fyw`` (wheel-frame forces, N), ``fx``/``fy``
    (body-frame forces, N), ``vxw`` (wheel-frame longitudinal speed, m/s).
    A batch of states (..., 14) with controls (..., 3) gives (..., 4) arrays.
    """
    control = jnp.asarray(control, state.dtype)
    w = _wheel_forces_t(vehicle, _fields_first(state), _fields_first(control), jnp.asarray(mu, state.dtype))
    return {k: _fields_last(v) for k, v in w.items()}


def _derivatives_t(vehicle: VehicleParams, s, u, mu):
    """Field-major kernel of :func:`derivatives`: s (14, *batch) -> (14, *batch)."""
    m = _fastmath.ops()
    dtype = s.dtype
    nb = s.ndim - 1
    w = _wheel_forces_t(vehicle, s, u, mu)
    x_np, y_np = _wheel_geometry(vehicle)
    x_w = _per_wheel(x_np, dtype, nb)
    y_w = _per_wheel(y_np, dtype, nb)
    mass = vehicle.mass_kg
    h = vehicle.cog_height_m
    vx, vy, r, psi = s[IVX], s[IVY], s[IYAW], s[IPSI]
    omega = s[IOMEGA]
    fx, fy, fz = w["fx"], w["fy"], w["fz"]
    sum_fx, sum_fy = jnp.sum(fx, axis=0), jnp.sum(fy, axis=0)

    drag = 0.5 * vehicle.air_density_kgpm3 * vehicle.drag_area_m2 * vx * jnp.abs(vx)
    dvx = r * vy + (sum_fx - drag) / mass
    dvy = -r * vx + sum_fy / mass
    # Yaw: l_f (F_y1 + F_y2) - l_r (F_y3 + F_y4) + l_w (F_x2 + F_x4 - F_x1 - F_x3) = sum(x_i F_yi - y_i F_xi).
    dr = jnp.sum(x_w * fy - y_w * fx, axis=0) / vehicle.yaw_inertia_kgm2
    # Roll and pitch of the body about its CoM, driven by suspension forces and ground forces at -Z.
    dfz = fz - _per_wheel(vehicle.static_wheel_loads_n, dtype, nb)
    droll_d = (jnp.sum(y_w * dfz, axis=0) + h * sum_fy) / vehicle.roll_inertia_kgm2
    dpitch_d = (-jnp.sum(x_w * dfz, axis=0) - h * sum_fx) / vehicle.pitch_inertia_kgm2

    # Wheel spin: I_r omega_dot = T_drive - T_brake - r_w F_xw - rolling resistance.
    torque = jnp.stack([u[0], u[0], u[1], u[1]])
    drive = jnp.maximum(torque, 0.0)
    brake = jnp.maximum(-torque, 0.0)
    friction_sign = jnp.clip(omega / _OMEGA_BRAKE_RAD_S, -1.0, 1.0)
    rolling = vehicle.tire.qsy1 * fz * vehicle.wheel_radius_m
    domega = (
        drive - (brake + rolling) * friction_sign - vehicle.wheel_radius_m * w["fxw"]
    ) / vehicle.wheel_inertia_kgm2

    cpsi, spsi = m.cos(psi), m.sin(psi)
    dX = vx * cpsi - vy * spsi
    dY = vx * spsi + vy * cpsi
    head = jnp.stack([dX, dY, r, dvx, dvy, dr, s[IROLLD], droll_d, s[IPITCHD], dpitch_d])
    return jnp.concatenate([head, domega], axis=0)


def derivatives(vehicle: VehicleParams, state, control, mu):
    """d(state)/dt of one state (14,), control (3,), friction mu: eqs. (1)-(3) of the paper.

    A batch of states (..., 14) with controls (..., 3) or (3,) gives (..., 14).
    """
    control = jnp.asarray(control, state.dtype)
    d = _derivatives_t(vehicle, _fields_first(state), _fields_first(control), jnp.asarray(mu, state.dtype))
    return _fields_last(d)


def initial_state(vehicle: VehicleParams, vx_mps: float, vy_mps: float = 0.0, dtype=jnp.float32):
    """The paper's initial state: at the origin, heading 0, body at rest in roll and pitch, wheels
    rolling without slip (omega_i = v_x0 / r_w for all four, whatever v_y0).

    Raises StateError for v_x0 below V_MIN_MPS (standstill and reversing are outside the model) or
    |v_y0| > v_x0.
    """
    check_speeds(vx_mps, vy_mps)
    s = np.zeros(STATE_SIZE)
    s[IVX] = vx_mps
    s[IVY] = vy_mps
    s[IOMEGA] = vx_mps / vehicle.wheel_radius_m
    return jnp.asarray(s, dtype)


def check_speeds(vx_mps: float, vy_mps: float = 0.0) -> None:
    """Reject initial speeds the model cannot handle, naming the bound."""
    if (
        not (isinstance(vx_mps, (int, float, np.floating)) and math.isfinite(vx_mps))
        or not V_MIN_MPS <= vx_mps <= 100.0
    ):
        raise StateError(
            f"vx: must be in [{V_MIN_MPS}, 100] m/s (standstill and reversing are outside the model), got {vx_mps}"
        )
    if not (isinstance(vy_mps, (int, float, np.floating)) and math.isfinite(vy_mps)) or abs(vy_mps) > vx_mps:
        raise StateError(f"vy: must be in [-vx, vx] = [{-vx_mps:g}, {vx_mps:g}] m/s, got {vy_mps}")


def check_control(vehicle: VehicleParams, torque_front_nm: float, torque_rear_nm: float, steer_rad: float) -> None:
    """Reject a control outside the vehicle's box U, naming the bound (degrees shown for steering)."""
    lo, hi = vehicle.control_lower, vehicle.control_upper
    names = ("tf", "tr", "steer")
    for name, value, a, b in zip(names, (torque_front_nm, torque_rear_nm, steer_rad), lo, hi, strict=True):
        if not math.isfinite(value) or not a - 1e-9 <= value <= b + 1e-9:
            if name == "steer":
                raise StateError(
                    f"steer: must be in [{math.degrees(a):g}, {math.degrees(b):g}] deg, got {math.degrees(value):g}"
                )
            raise StateError(f"{name}: must be in [{a:g}, {b:g}] N m, got {value:g}")
