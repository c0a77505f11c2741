"""A drive on another road in the same process: what it costs once the first drive has compiled.

    .venv/bin/python bench/bench_second_road.py

Drives 60 m of Spielberg with the 2DI at mu 1, then 0.6, then 0.45 (``wait_for_planner``: the
simulation waits for each solve) and prints each drive's wall time. With empty NLP and JAX caches
(``NEARLIMITS_CACHE_DIR``, ``NEARLIMITS_JAX_CACHE``) the first pays every compile; a later road
should pay none (the friction-dependent bounds are inputs of the NLP and of the period program).
"""

from __future__ import annotations

import time

from nearlimits.core.closed_loop import drive
from nearlimits.storage import load_track


def main() -> None:
    track = load_track(None)
    for mu in (1.0, 0.6, 0.45):
        t0 = time.perf_counter()
        m = drive(track, "2di", distance_m=60.0, mu=mu, wait_for_planner=True).metrics
        print(f"mu {mu}: {time.perf_counter() - t0:.1f} s wall, {m['distance_m']:.0f} m", flush=True)


if __name__ == "__main__":
    main()
