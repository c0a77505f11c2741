"""The paper's 9-DoF vehicle body model (Section II), the one physics model of nearlimits.

The envelope sampler, the closed-loop plant and the dashboard all integrate these equations; the
planners' simplified models (``core.planners``) are separate on purpose.

State layout (a flat array, last axis of length 14, SI units, radians)::

    0 X          ground-frame CoM position, m
    1 Y          ground-frame CoM position, m
    2 psi        yaw angle, rad (CCW positive, seen from above)
    3 vx         body-frame longitudinal CoM velocity V_x, m/s
    4 vy         body-frame lateral CoM velocity V_y, m/s (positive to the left)
    5 yaw_rate   psi_dot, rad/s
    6 roll       theta, rad (positive: right side down, i.e. right-handed about x forward)
    7 roll_rate  theta_dot, rad/s
    8 pitch      phi, rad (positive: nose down, right-handed about y left)
    9 pitch_rate phi_dot, rad/s
    10-13 omega  wheel spin rates FL, FR, RL, RR, rad/s (positive rolling forward)

Control u = (T_f, T_r, delta): torque on each front wheel and on each rear wheel (N m, signed as
in the paper: positive drives, negative brakes) and the front steering angle (rad, positive left).

Modelling choices the paper leaves open (each documented where it is made):
- Brakes: a negative torque is a brake, a friction torque that opposes the wheel's rotation and
  saturates at |T| (regularised over |omega| < 1 rad/s); it stops a wheel but never spins it
  backwards, unlike the paper's literal signed torque.
- Slip ratio: the Magic Formula's kappa = (r_w omega - V_xw) / |V_xw| (the definition the
  coefficient set was identified with), not the paper's eq. (4) disjunction.
- Wheel-spin stiffness grows as 1/V: :func:`step` sub-divides the 1 ms step so that every RK4
  sub-step stays inside the stability region (see :func:`substeps_for_speed`).
- Below ``V_STOP_MPS`` the state is frozen (the model is singular at standstill) and flagged.
"""

from __future__ import annotations

import functools
import math

import jax
import jax.custom_batching
import jax.numpy as jnp
import numpy as np

from . import _fastmath
from ._errors import ParameterError, StateError
from .tire import magic_formula_forces
from .vehicle import GRAVITY_MPS2, VehicleParams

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
_RK4_STABLE = 2.5
"""Largest |lambda| dt per RK4 sub-step used (the real-axis stability limit is 2.785)."""
MAX_SUBSTEPS = 64
"""Most RK4 sub-steps per 1 ms step the model takes (the berline needs 29 at V_STOP_MPS, the BMW 10).
A condition that needs more (a very stiff tire, a very light wheel, at low speed) is refused by
:func:`substeps_for_speed` rather than integrated for minutes; the speed-adaptive path of
:func:`step` clips to it."""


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


_RK4_NODES = (0.0, 0.5, 0.5, 1.0)
_RK4_WEIGHTS = (1.0, 2.0, 2.0, 1.0)


def _rk4_t(vehicle: VehicleParams, s, u, mu, dt, stage_loop: bool | None = None):
    """One RK4 step, field-major. One state (14,) runs its four stages as a loop over one compiled
    derivative (``stage_loop`` None: for one state; True/False force a form): unrolled, XLA
    compiles the ~2500-op tire and body model four times per sub-step (about 3.5x the compile
    time, for the same run time). A batch keeps the unrolled stages, which XLA vectorises far
    better than a loop body. Both forms do the same arithmetic in the same order (they agree to
    float64 rounding). Measurements: BENCHMARKS.md."""
    if stage_loop if stage_loop is not None else s.ndim == 1:
        return _rk4_stage_loop(vehicle, s, u, mu, dt)
    f = functools.partial(_derivatives_t, vehicle)
    k1 = f(s, u, mu)
    k2 = f(s + 0.5 * dt * k1, u, mu)
    k3 = f(s + 0.5 * dt * k2, u, mu)
    k4 = f(s + dt * k3, u, mu)
    return s + (dt / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)


def _rk4_stage_loop(vehicle: VehicleParams, s, u, mu, dt):
    """:func:`_rk4_t` with its stages in a ``lax.scan``: k_i = f(s + c_i dt k_(i-1)), summed with
    weights 1, 2, 2, 1 (c_1 = 0 and k_0 = 0, so the first stage reads s itself)."""
    coef = jnp.stack([jnp.asarray(_RK4_NODES, s.dtype) * dt, jnp.asarray(_RK4_WEIGHTS, s.dtype)], axis=1)

    def stage(carry, c):
        k, total = carry
        k = _derivatives_t(vehicle, s + c[0] * k, u, mu)
        return (k, total + c[1] * k), None

    zero = jnp.zeros_like(s)
    (_, total), _ = jax.lax.scan(stage, (zero, zero), coef)
    return s + (dt / 6.0) * total


def rk4_step(vehicle: VehicleParams, state, control, mu, dt):
    """One classical RK4 step of length dt (s) with constant control (state (14,) or (..., 14))."""
    control = jnp.asarray(control, state.dtype)
    s = _rk4_t(vehicle, _fields_first(state), _fields_first(control), jnp.asarray(mu, state.dtype), dt)
    return _fields_last(s)


