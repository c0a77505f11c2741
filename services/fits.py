"""The convex approximation as a service: how well one covers a sampled envelope, and fitting one."""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from nearlimits.core.approximation import ConvexApproximation
from nearlimits.core.fitting import approximation_quality, fit_approximation

from .envelopes import EnvelopeQuery, Sampler, compute
from .inputs import jsonable
from .jobs import WorkContext


def quality(query: EnvelopeQuery, approx: ConvexApproximation, ctx: WorkContext, sampler: Sampler) -> dict[str, Any]:
    """Share of the sampled accelerations ``approx`` contains at v_x, and core.fitting's figures."""
    t0 = time.perf_counter()
    samples = compute(query, ctx.progress, sampler).samples
    inside = approx.contains(samples.accel, query.vx_mps)
    figures = jsonable(approximation_quality(approx, [samples], seed=query.seed)[0])
    return {
        "vehicle": query.vehicle.name,
        "vx": query.vx_mps,
        "vy": query.vy_mps,
        "mu": query.mu,
        "samples": query.n_samples,
        "seed": query.seed,
        "coverage": float(np.mean(inside)),
        "figures": figures,
        "elapsed_s": time.perf_counter() - t0,
    }


def fit(
    vehicle,
    n_samples: int,
    seed: int,
    mu: float,
    vx_sweep_mps: Sequence[float],
    ctx: WorkContext,
    fitter: Callable[..., Any] = fit_approximation,
) -> dict[str, Any]:
    """Fit the approximation over a v_x sweep (m/s) at friction mu; JSON-ready result."""
    # workers=1: the job pool already bounds concurrency; one job must not fan out further.
    result = fitter(
        vehicle,
        n_samples=n_samples,
        seed=seed,
        mu=mu,
        vx_sweep_mps=tuple(vx_sweep_mps),
        workers=1,
        progress=ctx.progress,
    )
    return {"approximation": result.approximation.to_dict(), "fit": jsonable(result.to_dict())}
