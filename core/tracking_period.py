"""The tracking controller in the loop: one replanning period of the 9-DoF plant, stepped at 1 ms
with :func:`nearlimits.core.tracking.control_law` evaluated at every step, as one jitted
``lax.scan`` (:func:`run_period`).

The vehicle's parameters, the gains and the controller's tables are inputs of the compiled
program, not constants, so that another car of the same structure, other gains or another road
reuse it (:data:`GAINS_STRUCTURE` names the one switch that selects a program). The controller
itself is in ``core.tracking`` and ``core.tracking_longitudinal``; the plant is ``core.model``,
the same code the sampler and the viewer call.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np

from ._traced_params import (
    compile_key,
    dataclass_key,
    dataclass_vector,
    parameter_vector,
    traced_dataclass,
    traced_vehicle,
)
from .model import IVX, IVY, IYAW, derivatives, step_fields
from .tracking import (
    TrackingGains,
    axle_slip_tables,
    control_law,
    dynamic_understeer_table,
    road_capabilities,
    side_slip_gradient,
)
from .vehicle import VehicleParams

LOG_FIELDS = ("lateral_error_m", "course_error_rad", "ax_mps2", "ay_mps2")
"""Per-step diagnostics the period integrator returns beside states and controls."""


GAINS_STRUCTURE = ("nonlinear_slip",)
"""The gains' switch that chooses which pieces the controller has (the tire tables or the linear
car), so it selects a compiled period program; every other gain is an input of it
(``yaw_stabilization`` as 1 or 0, multiplying its terms)."""


def run_period(
    vehicle: VehicleParams,
    gains: TrackingGains,
    k_us: float,
    state0,
    integral0,
    ref,
    mu,
    n_steps: int,
    dt_s: float = 1e-3,
    ref_dt_s: float = 0.01,
    brake_cap_mps2: float | None = None,
    drive_cap_mps2: float | None = None,
):
    """Integrate the plant n_steps of dt_s (s) with the controller in the loop (both at dt_s).

    Returns (final state, final integral, states (n_steps, 14) after each step, controls
    (n_steps, 3) applied during each step, logs (n_steps, 4) in LOG_FIELDS order: lateral and
    course errors at the start of the step, physical body-frame CoM accelerations during it).
    ``k_us``: the understeer gradient the steering uses, rad s^2/m (:func:`understeer_gradient`).
    ``brake_cap_mps2`` and ``drive_cap_mps2``: the car's straight-line braking and drive
    capabilities on this road, m/s^2 (None: :func:`road_capabilities` at ``mu``, what a drive
    passes: a caller stepping many periods computes them once).

    One jitted ``lax.scan`` runs the period. The vehicle's parameters, the gains, ``k_us``, the
    controller's tables, mu and the capabilities are its inputs, not constants: only the vehicle's
    structure (``compile_key``), :data:`GAINS_STRUCTURE`, ``n_steps``, the two time steps, the
    state's dtype and the reference's length select a program, so another car of the same
    structure, other gains or another road compile nothing new.
    """
    if brake_cap_mps2 is None or drive_cap_mps2 is None:
        brake_default, drive_default = road_capabilities(vehicle, float(mu), gains.friction_estimate)
        brake_cap_mps2 = brake_default if brake_cap_mps2 is None else brake_cap_mps2
        drive_cap_mps2 = drive_default if drive_cap_mps2 is None else drive_cap_mps2
    dtype = np.dtype(state0.dtype)
    return _period_program(
        compile_key(vehicle),
        dataclass_key(gains, GAINS_STRUCTURE),
        int(n_steps),
        float(dt_s),
        float(ref_dt_s),
        parameter_vector(vehicle),
        dataclass_vector(gains, GAINS_STRUCTURE),
        _controller_tables(vehicle, gains.nonlinear_slip),
        # Python floats whatever the caller passed (a numpy scalar would select another program)
        tuple(float(x) for x in (k_us, brake_cap_mps2, drive_cap_mps2)),
        state0,
        # numpy arrays of the state's dtype: a Python float (weakly typed) would select another
        # program than an array, and jnp.asarray would cost a dispatch each (~0.2 ms)
        np.asarray(integral0, dtype),
        np.asarray(ref, dtype),
        np.asarray(mu, dtype),
    )


@functools.lru_cache(maxsize=32)
def _controller_tables(vehicle: VehicleParams, nonlinear_slip: bool):
    """What the controller knows of its car, as arrays the period program takes: (side-slip
    gradient, :func:`axle_slip_tables` or None, :func:`dynamic_understeer_table`)."""
    slip = tuple(np.asarray(t, np.float64) for t in axle_slip_tables(vehicle)) if nonlinear_slip else None
    us = tuple(np.asarray(t, np.float64) for t in dynamic_understeer_table(vehicle))
    return np.float64(side_slip_gradient(vehicle)), slip, us


@functools.partial(jax.jit, static_argnames=("vehicle_key", "gains_key", "n_steps", "dt_s", "ref_dt_s"))
def _period_program(
    vehicle_key, gains_key, n_steps, dt_s, ref_dt_s, params, gains_vec, tables, scalars, state0, integral0, ref, mu
):
    """:func:`run_period`'s compiled program: the vehicle and the gains rebuilt from their vectors."""
    dtype = state0.dtype
    vehicle = traced_vehicle(vehicle_key, jnp.asarray(params, dtype))
    gains = traced_dataclass(TrackingGains, GAINS_STRUCTURE, gains_key, jnp.asarray(gains_vec, dtype))
    k_beta, slip_tables, us_table = jax.tree.map(lambda t: jnp.asarray(t, dtype), tables)
    k_us, brake_cap_mps2, drive_cap_mps2 = (jnp.asarray(x, dtype) for x in scalars)
    ref = jnp.asarray(ref, dtype)
    mu = jnp.asarray(mu, dtype)

    def body(carry, _):
        s, integ = carry
        u, integ, diag = control_law(
            vehicle, gains, k_us, s, ref, integ, dt_s, ref_dt_s, brake_cap_mps2, k_beta, slip_tables, us_table, mu,
            drive_cap_mps2,
        )
        d = derivatives(vehicle, s, u, mu)
        ax = d[IVX] - s[IYAW] * s[IVY]
        ay = d[IVY] + s[IYAW] * s[IVX]
        s_next = step_fields(vehicle, s, u, mu, dt_s, None)
        return (s_next, integ), (s_next, u, jnp.concatenate([diag, jnp.stack([ax, ay])]))

    (s_end, integ_end), (states, controls, logs) = jax.lax.scan(body, (state0, integral0), None, length=n_steps)
    return s_end, integ_end, states, controls, logs


def compiled_period_programs() -> int:
    """How many period programs this process has compiled (each distinct structure, length, dtype)."""
    return _period_program._cache_size()


__all__ = ["GAINS_STRUCTURE", "LOG_FIELDS", "compiled_period_programs", "run_period"]