def _wheel_mode_rates(vehicle: VehicleParams, xp=math):
    """The two stiff rates of the wheel-spin mode: (bound on |d omega_dot / d omega| * V in 1/s * m/s
    from the tire's slip stiffness, the locked-wheel brake regularisation's rate in 1/s).

    d omega_dot / d omega = r_w^2 K_xkappa(F_z) / (I_r V); K_xkappa is taken at 1.5 x the heaviest
    static load to cover load transfer under braking and cornering. ``xp``: ``math`` for a vehicle
    of floats (Python arithmetic, as the sub-step count is chosen outside a program), ``jnp`` for one
    whose fields are traced inputs (``core._traced_params``).
    """
    maximum = max if xp is math else jnp.maximum
    t = vehicle.tire
    loads = vehicle.static_wheel_loads_n
    fz = 1.5 * maximum(maximum(loads[0], loads[1]), maximum(loads[2], loads[3]))
    fz0 = t.fz_nominal_n * t.lFzo
    dfz = (fz - fz0) / fz0
    k = fz * (t.pKx1 + t.pKx2 * dfz) * xp.exp(t.pKx3 * dfz) * t.lKx
    stiffness = vehicle.wheel_radius_m**2 * k / vehicle.wheel_inertia_kgm2
    brake = maximum(-vehicle.torque_front_min_nm, -vehicle.torque_rear_min_nm) / (
        _OMEGA_BRAKE_RAD_S * vehicle.wheel_inertia_kgm2
    )
    return stiffness, brake


def substeps_for_speed(vehicle: VehicleParams, v_mps: float, dt: float = 1e-3) -> int:
    """RK4 sub-steps per step of dt (s) that keep the wheel-spin mode stable at speed v (m/s).

    Raises ParameterError naming the speed when more than MAX_SUBSTEPS would be needed.
    """
    v = max(abs(v_mps), V_STOP_MPS)
    stiffness, brake = _wheel_mode_rates(vehicle)
    # The brake regularisation is stiff only for a locked wheel, where the tire's slope is nearly
    # flat; the two stiffnesses do not add.
    lam = max(stiffness / v, brake)
    n = max(1, math.ceil(lam * dt / _RK4_STABLE))
    if n > MAX_SUBSTEPS:
        raise ParameterError(
            "vx",
            f"at {v:g} m/s this vehicle's wheel-spin mode (|lambda| = {lam:.3g} 1/s, from tire.pKx1 / lKx, "
            f"wheel_radius_m^2 / wheel_inertia_kgm2 and the brake torques) needs {n} RK4 sub-steps per "
            f"{dt:g} s step, more than the model's maximum of {MAX_SUBSTEPS}: sample at a higher speed "
            "or give a softer tire / heavier wheel",
        )
    return n


def _step_t(vehicle: VehicleParams, s, u, mu, dt: float, substeps: int | None, stage_loop: bool | None = None):
    """Field-major kernel of :func:`step`: s (14, *batch); ``stage_loop`` as :func:`_rk4_t`."""
    if substeps is None:
        concrete = isinstance(vehicle.mass_kg, (int, float))
        stiffness, brake = _wheel_mode_rates(vehicle, math if concrete else jnp)
        lam = stiffness / jnp.maximum(jnp.abs(s[IVX]), V_STOP_MPS)
        n = jnp.clip(jnp.ceil(jnp.maximum(lam, brake) * dt / _RK4_STABLE), 1, MAX_SUBSTEPS).astype(jnp.int32)
        h = dt / n.astype(s.dtype)
        # Each state of a batch takes its own n sub-steps: the loop runs to the largest n and
        # leaves a state unchanged once its own count is done.
        new = jax.lax.fori_loop(
            0, jnp.max(n), lambda i, x: jnp.where(i < n, _rk4_t(vehicle, x, u, mu, h, stage_loop), x), s
        )
    else:
        h = dt / substeps
        new = s
        for _ in range(substeps):
            new = _rk4_t(vehicle, new, u, mu, h, stage_loop)
    return jnp.where(s[IVX] < V_STOP_MPS, s, new)


def step_fields(vehicle: VehicleParams, s, u, mu, dt: float, substeps: int | None):
    """The batched kernel of :func:`step`, field-major: s (14, *batch), u (3, *batch), mu (*batch),
    a static sub-step count (None: from each state's speed, as :func:`step`). For code that keeps
    its batch field-major between steps (the envelope sampler), or one state (14,) in a program
    whose vehicle is an input; ``vehicle``'s fields may be plain floats or traced scalars
    (``core._traced_params``: the sampler and the closed loop pass the parameters as inputs)."""
    return _step_t(vehicle, s, u, mu, dt, substeps)


