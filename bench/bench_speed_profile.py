"""The QSS speed profile (core/speed_profile.py) on every shipped circuit: how long one profile takes.

    .venv/bin/python bench/bench_speed_profile.py

Builds each shipped circuit's centreline and minimum-curvature line once (the lines are not
timed), then times ``qss_speed_profile`` on all twelve for the berline's shipped approximation in
three settings: dry, wet (mu 0.6) and dry with the drive lost while cornering
(``drive_lateral_mps2`` 9). Prints each profile's time, lap time and passes, and the total. The
profile is sequential Python (forward-backward passes), so it is CPU-bound on one core; compare
two versions in one run, one after the other.
"""

from __future__ import annotations

import json
import math
import time

import numpy as np

from nearlimits.core import raceline
from nearlimits.core.approximation import ConvexApproximation
from nearlimits.core.speed_profile import grip_limits, qss_speed_profile
from nearlimits.core.track import parse_tum_csv
from nearlimits.core.vehicle import berline
from nearlimits.storage import data_path

CIRCUITS = ("Spielberg", "Monza", "Budapest", "Zandvoort", "Silverstone", "Suzuka")
SETTINGS = (("dry", 1.0, math.inf), ("wet", 0.6, math.inf), ("dry, drive-limited", 1.0, 9.0))


def main() -> None:
    car = berline()
    approx = ConvexApproximation.from_dict(json.loads(data_path("berline-approximation.json").read_text()))
    lines = []
    for name in CIRCUITS:
        track = parse_tum_csv(data_path("tracks", f"{name}.csv").read_text(), name)
        offsets, _ = raceline.min_curvature_offsets(track, raceline.line_half_width(car))
        for kind, n in (("centreline", np.zeros(len(track.s_m))), ("race line", offsets)):
            x, y = track.from_frenet(track.s_m, n)
            lines.append((f"{name} {kind}", raceline.line_geometry(x, y)))
    total = 0.0
    for label, mu, drive_lateral in SETTINGS:
        limits = grip_limits(approx, car, mu, drive_lateral_mps2=drive_lateral)
        for name, (s, _, kappa, length) in lines:
            t0 = time.perf_counter()
            prof = qss_speed_profile(s, kappa, length, limits)
            dt = time.perf_counter() - t0
            total += dt
            print(f"{label:20s} {name:24s} {len(s):5d} samples  {dt:6.3f} s  lap {prof.lap_time_s:8.3f} s  "
                  f"passes {prof.passes}")
    print(f"total {total:.2f} s for {len(SETTINGS) * len(lines)} profiles")


if __name__ == "__main__":
    main()
