"""The fast hot path (polynomial math, field-major batched kernels, vmap rule) computes the same
physics as the plain exact-math path. (~90 s on 2 shared cores, mostly compilation)

Tolerance: the envelope's fitted accelerations (a_X, a_Y m/s^2, a_psi rad/s^2) from 0.1 s rollouts
may differ by less than 1e-3 between the fast and the exact path (float32: the same order as
float32 rounding itself; float64: 1e-9, i.e. the approximations are invisible).
"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from nearlimits.core import _fastmath, _integration, berline, model

VEHICLE = berline()
N_STEPS = 100
DT = 1e-3
RNG = np.random.default_rng(7)


def _controls(n):
    lo, hi = np.array(VEHICLE.control_lower), np.array(VEHICLE.control_upper)
    return lo + (hi - lo) * RNG.random((n, 3))


CONTROLS = _controls(96)
# Extremes of the box too: full braking with full steer, full drive, zero control.
CONTROLS[:4] = [
    VEHICLE.control_lower,
    VEHICLE.control_upper,
    [0.0, 0.0, 0.0],
    [VEHICLE.torque_front_min_nm, VEHICLE.torque_rear_min_nm, VEHICLE.steer_max_rad],
]


def _fitted_accelerations(final_and_traj):
    """Least-squares quadratic fit of X, Y, psi over the rollout: 2 x leading coefficient."""
    traj = np.asarray(final_and_traj, np.float64)  # (n, steps + 1, 14)
    t = np.arange(traj.shape[1]) * DT
    basis = np.stack([np.ones_like(t), t, t * t], axis=1)
    coeffs, *_ = np.linalg.lstsq(basis, traj[:, :, [0, 1, 2]].transpose(1, 0, 2).reshape(len(t), -1), rcond=None)
    return 2.0 * coeffs[2].reshape(traj.shape[0], 3)


def _rollouts(vx, dtype, exact):
    state0 = model.initial_state(VEHICLE, vx, 0.0, dtype)
    batch = jnp.broadcast_to(state0, (len(CONTROLS), model.STATE_SIZE))
    substeps = model.substeps_for_speed(VEHICLE, vx)
    with _fastmath.exact_math(exact):
        return model.rollout(VEHICLE, batch, jnp.asarray(CONTROLS, dtype), 1.0, N_STEPS, DT, substeps)


@pytest.mark.parametrize(
    "vx, dtype, tol", [(5.0, jnp.float32, 1e-3), (40.0, jnp.float32, 1e-3), (20.0, jnp.float64, 1e-9)]
)
def test_fitted_accelerations_fast_vs_exact(vx, dtype, tol):
    fast = _rollouts(vx, dtype, exact=False)
    exact = _rollouts(vx, dtype, exact=True)
    assert fast.dtype == dtype and exact.dtype == dtype
    assert np.all(np.isfinite(np.asarray(fast)))
    acc_fast, acc_exact = _fitted_accelerations(fast), _fitted_accelerations(exact)
    # The comparison must be about real accelerations, not zeros.
    assert np.max(np.abs(acc_exact[:, 1])) > 3.0
    assert np.max(np.abs(acc_fast - acc_exact)) < tol


@pytest.mark.parametrize("dtype, tol", [(jnp.float32, 1e-3), (jnp.float64, 1e-9)])
def test_derivatives_fast_vs_exact_on_sampled_states(dtype, tol):
    """Instantaneous accelerations (dv_x, dv_y m/s^2, yaw, roll, pitch rad/s^2) at states spread
    over a whole rollout, in a batch: fast vs exact."""
    traj = _rollouts(20.0, jnp.float64, exact=True)  # (n, 101, 14)
    states = jnp.asarray(traj[:, ::10].reshape(-1, model.STATE_SIZE), dtype)
    controls = jnp.asarray(np.repeat(CONTROLS, traj[:, ::10].shape[1], axis=0), dtype)
    with _fastmath.exact_math(False):
        fast = jax.jit(lambda s, u: model.derivatives(VEHICLE, s, u, 1.0))(states, controls)
    with _fastmath.exact_math(True):
        exact = jax.jit(lambda s, u: model.derivatives(VEHICLE, s, u, 1.0))(states, controls)
    rows = [model.IVX, model.IVY, model.IYAW, model.IROLLD, model.IPITCHD]
    assert np.max(np.abs(np.asarray(fast)[:, rows] - np.asarray(exact)[:, rows])) < tol


def test_batched_vmapped_and_single_state_steps_agree(monkeypatch):
    """The three ways to call step (batch array, jax.vmap, one state at a time) give one answer,
    and a Python loop of single-state calls traces the model once, not once a call (0.9 s each)."""
    state0 = model.initial_state(VEHICLE, 15.0, 0.6, jnp.float64)
    controls = jnp.asarray(CONTROLS[:8], jnp.float64)
    batch = jnp.broadcast_to(state0, (8, model.STATE_SIZE))
    batched = model.step(VEHICLE, batch, controls, 0.8, DT, 2)
    vmapped = jax.vmap(lambda u: model.step(VEHICLE, state0, u, 0.8, DT, 2))(controls)
    single = [np.asarray(model.step(VEHICLE, state0, controls[0], 0.8, DT, 2))]
    traces = []
    kernel = _integration._step_t
    monkeypatch.setattr(_integration, "_step_t", lambda *args: traces.append(1) or kernel(*args))
    single = np.stack(single + [np.asarray(model.step(VEHICLE, state0, u, 0.8, DT, 2)) for u in controls[1:]])
    monkeypatch.undo()
    assert traces == []
    np.testing.assert_allclose(np.asarray(vmapped), np.asarray(batched), rtol=0, atol=1e-12)
    np.testing.assert_allclose(single, np.asarray(batched), rtol=0, atol=1e-12)
    # Adaptive sub-steps: each state of a batch keeps its own count (a slow and a fast one).
    mixed = jnp.stack([model.initial_state(VEHICLE, 1.0, 0.0, jnp.float64), state0])
    adaptive = model.step(VEHICLE, mixed, controls[:2], 1.0, DT, None)
    one_by_one = np.stack([np.asarray(model.step(VEHICLE, mixed[i], controls[i], 1.0, DT, None)) for i in range(2)])
    np.testing.assert_allclose(np.asarray(adaptive), one_by_one, rtol=0, atol=1e-12)


def test_one_state_runs_the_same_rk4_as_a_batch():
    """Small batches run RK4's stages as a loop (fast to compile), large ones unrolled: both are
    the same classical RK4, so the two forms agree to float64 rounding on a state near the limits,
    and on a batch whose states take their own sub-step lengths (the speed-adaptive step: a slow
    state needs more, shorter sub-steps than a fast one)."""
    state0 = model.initial_state(VEHICLE, 15.0, 0.6, jnp.float64)
    u = jnp.asarray(CONTROLS[1], jnp.float64)
    looped = jax.jit(lambda s: _integration._rk4_t(VEHICLE, s, u, 0.8, DT, stage_loop=True))(state0)
    unrolled = jax.jit(lambda s: _integration._rk4_t(VEHICLE, s, u, 0.8, DT, stage_loop=False))(state0)
    assert not np.array_equal(np.asarray(looped), np.asarray(state0))
    np.testing.assert_allclose(np.asarray(looped), np.asarray(unrolled), rtol=1e-14, atol=1e-14)
    mixed = jnp.stack([model.initial_state(VEHICLE, 1.0, 0.0, jnp.float64), state0], axis=1)  # (14, 2)
    controls = jnp.asarray(CONTROLS[:2], jnp.float64).T
    forms = [
        jax.jit(lambda s, loop=loop: _integration._step_t(VEHICLE, s, controls, 0.8, DT, None, loop))(mixed)
        for loop in (True, False)
    ]
    assert not np.array_equal(np.asarray(forms[0]), np.asarray(mixed))
    np.testing.assert_allclose(np.asarray(forms[0]), np.asarray(forms[1]), rtol=1e-14, atol=1e-14)


def test_float32_stays_float32_under_strict_promotion():
    state0 = model.initial_state(VEHICLE, 20.0, 0.0, jnp.float32)
    controls = jnp.asarray(CONTROLS[:4], jnp.float32)
    with jax.numpy_dtype_promotion("strict"):
        out = model.step(VEHICLE, jnp.broadcast_to(state0, (4, model.STATE_SIZE)), controls, jnp.float32(1.0), DT, 1)
        single = model.step(VEHICLE, state0, controls[0], jnp.float32(1.0), DT, 1)
    assert out.dtype == jnp.float32 and single.dtype == jnp.float32


def test_step_stays_differentiable():
    """The vmap rule on step must not cost autodiff: reverse mode through step gives the Jacobian
    that central differences of step itself give."""
    state0 = model.initial_state(VEHICLE, 20.0, 0.0, jnp.float64)
    u = jnp.asarray([500.0, -200.0, 0.1])

    def step_of(c):
        return model.step(VEHICLE, state0, c, 1.0, DT, 1)

    jac_rev = np.asarray(jax.jacrev(step_of)(u))
    # Steps small against each control's scale (N m, N m, rad) and large against float64 rounding.
    h = np.array([1.0, 1.0, 1e-5])
    dus = h[:, None] * np.eye(3)
    columns = [(np.asarray(step_of(u + du)) - np.asarray(step_of(u - du))) / (2 * du.max()) for du in dus]
    jac_fd = np.stack(columns, axis=1)
    scale = np.max(np.abs(jac_fd), axis=0)
    assert np.all(scale > 0.0)
    # The two agree to ~2e-9 of each column's largest entry (the differences' truncation error).
    assert np.all(np.max(np.abs(jac_rev - jac_fd), axis=0) <= 1e-6 * scale)
    # More drive torque -> more forward speed after one step.
    assert float(jac_rev[model.IVX, 0]) > 0.0
