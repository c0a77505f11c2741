"""Time integration of the 9-DoF body (``_body``): classical RK4 with speed-adaptive sub-steps,
the single-state step's vmap and jvp rules, and constant-control rollouts. The public API is
re-exported by ``core.model``."""

from __future__ import annotations

import functools
import math

import jax
import jax.custom_batching
import jax.numpy as jnp

from ._body import _OMEGA_BRAKE_RAD_S, IVX, STATE_SIZE, V_STOP_MPS, _derivatives_t, _fields_first, _fields_last
from ._errors import ParameterError
from .vehicle import VehicleParams

_RK4_STABLE = 2.5
"""Largest |lambda| dt per RK4 sub-step used (the real-axis stability limit is 2.785)."""
MAX_SUBSTEPS = 64
"""Most RK4 sub-steps per 1 ms step the model takes (the berline needs 29 at V_STOP_MPS, the BMW 10).
A condition that needs more (a very stiff tire, a very light wheel, at low speed) is refused by
:func:`substeps_for_speed` rather than integrated for minutes; the speed-adaptive path of
:func:`step` clips to it."""


STAGE_LOOP_MAX_STATES = 256
"""Batches of at most this many states integrate RK4's stages as a loop (:func:`_rk4_t`): a
program over so few states is compile-bound (a 256-row sampler batch compiles in about half the
time as a loop, and a call runs 0.1-0.7 s longer); larger ones are run-bound and unroll."""

_RK4_NODES = (0.0, 0.5, 0.5, 1.0)
_RK4_WEIGHTS = (1.0, 2.0, 2.0, 1.0)


def _rk4_t(vehicle: VehicleParams, s, u, mu, dt, stage_loop: bool | None = None):
    """One RK4 step, field-major. Up to ``STAGE_LOOP_MAX_STATES`` states run the four stages as a
    loop over one compiled derivative (``stage_loop`` None: by that rule; True/False force a
    form): unrolled, XLA compiles the ~2500-op tire and body model four times per sub-step (about
    2-3.5x the compile time). A larger batch keeps the unrolled stages, which XLA vectorises far
    better than a loop body; at a few hundred states the loop's extra run time is a fraction of
    a second against seconds of compile saved. Both forms do the same arithmetic in the same order
    (they agree to float64 rounding). Measurements: BENCHMARKS.md."""
    loop = s.size <= STATE_SIZE * STAGE_LOOP_MAX_STATES if stage_loop is None else stage_loop
    if loop:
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
    coef = jnp.stack([jnp.asarray(_RK4_NODES, s.dtype), jnp.asarray(_RK4_WEIGHTS, s.dtype)], axis=1)

    def stage(carry, c):
        k, total = carry
        # dt may be one step per state (the speed-adaptive sub-steps of a batch): (c_i dt) k.
        k = _derivatives_t(vehicle, s + (c[0] * dt) * k, u, mu)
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
