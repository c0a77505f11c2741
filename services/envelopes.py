"""Envelopes of feasible accelerations (the paper's Algorithm 1) as the product serves them.

One query type, one result type and one cache for every front end. The viewer samples a query
progressively in chunks; chunk k of a query is samples [k c, (k+1) c) of the SAME seed's stream
(``sample_envelope(first_sample=...)``), so the stacked chunks are point for point the cloud
``POST /api/envelope`` returns for (vehicle, condition, n, seed), and any prefix of chunks is
itself the answer to a smaller query.
"""

from __future__ import annotations

import dataclasses
import threading
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from nearlimits.core import NearLimitsError, VehicleParams
from nearlimits.core.envelope import sample_envelope
from nearlimits.core.geometry import convex_hull_3d

from .cache import ResultCache

Sampler = Callable[..., Any]
"""sample_envelope(vehicle, vx_mps, vy_mps=, mu=, n_samples=, seed=, horizon_s=, dtype=, progress=, first_sample=)."""

COARSE_SAMPLES = 2_000
"""The viewer's chunk: sample count of its fast first answer, and of every later chunk."""
DEFAULT_SAMPLES = 20_000
"""Sample count of the viewer's full answer."""


@dataclasses.dataclass(frozen=True)
class EnvelopeQuery:
    """One sampling: vehicle, initial condition (v_x0, v_y0 m/s, mu), samples [first_sample,
    first_sample + n_samples) of the stream of ``seed``, horizon T (s) and float precision."""

    vehicle: VehicleParams
    vx_mps: float
    vy_mps: float = 0.0
    mu: float = 1.0
    n_samples: int = DEFAULT_SAMPLES
    seed: int = 0
    horizon_s: float = 0.1
    precision: str = "float32"
    first_sample: int = 0

    def chunk(self, k: int, size: int) -> EnvelopeQuery:
        """Chunk k of ``size`` samples of this query (the last one may be shorter)."""
        start = k * size
        return dataclasses.replace(
            self, first_sample=self.first_sample + start, n_samples=min(size, self.n_samples - start)
        )

    def prefix(self, n_samples: int) -> EnvelopeQuery:
        """The first ``n_samples`` of this query."""
        return dataclasses.replace(self, n_samples=n_samples)

    def same_condition(self, other: EnvelopeQuery) -> bool:
        """Same vehicle, seed stream, horizon and precision (v_x, v_y, mu and n may differ)."""
        return (
            self.vehicle == other.vehicle
            and self.seed == other.seed
            and self.horizon_s == other.horizon_s
            and self.precision == other.precision
            and self.first_sample == other.first_sample
        )


@dataclasses.dataclass(frozen=True)
class StackedSamples:
    """Samples of consecutive chunks of one query, stacked (the fields the views and the API read)."""

    accel: np.ndarray
    controls: np.ndarray
    vx_mps: float
    vy_mps: float
    mu: float
    seed: int
    first_samples: tuple[int, ...]
    vehicle_name: str


@dataclasses.dataclass(frozen=True)
class EnvelopeResult:
    """Samples (accel (n, 3): a_X, a_Y m/s^2, a_psi rad/s^2; controls (n, 3): T_f, T_r N m, delta
    rad) plus their convex hull (outward faces) and how long sampling and the hull took, s."""

    query: EnvelopeQuery
    samples: Any
    hull_vertices: np.ndarray
    hull_faces: np.ndarray
    sample_time_s: float
    hull_time_s: float

    @property
    def accel(self) -> np.ndarray:
        return np.asarray(self.samples.accel, dtype=np.float64)

    @property
    def controls(self) -> np.ndarray:
        return np.asarray(self.samples.controls, dtype=np.float64)

    @property
    def vehicle(self) -> str:
        return self.query.vehicle.name

    def summary(self) -> dict[str, Any]:
        """Ranges of the cloud (units in the keys) and the sampling time."""
        a = self.accel

        def span(col: int) -> list[float]:
            return [float(a[:, col].min()), float(a[:, col].max())]

        return {
            "n": int(a.shape[0]),
            "ax_range_mps2": span(0),
            "ay_range_mps2": span(1),
            "apsi_range_radps2": span(2),
            "max_abs_ay_mps2": float(np.abs(a[:, 1]).max()),
            "elapsed_s": self.sample_time_s,
        }


