"""A drive with another car, or other controller gains, in the same process: what it costs once
the first drive has compiled.

    .venv/bin/python bench/bench_second_car.py

Drives 60 m of Spielberg with the 2DI (``wait_for_planner``: the simulation waits for each solve)
with the berline, then a renamed copy 0.5 kg heavier, then the berline under other lateral gains,
then the berline again, and prints each drive's wall time and how many closed-loop period
programs the process has compiled. With empty NLP and JAX caches (``NEARLIMITS_CACHE_DIR``,
``NEARLIMITS_JAX_CACHE``) the first drive pays every compile; the others should pay none (the
vehicle's numbers and the gains are inputs of the period program). The last drive is the warm
cost of a drive, for comparison.
"""

from __future__ import annotations

import time

from nearlimits.core import berline, tracking
from nearlimits.core.closed_loop import drive
from nearlimits.storage import load_track


def _compiled() -> int:
    try:  # the period program's own module since 2026-12-22; core.tracking before
        from nearlimits.core import tracking_period as period
    except ImportError:
        period = tracking
    count = getattr(period, "compiled_period_programs", None)
    return count() if count else period.run_period._cache_size()  # code before the period took the car as input


def main() -> None:
    track = load_track(None)
    car = berline()
    runs = (
        ("berline", car, None),
        ("renamed, 0.5 kg heavier", car.replace(name="heavier", mass_kg=car.mass_kg + 0.5), None),
        ("other gains (omega_n 1.8 rad/s)", car, tracking.TrackingGains(omega_n_radps=1.8)),
        ("berline again", car, None),
    )
    for label, vehicle, gains in runs:
        t0 = time.perf_counter()
        m = drive(track, "2di", vehicle=vehicle, gains=gains, distance_m=60.0, wait_for_planner=True).metrics
        print(
            f"{label}: {time.perf_counter() - t0:.1f} s wall, {m['distance_m']:.0f} m, "
            f"{_compiled()} period programs compiled",
            flush=True,
        )


if __name__ == "__main__":
    main()
