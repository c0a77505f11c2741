"""Time-to-screen of the envelope view after a slider move (issue 5, item 3: coarse <= 0.5 s,
full <= 1 s for 2x10^4 samples).

Drives an EnvelopePanel on an in-process viser server (no browser: the time measured is from the
request to the scene update being queued for the websocket) with the real sampler, after a
warm-up at the same speed so JIT compilation is excluded. Moves mu through a few values (each a
new condition, nothing cached) and prints the coarse and full times for each.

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
from nearlimits.services import COARSE_SAMPLES, EnvelopeQuery, Runtime
from nearlimits.web.envelope_view import DEBOUNCE_S, EnvelopePanel


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--samples", type=int, default=20_000)
    ap.add_argument("--moves", type=int, default=3)
    args = ap.parse_args()
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    envelopes = Runtime.create(cache_size=256).envelopes
    t0 = time.perf_counter()
    envelopes.progressive(EnvelopeQuery(preset("berline"), 20.0, 0.0, 0.95, args.samples), COARSE_SAMPLES)
    print(f"warm-up (JIT + first samples): {time.perf_counter() - t0:.1f} s")
    panel = EnvelopePanel(server.gui, server.scene, envelopes)
    panel.n.value = args.samples
    rows = []
    for mu in np.linspace(0.9, 0.5, args.moves):
        panel.last_timings.clear()
        panel.mu.value = float(round(mu, 2))
        panel.request()
        while "full" not in panel.last_timings:
            time.sleep(0.01)
        rows.append((mu, panel.last_timings.get("coarse", float("nan")), panel.last_timings["full"]))
        print(
            f"mu {mu:.2f}: coarse {rows[-1][1]:.2f} s, full {rows[-1][2]:.2f} s (after a {DEBOUNCE_S:.2f} s debounce)"
        )
    panel.close()
    server.stop()
    print(
        f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs; median coarse "
        f"{np.median([r[1] for r in rows]):.2f} s, full {np.median([r[2] for r in rows]):.2f} s"
    )


if __name__ == "__main__":
    main()