def convex_hull(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (k, 3), outward faces (m, 3)); empty arrays when the points span no volume."""
    try:
        v, f = convex_hull_3d(points)
    except NearLimitsError:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return np.asarray(v, dtype=float), np.asarray(f, dtype=np.int64)


def compute(
    query: EnvelopeQuery, progress: Callable[[float], None] | None = None, sampler: Sampler = sample_envelope
) -> EnvelopeResult:
    """Sample ``query`` and take the hull of its cloud (no cache)."""
    t0 = time.perf_counter()
    samples = sampler(
        query.vehicle,
        query.vx_mps,
        vy_mps=query.vy_mps,
        mu=query.mu,
        n_samples=query.n_samples,
        seed=query.seed,
        horizon_s=query.horizon_s,
        dtype=query.precision,
        progress=progress,
        first_sample=query.first_sample,
    )
    t1 = time.perf_counter()
    hv, hf = convex_hull(np.asarray(samples.accel, dtype=float))
    return EnvelopeResult(query, samples, hv, hf, t1 - t0, time.perf_counter() - t1)


def stack(query: EnvelopeQuery, parts: list[EnvelopeResult]) -> EnvelopeResult:
    """One result from consecutive chunks of ``query``; the hull of a union is the hull of the
    chunks' hull vertices, so it costs a hull of a few hundred points, not of every sample."""
    if len(parts) == 1:
        return dataclasses.replace(parts[0], query=query)
    accel = np.concatenate([p.accel for p in parts])
    controls = np.concatenate([p.controls for p in parts])
    t0 = time.perf_counter()
    hv, hf = convex_hull(np.concatenate([p.hull_vertices for p in parts]))
    samples = StackedSamples(
        accel,
        controls,
        query.vx_mps,
        query.vy_mps,
        query.mu,
        query.seed,
        tuple(p.query.first_sample for p in parts),
        query.vehicle.name,
    )
    return EnvelopeResult(
        query,
        samples,
        hv,
        hf,
        sum(p.sample_time_s for p in parts),
        sum(p.hull_time_s for p in parts) + time.perf_counter() - t0,
    )


class Envelopes:
    """Cache-or-compute of envelopes over the runtime's one :class:`ResultCache` and sampler.

    ``progressive`` samples one chunk at a time under a lock shared by every viewer tab (one
    sampling of the viewer's at a time on this machine; API requests are bounded by the
    request pool instead).
    """

    def __init__(self, cache: ResultCache, sampler: Sampler = sample_envelope):
        self.cache = cache
        self.sampler = sampler
        self._chunk_lock = threading.Lock()

    def cached(self, query: EnvelopeQuery) -> EnvelopeResult | None:
        return self.cache.peek(query)

    def compute(self, query: EnvelopeQuery, progress: Callable[[float], None] | None = None) -> EnvelopeResult:
        return compute(query, progress, self.sampler)

    def get(self, query: EnvelopeQuery, progress: Callable[[float], None] | None = None) -> EnvelopeResult:
        """The cached result of ``query``, else computed and cached."""
        found = self.cache.get(query)
        if found is None:
            found = self.compute(query, progress)
            self.cache.put(query, found)
        return found

    def nearest(self, query: EnvelopeQuery) -> EnvelopeResult | None:
        """The cached result closest to ``query`` among the same vehicle, seed, horizon and
        precision (distance in v_x/35 m/s, v_y/8 m/s and mu units; more samples break ties)."""
        found = [r for k, r in self.cache.items() if isinstance(k, EnvelopeQuery) and k.same_condition(query)]
        if not found:
            return None

        def dist(r: EnvelopeResult) -> float:
            k = r.query
            return (
                abs(k.vx_mps - query.vx_mps) / 35.0
                + abs(k.vy_mps - query.vy_mps) / 8.0
                + abs(k.mu - query.mu)
                - 1e-9 * k.n_samples
            )

        return min(found, key=dist)

    def progressive(
        self,
        query: EnvelopeQuery,
        chunk: int,
        on_chunk: Callable[[int, int, EnvelopeResult], bool | None] | None = None,
        progress: Callable[[str], Callable[[float], None]] | None = None,
    ) -> EnvelopeResult | None:
        """``query`` sampled as ceil(n / chunk) chunks of ``chunk`` samples, stacked as they come.

        ``on_chunk(k, n_chunks, stacked_so_far)`` returning False stops early (returns None);
        ``progress(stage)`` gives the progress callback of a chunk ('coarse', 'partial', 'full').
        The complete result is cached under ``query``: the API finds it, and vice versa.
        """
        done = self.cached(query)
        if done is not None:
            return done
        chunk = max(1, min(int(chunk), query.n_samples))
        n_chunks = -(-query.n_samples // chunk)
        parts: list[EnvelopeResult] = []
        stacked = None
        for k in range(n_chunks):
            stage = "coarse" if k == 0 and n_chunks > 1 else ("full" if k == n_chunks - 1 else "partial")
            with self._chunk_lock:
                done = self.cached(query)  # another tab may have finished it meanwhile
                if done is not None:
                    return done
                parts.append(self.compute(query.chunk(k, chunk), progress(stage) if progress else None))
            last = k == n_chunks - 1
            stacked = stack(query if last else query.prefix(min((k + 1) * chunk, query.n_samples)), parts)
            if last:
                self.cache.put(query, stacked)
            if on_chunk is not None and on_chunk(k, n_chunks, stacked) is False:
                return None
        return stacked
