"""Lap every shipped circuit with the 2DI planner in closed loop on the 9-DoF plant (real-time
deadline accounting: the simulation does not wait for the solver).

    .venv/bin/python bench/bench_drive.py [--laps 1] [--tracks Spielberg,Monza] [--planner 2di]
                                          [--segment-m L] [--out bench/results/drive.json]

Prints one Markdown row per circuit (lap time, violations, solve-time stats, missed deadlines,
RMS/max lateral error, max lateral acceleration in g, simulation speed = sim time / wall time)
and writes the full metrics (without the big arrays) as JSON.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import time
from pathlib import Path

from nearlimits.core.closed_loop import drive
from nearlimits.core.track import parse_tum_csv
from nearlimits.storage import data_path, write_json


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--laps", type=int, default=1)
    ap.add_argument("--tracks", default="")
    ap.add_argument("--planner", default="2di")
    ap.add_argument("--segment-m", type=float, default=None)
    ap.add_argument("--out", default="bench/results/drive.json")
    args = ap.parse_args()
    files = sorted(data_path("tracks").glob("*.csv"))
    if args.tracks:
        wanted = {t.lower() for t in args.tracks.split(",")}
        files = [f for f in files if f.stem.lower() in wanted]
    print(f"# bench_drive {datetime.date.today()} on {platform.node()} ({os.cpu_count()} cores), "
          f"planner {args.planner}")
    print("| circuit | length (m) | end | lap time (s) | violations (max m) | solve median / p95 / max (ms) | missed | "
          "RMS / max lat. err (m) | max a_y (g) | max speed (m/s) | sim/wall |")
    print("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |")
    rows = []
    for f in files:
        track = parse_tum_csv(f.read_text(), f.stem)
        t0 = time.perf_counter()
        res = drive(track, args.planner, laps=args.laps, distance_m=args.segment_m)
        wall = time.perf_counter() - t0
        m = res.metrics
        st = m["solve_time_ms"]
        if m["lap_time_s"] is not None:
            lap = f"{m['lap_time_s']:.2f}"
        else:
            lap = f"- ({m['distance_m']:.0f} m in {m['sim_time_s']:.1f} s)"
        print(f"| {track.name} | {track.length_m:.0f} | {m['end_reason']} | {lap} | "
              f"{m['track_violations']} ({m['max_track_violation_m']:.2f}) | "
              f"{st['median']:.1f} / {st['p95']:.1f} / {st['max']:.1f} | {m['missed_deadlines']} / {m['replans']} | "
              f"{m['rms_lateral_error_m']:.3f} / {m['max_lateral_error_m']:.3f} | {m['max_lateral_accel_g']:.2f} | "
              f"{m['max_speed_mps']:.1f} | {m['sim_time_s'] / wall:.2f} |", flush=True)
        rows.append({k: v for k, v in m.items() if k not in ("speed_profile", "compute_time")} | {"wall_total_s": wall})
    out = Path(args.out)
    write_json(out, {"date": str(datetime.date.today()), "machine": platform.node(), "cores": os.cpu_count(),
                     "planner": args.planner, "laps": args.laps, "rows": rows})
    print(f"wrote {out}")


if __name__ == "__main__":
    main()