def step(vehicle: VehicleParams, state, control, mu, dt: float = 1e-3, substeps: int | None = None):
    """Advance a state by dt (s) under constant control, stably at any speed above V_STOP_MPS.

    ``substeps`` fixes the number of RK4 sub-steps (static, fastest: the sampler knows its speed);
    None picks it from the current speed each step. A state slower than V_STOP_MPS is returned
    unchanged (frozen), so a rollout never leaves the model's domain or produces NaN.

    ``state`` is one state (14,) or a batch (..., 14) with ``control`` (3,) or (..., 3) and ``mu``
    scalar or (...): calling it on a batch is faster than ``jax.vmap`` of the single-state call
    (the kernel then runs field-major). The control and mu are cast to the state's dtype.
    """
    control = jnp.asarray(control, state.dtype)
    mu = jnp.asarray(mu, state.dtype)
    if state.ndim == 1 and control.ndim == 1 and mu.ndim == 0:
        if not any(isinstance(x, jax.core.Tracer) for x in (state, control, mu)):
            # Called eagerly (a Python loop over steps): the wrappers below would retrace the
            # model on every call (~0.9 s a step); the jitted step is traced and compiled once.
            return _single_step_jit(vehicle, dt, substeps)(state, control, mu)
        # One state: route through the vmap-aware wrapper so that jax.vmap(step) runs batched.
        return _single_step(vehicle, dt, substeps)(state, control, mu)
    return _fields_last(_step_t(vehicle, _fields_first(state), _fields_first(control), mu, dt, substeps))


@functools.lru_cache(maxsize=256)
def _single_step(vehicle: VehicleParams, dt: float, substeps: int | None):
    """step() of one state, whose vmap runs the field-major batched kernel.

    ``jax.vmap`` of the single-state code would batch every scalar op along a (B, 14) batch-major
    array; the custom_vmap rule instead calls the batched kernel once on the whole batch (2-3x
    faster on CPU). custom_vmap has no reverse-mode rule of its own, so a custom_jvp on top
    differentiates the plain single-state code: grad, jacfwd and jacrev work as before. The jvp
    keeps RK4's stages unrolled: eager reverse mode compiles about half as long through them as
    through the transposed stage loop.
    """

    def plain(state, control, mu):
        return _step_t(vehicle, state, control, mu, dt, substeps)

    @jax.custom_batching.custom_vmap
    def batched_aware(state, control, mu):
        return plain(state, control, mu)

    @batched_aware.def_vmap
    def _rule(axis_size, in_batched, state, control, mu):
        state_b, control_b, mu_b = in_batched
        if not state_b:
            state = jnp.broadcast_to(state, (axis_size,) + state.shape)
        # Unbatched control (3,) and mu () broadcast inside the kernel.
        new = _step_t(vehicle, _fields_first(state), _fields_first(control), mu, dt, substeps)
        return _fields_last(new), True

    @jax.custom_jvp
    def f(state, control, mu):
        return batched_aware(state, control, mu)

    @f.defjvp
    def _jvp(primals, tangents):
        return jax.jvp(lambda *args: _step_t(vehicle, *args, dt, substeps, stage_loop=False), primals, tangents)

    return f


@functools.lru_cache(maxsize=64)
def _single_step_jit(vehicle: VehicleParams, dt: float, substeps: int | None):
    """The single-state step compiled, for eager calls (inside a transformation :func:`step` uses
    :func:`_single_step` itself: its vmap and jvp rules then apply)."""
    return jax.jit(_single_step(vehicle, dt, substeps))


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


@functools.partial(jax.jit, static_argnames=("vehicle", "n_steps", "dt", "substeps"))
def rollout(vehicle: VehicleParams, state0, control, mu, n_steps: int, dt: float = 1e-3, substeps: int | None = None):
    """Integrate n_steps of dt (s) under constant control; returns (n_steps + 1, 14) states.

    The dtype follows ``state0`` (float32 or float64). Works under vmap; a batch state0 (..., 14)
    with control (..., 3) or (3,) gives (..., n_steps + 1, 14) directly (and faster than vmap).
    """
    control = jnp.asarray(control, state0.dtype)
    mu = jnp.asarray(mu, state0.dtype)
    s0 = _fields_first(state0)
    u = _fields_first(control)

    single = _single_step(vehicle, dt, substeps) if (s0.ndim == 1 and u.ndim == 1 and mu.ndim == 0) else None

    def body(s, _):
        s_next = single(s, u, mu) if single is not None else _step_t(vehicle, s, u, mu, dt, substeps)
        return s_next, s_next

    _, traj = jax.lax.scan(body, s0, None, length=n_steps)
    traj = jnp.concatenate([s0[None], traj], axis=0)  # (n_steps + 1, 14, *batch)
    return jnp.moveaxis(traj, (0, 1), (-2, -1)) if state0.ndim > 1 else traj


__all__ = [
    "STATE_NAMES",
    "STATE_SIZE",
    "WHEEL_NAMES",
    "CONTROL_NAMES",
    "V_MIN_MPS",
    "V_STOP_MPS",
    "MAX_SUBSTEPS",
    "wheel_forces",
    "derivatives",
    "rk4_step",
    "step",
    "step_fields",
    "substeps_for_speed",
    "initial_state",
    "check_speeds",
    "check_control",
    "rollout",
    "GRAVITY_MPS2",
]
