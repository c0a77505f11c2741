"""Sampling the feasible accelerations of the 9-DoF model: Algorithm 1 of the paper, batched in JAX.

For one initial condition (v_x0, v_y0, mu) and one vehicle, ``n`` controls u = (T_f, T_r, delta) are
drawn uniformly from the vehicle's box U, each is held for the horizon T (0.1 s) from the paper's
initial state and integrated by RK4 at dt = 1 ms through :func:`nearlimits.core.model.step`; a
least-squares quadratic fit of X(t), Y(t), psi(t) over the T / dt + 1 states gives
(a_X, a_Y, a_psi) = 2 x the leading coefficient, in the ground frame with psi_0 = 0.

How it is computed (and why):
- The quadratic fit needs no trajectory storage. On the fixed grid t_k = k dt the leading
  least-squares coefficient is a linear functional of the samples, c_2 = sum_k w_k x_k, with weights
  ``w`` from :func:`quadratic_fit_weights` (the row of the pseudo-inverse of the Vandermonde matrix
  [1, t, t^2] belonging to t^2). The scan carry therefore holds the state and three running sums:
  memory is O(batch), never (n x steps x state).
- ``w`` is orthogonal to 1 and t, so subtracting v_x0 t_k from X_k leaves c_2 unchanged; it is done
  to keep the summed values small (X reaches v_x0 T = 4 m at 40 m/s, the quadratic part only
  ~0.5 m), which matters in float32.
- Samples are integrated in batches of a few fixed sizes (the last batch is padded), so a condition
  compiles one XLA program; the jitted function is cached per (vehicle structure, substeps, dtype,
  batch, steps, dt) and later calls pay no compile time (nor a later process: the persistent cache
  of ``core._jit_cache``). v_x0, v_y0, mu and the vehicle's numeric parameters are inputs, not
  constants (:func:`compile_key`, :func:`parameter_vector`): a new condition, a renamed vehicle or
  one with another mass reuses the program (as fast as constants: BENCHMARKS.md, "Compile").
- The number of RK4 sub-steps per 1 ms step is static: :func:`substeps_for_speed` at the slowest
  wheel speed the horizon can reach (v_x0 cos(delta_max) minus 1.5 g T of braking), so the stiff
  wheel-spin mode stays inside RK4's stability region for every sampled control, rounded up to a
  power of two (:func:`substep_bucket`) so that all speeds share a few programs (1, 2, 4 sub-steps
  over the viewer's 5-40 m/s). More sub-steps than the stability bound asks for only cost time:
  each sub-step has |lambda| h further inside RK4's stability region and a smaller truncation error.
- Controls are drawn with ``jax.random`` from ``seed`` in blocks of ``_DRAW_BLOCK`` (block i uses
  ``fold_in(PRNGKey(seed), i)``): the same seed gives the same controls whatever the batch size,
  and the first k samples of a large draw are the samples of a draw of k. Sample i depends only on
  (seed, i), so ``first_sample`` draws any slice [first_sample, first_sample + n) of a seed's
  stream: chunks sampled one after another stack into exactly the cloud of one large draw.

Initial wheels when v_y0 != 0: as in the paper, every wheel starts at omega_i = v_x0 / r_w, i.e.
rolling without longitudinal slip with respect to the body's x axis. It is not the free-rolling
speed of a steered wheel (whose contact point moves at v_x0 cos(delta) + v_y0 sin(delta) along its
own axis), so a steered control starts with a small longitudinal slip; the rear wheels start with
the slip angle atan(v_y0 / v_x0). That is the paper's initial state, kept for comparability.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Callable

import jax
import jax.numpy as jnp
import numpy as np

from ._errors import MU_RANGE, ParameterError, check_number
from ._parallel import batched_map
from ._traced_params import STRUCTURAL_TIRE_FIELDS, compile_key, parameter_vector, traced_vehicle
from .model import MAX_SUBSTEPS, V_STOP_MPS, check_speeds, initial_state, step_fields, substeps_for_speed
from .vehicle import GRAVITY_MPS2, VehicleParams

N_SAMPLES_RANGE = (1, 10_000_000)
"""Sample counts accepted by the sampler."""
HORIZON_RANGE_S = (0.01, 1.0)
"""Control-holding horizons T accepted by the sampler, s."""
DT_RANGE_S = (1e-4, 1e-2)
"""Integration steps accepted by the sampler, s."""
BATCH_SIZE = 8192
"""Rollouts integrated together in one compiled call (the last batch of a condition is padded)."""
_BATCH_CHOICES = (2048, 4096, BATCH_SIZE)
"""Batch sizes for large conditions; the one that pads least is used (few compiled shapes)."""
_SMALL_BATCH = 256
"""The batch of every request of at most this many samples (and the smallest batch of all)."""
_UNROLL_SUBSTEPS = 2
"""Up to this many RK4 sub-steps are unrolled in the compiled step; more run in a fori_loop."""
_DRAW_BLOCK = 4096
"""Controls drawn per PRNG fold (independent of BATCH_SIZE, so batching never changes samples)."""


@dataclasses.dataclass(frozen=True)
class EnvelopeSamples:
    """Accelerations reached from one initial condition, with the controls that produced them."""

    accel: np.ndarray
    """(n, 3): a_X (m/s^2), a_Y (m/s^2), a_psi (rad/s^2), ground frame with psi_0 = 0."""
    controls: np.ndarray
    """(n, 3): T_f (N m per front wheel), T_r (N m per rear wheel), delta (rad)."""
    vx_mps: float
    """Initial longitudinal speed v_x0, m/s."""
    vy_mps: float
    """Initial lateral speed v_y0, m/s."""
    mu: float
    """Road friction coefficient."""
    seed: int
    """Seed of the control draw."""
    horizon_s: float
    """Time T each control is held, s."""
    dt_s: float
    """RK4 step, s."""
    vehicle_name: str
    """Name of the vehicle sampled."""
    dtype: str = "float32"
    """Floating-point precision of the integration."""

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.accel.shape[0])


def quadratic_fit_weights(n_steps: int, dt_s: float) -> np.ndarray:
    """Weights w (n_steps + 1,) with c_2 = sum_k w_k x(k dt): the t^2 coefficient of the
    least-squares quadratic through samples x(t_k), t_k = k dt, k = 0..n_steps.

    Computed in float64 on the normalised grid s = t / T (well conditioned), then rescaled.
    """
    if n_steps < 2:
        raise ParameterError("horizon_s", "needs at least 2 steps of dt for a quadratic fit")
    horizon = n_steps * dt_s
    s = np.arange(n_steps + 1, dtype=np.float64) / n_steps
    vander = np.stack([np.ones_like(s), s, s * s], axis=1)
    return np.linalg.pinv(vander)[2] / horizon**2


def fit_accelerations(t_s: np.ndarray, traj: np.ndarray) -> np.ndarray:
    """Reference (non-streaming) form of the fit: 2 x leading coefficient of a least-squares
    quadratic through each column of ``traj`` (k, m) sampled at times ``t_s`` (k,), s."""
    t = np.asarray(t_s, dtype=np.float64)
    y = np.asarray(traj, dtype=np.float64)
    return 2.0 * np.polynomial.polynomial.polyfit(t - t[0], y, 2)[2]


def check_condition(vx_mps, vy_mps=0.0, mu=1.0, n_samples=1, horizon_s=0.1, dt_s=1e-3, dtype="float32") -> None:
    """Validate sampler arguments; raises StateError / ParameterError naming the bound."""
    check_speeds(vx_mps, vy_mps)
    check_number("mu", mu, *MU_RANGE, "")
    if isinstance(n_samples, bool) or not isinstance(n_samples, (int, np.integer)):
        lo, hi = N_SAMPLES_RANGE
        raise ParameterError("n_samples", f"must be an integer in [{lo}, {hi}], got {n_samples!r}")
    if not N_SAMPLES_RANGE[0] <= n_samples <= N_SAMPLES_RANGE[1]:
        raise ParameterError("n_samples", f"must be in [{N_SAMPLES_RANGE[0]}, {N_SAMPLES_RANGE[1]}], got {n_samples}")
    check_number("horizon_s", horizon_s, *HORIZON_RANGE_S, "s")
    check_number("dt_s", dt_s, *DT_RANGE_S, "s")
    if horizon_s / dt_s < 2.0 - 1e-9:
        raise ParameterError("horizon_s", f"must span at least 2 steps of dt = {dt_s:g} s, got {horizon_s:g} s")
    if str(dtype) not in ("float32", "float64"):
        raise ParameterError("dtype", f"must be 'float32' or 'float64', got {dtype!r}")


def substep_bucket(substeps: int) -> int:
    """The power of two >= ``substeps`` (at most MAX_SUBSTEPS, itself a power of two): the sub-step
    counts the sampler compiles for, so that a new speed rarely means a new program."""
    return min(MAX_SUBSTEPS, 1 << (max(1, int(substeps)) - 1).bit_length())


def sampling_substeps(vehicle: VehicleParams, vx_mps: float, horizon_s: float, dt_s: float) -> int:
    """Static RK4 sub-steps per dt for a condition: stable down to the slowest wheel speed the
    horizon can reach (front wheel steered to delta_max, 1.5 g of braking for the whole horizon),
    rounded up to its :func:`substep_bucket`. ParameterError (field ``vx``) beyond MAX_SUBSTEPS."""
    v_slowest = vx_mps * math.cos(vehicle.steer_max_rad) - 1.5 * GRAVITY_MPS2 * horizon_s
    return substep_bucket(substeps_for_speed(vehicle, max(V_STOP_MPS, v_slowest), dt_s))


def substep_speeds(vehicle: VehicleParams, speeds_mps, horizon_s: float = 0.1, dt_s: float = 1e-3) -> dict[int, float]:
    """One speed (m/s) of ``speeds_mps`` for each sub-step count the sampler uses over them: what a
    warm-up samples so that no speed of that range compiles later."""
    found: dict[int, float] = {}
    for v in speeds_mps:
        found.setdefault(sampling_substeps(vehicle, float(v), horizon_s, dt_s), float(v))
    return found


@functools.lru_cache(maxsize=64)
def _row_sampler(key: tuple, substeps: int, dtype: str, n_steps: int, dt_s: float):
    """Row-wise sampler for :func:`batched_map`: (controls (b, 3), state0 (b, 14), vx0 (b,), mu (b,),
    params (b, P)) -> (b, 3) accelerations. The condition and the vehicle's parameters travel as
    (broadcast) inputs rather than closed-over constants, so one compiled program serves every
    (v_x0, v_y0, mu) of every vehicle of one :func:`compile_key`. The batch is kept field-major
    (14, b) through the scan, as :func:`~nearlimits.core.model.step` does for a batch."""
    jdtype = jnp.dtype(dtype)
    weights = quadratic_fit_weights(n_steps, dt_s)
    t = np.arange(n_steps + 1) * dt_s

    def rows(inputs):
        controls, state0, vx0, mu, params = inputs
        car = traced_vehicle(key, params[0])  # every row holds the same parameters
        u, s0 = controls.T, state0.T
        # k = 0 contributes nothing: X_0 - v_x0 t_0 = Y_0 = psi_0 = 0.
        xs = (jnp.asarray(weights[1:], jdtype), jnp.asarray(t[1:], jdtype))

        def body(carry, x):
            s, acc = carry
            w_k, t_k = x
            if substeps <= _UNROLL_SUBSTEPS:
                s = step_fields(car, s, u, mu, dt_s, substeps)
            else:
                # Slow conditions need many sub-steps: loop instead of unrolling them (compile time).
                h = dt_s / substeps
                s = jax.lax.fori_loop(0, substeps, lambda _, q: step_fields(car, q, u, mu, h, 1), s)
            pos = jnp.stack([s[0] - vx0 * t_k, s[1], s[2]])
            return (s, acc + w_k * pos), None

        (_, acc), _ = jax.lax.scan(body, (s0, jnp.zeros((3, s0.shape[1]), jdtype)), xs)
        return (2.0 * acc).T

    return rows


def choose_batch(n_samples: int, substeps: int = 1) -> int:
    """Rollouts per compiled call: 256 for small n, 2048 up to 2048, else whichever of
    _BATCH_CHOICES: the largest whose padding stays within 5 % of n, else the one padding least.

    Each batch size is a compiled program (~10 s on two cores), while padding a small request to
    the next bucket costs at most the rollouts of one 2048 batch (~0.2 s there): so few buckets,
    not powers of two, and a new small sample count never compiles. Slow conditions integrate
    ``substeps`` RK4 steps per 1 ms: their batches shrink in proportion (powers of two, at least
    256 rollouts), so that a batch takes about as long as at one sub-step and progress reports and
    cancellation, which happen between batches, stay as frequent."""
    cap = max(_SMALL_BATCH, BATCH_SIZE >> (max(1, int(substeps)) - 1).bit_length())
    if n_samples <= _BATCH_CHOICES[0]:
        return min(cap, _SMALL_BATCH if n_samples <= _SMALL_BATCH else _BATCH_CHOICES[0])
    padded = {b: -(-n_samples // b) * b for b in _BATCH_CHOICES}
    within = [b for b in _BATCH_CHOICES if padded[b] <= 1.05 * n_samples]
    best = max(within) if within else min(_BATCH_CHOICES, key=lambda b: (padded[b], -b))
    return min(cap, best)


def draw_controls(vehicle: VehicleParams, n_samples: int, seed: int, first_sample: int = 0) -> np.ndarray:
    """(n, 3) float64 controls uniform in the vehicle's box U: samples [first_sample, first_sample + n)
    of the stream of ``seed`` (sample i depends only on seed and i)."""
    lower = np.asarray(vehicle.control_lower, dtype=np.float64)
    upper = np.asarray(vehicle.control_upper, dtype=np.float64)
    key = jax.random.PRNGKey(int(seed))
    first_block, last_block = first_sample // _DRAW_BLOCK, (first_sample + n_samples - 1) // _DRAW_BLOCK
    blocks = []
    for i in range(first_block, last_block + 1):
        u = jax.random.uniform(jax.random.fold_in(key, i), (_DRAW_BLOCK, 3), dtype=jnp.float64)
        blocks.append(np.asarray(u))
    offset = first_sample - first_block * _DRAW_BLOCK
    unit = np.concatenate(blocks)[offset : offset + n_samples]
    return lower + unit * (upper - lower)


def sample_envelope(
    vehicle: VehicleParams,
    vx_mps: float,
    vy_mps: float = 0.0,
    mu: float = 1.0,
    n_samples: int = 100_000,
    seed: int = 0,
    horizon_s: float = 0.1,
    dt_s: float = 1e-3,
    dtype: str = "float32",
    progress: Callable[[float], None] | None = None,
    first_sample: int = 0,
) -> EnvelopeSamples:
    """Algorithm 1: the accelerations reached by ``n_samples`` uniformly drawn constant controls.

    Arguments: initial speeds v_x0 (m/s, [0.5, 100]) and v_y0 (m/s, |v_y0| <= v_x0), road friction
    mu ([0.05, 1.5]), n_samples ([1, 10^7]), seed, horizon T (s, [0.01, 1]), RK4 step dt (s),
    dtype 'float32' or 'float64', progress: optional callable(fraction_done) called after each batch,
    first_sample ([0, 10^7]): index of the first sample of the seed's stream drawn (0: the start).
    Out-of-range arguments raise StateError / ParameterError naming the bound.

    A rollout whose speed falls below V_STOP_MPS is frozen there by the model (see
    :func:`nearlimits.core.model.step`); its accelerations stay finite.
    """
    check_condition(vx_mps, vy_mps, mu, n_samples, horizon_s, dt_s, dtype)
    if check_number("first_sample", first_sample, 0, N_SAMPLES_RANGE[1]) != int(first_sample):
        raise ParameterError("first_sample", f"must be a whole number, got {first_sample!r}")
    first_sample = int(first_sample)
    if not isinstance(vehicle, VehicleParams):
        raise ParameterError("vehicle", f"must be a VehicleParams, got {type(vehicle).__name__}")
    dtype = str(dtype)
    n_steps = int(round(horizon_s / dt_s))
    substeps = sampling_substeps(vehicle, float(vx_mps), horizon_s, dt_s)
    batch = choose_batch(n_samples, substeps)
    fn = _row_sampler(compile_key(vehicle), substeps, dtype, n_steps, float(dt_s))

    controls = draw_controls(vehicle, n_samples, seed, first_sample).astype(dtype)
    # Pad to a whole number of batches so that batched_map's chunks are exactly `batch` rows:
    # few compiled shapes whatever n is. Each chunk is split over every device (core).
    n_padded = -(-n_samples // batch) * batch
    padded = np.zeros((n_padded, 3), dtype=dtype)
    padded[:n_samples] = controls
    state0 = np.asarray(initial_state(vehicle, float(vx_mps), float(vy_mps), jnp.dtype(dtype)))
    params = parameter_vector(vehicle).astype(dtype)
    inputs = (
        padded,
        np.broadcast_to(state0, (n_padded, state0.shape[0])),
        np.full(n_padded, vx_mps, dtype=dtype),
        np.full(n_padded, mu, dtype=dtype),
        np.broadcast_to(params, (n_padded, params.shape[0])),
    )
    accel = np.asarray(batched_map(fn, inputs, batch_size=batch, progress=progress), dtype=np.float64)
    accel = accel[:n_samples]
    if not np.all(np.isfinite(accel)):
        raise RuntimeError("non-finite acceleration in the envelope sampler: please report this as a bug")
    return EnvelopeSamples(
        accel=accel,
        controls=controls.astype(np.float64),
        vx_mps=float(vx_mps),
        vy_mps=float(vy_mps),
        mu=float(mu),
        seed=int(seed),
        horizon_s=float(horizon_s),
        dt_s=float(dt_s),
        vehicle_name=vehicle.name,
        dtype=dtype,
    )


__all__ = [
    "EnvelopeSamples",
    "sample_envelope",
    "quadratic_fit_weights",
    "fit_accelerations",
    "draw_controls",
    "check_condition",
    "sampling_substeps",
    "substep_bucket",
    "substep_speeds",
    "compile_key",
    "parameter_vector",
    "STRUCTURAL_TIRE_FIELDS",
    "MU_RANGE",
    "N_SAMPLES_RANGE",
    "HORIZON_RANGE_S",
    "BATCH_SIZE",
]
