"""Envelopes over many initial conditions: the paper's sweeps over v_x0, v_y0 and mu.

A sweep samples each condition (v_x0 m/s, v_y0 m/s, mu) with :func:`sample_envelope` and the same
seed, so every condition sees the same controls (common random numbers: differences between
conditions come from the physics, not from the draw). It runs

- in this process (``workers=1``),
- on local processes (``workers >= 2``, the default 2; spawned, since JAX does not survive fork),
- or on a Dask cluster (``dask_address="tcp://host:8786"`` or a ``distributed.Client``), which is
  what an atlas of 10^3 conditions x 10^5 samples needs.

Results are identical on every backend (same seed, same controls, same compiled program).
"""

from __future__ import annotations

import concurrent.futures as _cf
import multiprocessing as _mp
from collections.abc import Callable, Iterable, Sequence

import numpy as np

from ._errors import ParameterError
from .envelope import EnvelopeSamples, check_condition, sample_envelope
from .vehicle import VehicleParams

FIG2_VX_MPS = (5.0, 10.0, 20.0, 30.0, 40.0)
"""Initial longitudinal speeds of our Fig. 2 (the paper does not list its own), m/s."""
FIT_VX_MPS = (5.0, 10.0, 15.0, 20.0, 25.0, 30.0, 35.0, 40.0)
"""Speeds over which the a_X^min / a_X^max polynomials are fitted (the paper's 5-40 m/s), m/s."""
FIG3_VY_MPS = (0.0, 1.0, 2.0, 3.0, 4.0)
"""Initial lateral speeds at v_x0 = 20 m/s for Fig. 3 (up to 0.2 v_x0, where the paper saw the gain end), m/s."""
COMPLETE_VY_MPS = (-4.0, -3.0, -2.0, -1.0, 0.0, 1.0, 2.0, 3.0, 4.0)
"""v_y0 values whose union is the paper's 'complete' set at 20 m/s (|v_y0| <= 0.2 v_x0), m/s."""
FIG4_MU = (1.0, 0.8, 0.5, 0.3)
"""Friction coefficients of Fig. 4."""

Condition = tuple[float, float, float]
"""(v_x0 m/s, v_y0 m/s, mu)."""


def vx_conditions(speeds_mps: Iterable[float] = FIT_VX_MPS, vy_mps: float = 0.0, mu: float = 1.0) -> list[Condition]:
    """Conditions of a v_x0 sweep."""
    return [(float(v), float(vy_mps), float(mu)) for v in speeds_mps]


def vy_conditions(vy_mps: Iterable[float] = COMPLETE_VY_MPS, vx_mps: float = 20.0, mu: float = 1.0) -> list[Condition]:
    """Conditions of a v_y0 sweep at fixed v_x0."""
    return [(float(vx_mps), float(v), float(mu)) for v in vy_mps]


def mu_conditions(mus: Iterable[float] = FIG4_MU, vx_mps: float = 20.0, vy_mps: float = 0.0) -> list[Condition]:
    """Conditions of a friction sweep at fixed speed."""
    return [(float(vx_mps), float(vy_mps), float(m)) for m in mus]


def _sample_one(vehicle, condition, n_samples, seed, horizon_s, dt_s, dtype) -> EnvelopeSamples:
    # Runs in a worker: importing nearlimits.core there enables x64 and builds the cache.
    vx, vy, mu = condition
    return sample_envelope(vehicle, vx, vy, mu, n_samples, seed, horizon_s, dt_s, dtype)


def sweep(
    vehicle: VehicleParams,
    conditions: Sequence[Condition],
    n_samples: int = 100_000,
    seed: int = 0,
    horizon_s: float = 0.1,
    dt_s: float = 1e-3,
    dtype: str = "float32",
    workers: int = 2,
    dask_address=None,
    progress: Callable[[float], None] | None = None,
) -> list[EnvelopeSamples]:
    """Sample every condition; results in the order of ``conditions``.

    ``workers``: 1 = this process, >= 2 = that many local processes (capped at the number of
    conditions). ``dask_address``: a scheduler address or a ``distributed.Client``; overrides
    ``workers``. ``progress(fraction)`` is called as conditions finish.
    """
    conditions = [tuple(float(x) for x in c) for c in conditions]
    if not conditions:
        raise ParameterError("conditions", "need at least one (vx, vy, mu) condition")
    for c in conditions:
        if len(c) != 3:
            raise ParameterError("conditions", f"each condition is (vx_mps, vy_mps, mu), got {c}")
        check_condition(c[0], c[1], c[2], n_samples, horizon_s, dt_s, dtype)
    if isinstance(workers, bool) or not isinstance(workers, int) or not 1 <= workers <= 256:
        raise ParameterError("workers", f"must be an integer in [1, 256], got {workers!r}")
    args = (n_samples, seed, horizon_s, dt_s, dtype)
    total = len(conditions)
    results: list[EnvelopeSamples | None] = [None] * total

    def done(k: int) -> None:
        if progress is not None:
            progress(k / total)

    if dask_address is not None:
        return _sweep_dask(vehicle, conditions, args, dask_address, done)
    if workers == 1 or total == 1:
        for i, c in enumerate(conditions):
            results[i] = _sample_one(vehicle, c, *args)
            done(i + 1)
        return results  # type: ignore[return-value]
    ctx = _mp.get_context("spawn")
    with _cf.ProcessPoolExecutor(max_workers=min(workers, total), mp_context=ctx) as pool:
        futures = {pool.submit(_sample_one, vehicle, c, *args): i for i, c in enumerate(conditions)}
        for k, fut in enumerate(_cf.as_completed(futures), start=1):
            results[futures[fut]] = fut.result()
            done(k)
    return results  # type: ignore[return-value]


def _sweep_dask(vehicle, conditions, args, address, done) -> list[EnvelopeSamples]:
    try:
        from distributed import Client, as_completed
    except ImportError:  # pragma: no cover - depends on the installed extras
        raise ParameterError("dask", "needs dask.distributed: pip install 'nearlimits[dask]'") from None
    own = not isinstance(address, Client)
    try:
        client = Client(address, timeout="20s") if own else address
    except (OSError, TimeoutError) as exc:
        raise ParameterError("dask", f"cannot reach the Dask scheduler at {address!r}: {exc}") from None
    try:
        futures = [client.submit(_sample_one, vehicle, c, *args, pure=False) for c in conditions]
        index = {f.key: i for i, f in enumerate(futures)}
        results: list[EnvelopeSamples | None] = [None] * len(conditions)
        for k, fut in enumerate(as_completed(futures), start=1):
            results[index[fut.key]] = fut.result()
            done(k)
        return results  # type: ignore[return-value]
    finally:
        if own:
            client.close()


def union(samples: Sequence[EnvelopeSamples]) -> np.ndarray:
    """(sum n, 3) accelerations of several conditions stacked: e.g. the complete set over v_y0."""
    if not samples:
        raise ParameterError("samples", "need at least one set of samples")
    return np.concatenate([s.accel for s in samples], axis=0)


__all__ = [
    "sweep",
    "union",
    "vx_conditions",
    "vy_conditions",
    "mu_conditions",
    "Condition",
    "FIG2_VX_MPS",
    "FIT_VX_MPS",
    "FIG3_VY_MPS",
    "COMPLETE_VY_MPS",
    "FIG4_MU",
]
