"""Race lines on every shipped circuit: lap times and solve times of both methods (issue 10).

    .venv/bin/python bench/bench_racelines.py [--no-drive-curve] [Spielberg Monza ...]

For the berline with the paper's constants at mu = 1, per circuit: the centreline's QSS lap, the
minimum-curvature line's QSS lap (and, in brackets, the same without the car's drive at speed,
``GripLimits.drive_curve``), the minimum-time OCP's own lap and the QSS lap on its line, the wall
time of each method's whole call and the OCP's IPOPT iterations, and the minimum-curvature
profile's top speed. ``--no-drive-curve`` runs everything on the approximation alone (the paper).
Prints one Markdown row per circuit. The solves are single-threaded; compare two versions in one
run, one after the other, on a machine with nothing else running.
"""

from __future__ import annotations

import argparse
import time

from nearlimits.core.approximation import paper_approximation
from nearlimits.core.raceline import centreline, min_curvature_line
from nearlimits.core.raceline_mintime import min_time_line
from nearlimits.core.speed_profile import grip_limits
from nearlimits.core.vehicle import berline
from nearlimits.storage import load_track

CIRCUITS = ("Spielberg", "Budapest", "Zandvoort", "Monza", "Silverstone", "Suzuka")


def row(name: str, drive_curve: bool) -> str:
    car = berline()
    with_car = grip_limits(paper_approximation(), car, 1.0)
    paper_only = grip_limits(paper_approximation(), car, 1.0, drive_curve=False)
    limits = with_car if drive_curve else paper_only
    track = load_track(name)
    centre = centreline(track, limits).lap_time_s
    t = time.perf_counter()
    mincurv = min_curvature_line(track, car, limits)
    mincurv_s = time.perf_counter() - t
    without = min_curvature_line(track, car, paper_only).lap_time_s
    t = time.perf_counter()
    mintime = min_time_line(track, car, limits)
    mintime_s = time.perf_counter() - t
    ocp_lap = mintime.info["ocp_lap_time_s"]
    return (f"| {name} | {centre:.2f} | {mincurv.lap_time_s:.2f} ({without:.2f}) | {ocp_lap:.2f} "
            f"| {mintime.lap_time_s:.2f} | {mincurv_s:.1f} | {mintime_s:.1f} ({mintime.info.get('iterations')}) "
            f"| {mincurv.v_mps.max():.1f} |")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("circuits", nargs="*", default=list(CIRCUITS), help="shipped circuit names")
    parser.add_argument("--no-drive-curve", action="store_true", help="the approximation alone (the paper)")
    args = parser.parse_args()
    print("| circuit | centreline QSS s | min-curvature QSS s (without the drive cap) | min-time OCP s "
          "| QSS on the min-time line s | min-curvature solve s | min-time solve s (iterations) | top speed m/s |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- |")
    for name in args.circuits:
        print(row(name, not args.no_drive_curve), flush=True)


if __name__ == "__main__":
    main()
