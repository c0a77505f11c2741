"""Time-to-screen of the envelope view after a slider move, against the sampler alone for the same
count, measured in one run (issue 13, item 2: full view <= 1.2x the sampler's time, coarse <= 0.5 s).

Drives an EnvelopePanel on an in-process viser server (no browser: the time measured is from the
request to the scene update being queued for the websocket) with the real sampler, after a
warm-up that compiles every program used (the viewer's chunk at this speed, and the sampler's
batch for the full count). Each move is a new mu (nothing cached); before or after it (alternating,
so a load change on a shared machine hits both alike) ``sample_envelope`` alone samples the same
count at a neighbouring mu. Prints per move: coarse, full (from the request, debounce included)
and the sampler's time, and their ratio; then the medians.

    .venv/bin/python bench/bench_viewer.py [--samples 20000] [--moves 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import numpy as np
import viser

from nearlimits.core import preset
from nearlimits.core.envelope import sample_envelope
from nearlimits.services import COARSE_SAMPLES, EnvelopeQuery, Runtime
from nearlimits.web.envelope_view import DEBOUNCE_S, EnvelopePanel

VX_MPS = 20.0


def sampler_alone(car, mu: float, n: int) -> float:
    t0 = time.perf_counter()
    sample_envelope(car, VX_MPS, 0.0, mu, n_samples=n)
    return time.perf_counter() - t0


def viewer_move(panel: EnvelopePanel, mu: float) -> tuple[float, float]:
    """(coarse, full) seconds from the request to the scene update."""
    panel.last_timings.clear()
    t0 = time.perf_counter()
    panel.mu.value = mu
    panel.request()
    coarse = None
    while "full" not in panel.last_timings:
        if coarse is None and "coarse" in panel.last_timings:
            coarse = time.perf_counter() - t0
        time.sleep(0.005)
    full = time.perf_counter() - t0
    return (coarse if coarse is not None else full), full


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=20_000)
    ap.add_argument("--moves", type=int, default=3)
    args = ap.parse_args()
    car = preset("berline")
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    envelopes = Runtime.create(cache_size=256).envelopes
    t0 = time.perf_counter()
    envelopes.progressive(EnvelopeQuery(car, VX_MPS, 0.0, 0.95, args.samples), COARSE_SAMPLES)
    sampler_alone(car, 0.96, args.samples)
    print(f"warm-up (JIT + first samples): {time.perf_counter() - t0:.1f} s")
    panel = EnvelopePanel(server.gui, server.scene, envelopes)
    panel.n.value = args.samples
    while "full" not in panel.last_timings:
        time.sleep(0.01)
    rows = []
    for i, mu in enumerate(np.linspace(0.9, 0.5, args.moves)):
        mu = float(round(mu, 2))
        if i % 2 == 0:
            alone = sampler_alone(car, mu + 0.01, args.samples)
            coarse, full = viewer_move(panel, mu)
        else:
            coarse, full = viewer_move(panel, mu)
            alone = sampler_alone(car, mu + 0.01, args.samples)
        rows.append((mu, coarse, full, alone, full / alone))
        print(
            f"mu {mu:.2f}: coarse {coarse:.2f} s, full {full:.2f} s (debounce {DEBOUNCE_S:.2f} s included), "
            f"sampler alone {alone:.2f} s: ratio {full / alone:.2f}"
        )
    panel.close()
    panel.join()
    server.stop()
    med = np.median(np.array([r[1:] for r in rows]), axis=0)
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load "
        f"{os.getloadavg()[0]:.1f}; {args.samples} samples, median coarse {med[0]:.2f} s, full {med[1]:.2f} s, "
        f"sampler {med[2]:.2f} s, full / sampler {med[3]:.2f}"
    )


if __name__ == "__main__":
    main()
