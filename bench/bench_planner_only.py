"""The planner alone: laps driven by the 2DI's own model, each replan started from the previous
plan's state one replanning period on (no 9-DoF car, no tracking controller), against the QSS lap
of the bound it plans with. What separates this lap from the closed-loop one is the execution;
what separates it from the QSS lap is the planner (horizon, margins, local track models).

    .venv/bin/python bench/bench_planner_only.py [--tracks Spielberg,Monza] [--viability raceline]
                                                 [--laps 2] [--out bench/results/planner_only.json]

Prints one Markdown row per circuit: the flying lap (the last of ``--laps``), the bound's QSS lap,
the gap, and the ground distance between successive states over the planned speed times the
period (1.0 when the plan moves as fast as its speed says; a plan that crabs moves faster).
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import time

import numpy as np

from nearlimits.core.closed_loop import configure
from nearlimits.core.planners import PlannerState
from nearlimits.core.track import parse_tum_csv
from nearlimits.core.vehicle import berline
from nearlimits.storage import data_path, write_json

PERIOD_S = 0.1
"""Replanning period, s (the closed loop's 10 Hz)."""


def planner_only_lap(track, viability: str, laps: int) -> dict:
    """Drive ``laps`` laps of ``track`` with the berline's 2DI on its own model (see the module doc)."""
    cfg = configure(track, "2di", vehicle=berline(), distance_m=None, wait_for_planner=True,
                    planner_options={"viability": viability}, mu=1.0, laps=laps, obstacles=(), approximation=None,
                    replan_hz=1.0 / PERIOD_S, max_time_s=None, start_s_m=0.0, start_speed_mps=10.0, gains=None,
                    replay_hz=20.0)
    planner, L = cfg.planner, track.length_m
    state = PlannerState(0.0, 0.0, 0.0, 10.0, 0.0, 0.0)
    t, marks, rows, failures, t0 = 0.0, [], [], 0, time.perf_counter()
    while state.s_m < laps * L and t < 400.0 * laps:
        plan = planner.plan(state)
        failures += not plan.success
        state = PlannerState(*(float(np.interp(PERIOD_S, plan.t_s, a)) for a in (
            plan.s_m, plan.n_m, plan.xi_rad, plan.vx_mps, plan.vy_mps, plan.yaw_rate_radps)))
        t += PERIOD_S
        rows.append((state.s_m, state.n_m, state.vx_mps))
        while len(marks) < laps and state.s_m >= (len(marks) + 1) * L:
            marks.append(t)
    r = np.array(rows)
    last = (r[1:, 0] >= (laps - 1) * L) & (r[1:, 0] < laps * L)
    x, y = track.from_frenet(np.mod(r[:, 0], L), r[:, 1])
    ground = np.hypot(np.diff(x), np.diff(y))[last].sum()
    planned = (0.5 * (r[1:, 2] + r[:-1, 2]) * PERIOD_S)[last].sum()
    flying = marks[-1] - (marks[-2] if laps > 1 else 0.0) if len(marks) == laps else None
    qss = planner.viability_line.lap_time_s if planner.viability_line is not None else None
    return {"track": track.name, "viability": viability, "laps": laps, "lap_marks_s": marks,
            "flying_lap_s": flying, "qss_lap_s": qss,
            "gap": (flying / qss - 1.0) if flying and qss else None,
            "ground_over_planned": float(ground / planned), "failures": failures,
            "wall_s": time.perf_counter() - t0}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--tracks", default="")
    ap.add_argument("--viability", default="raceline", choices=("raceline", "centreline"))
    ap.add_argument("--laps", type=int, default=2)
    ap.add_argument("--out", default="bench/results/planner_only.json")
    args = ap.parse_args()
    files = sorted(data_path("tracks").glob("*.csv"))
    if args.tracks:
        wanted = set(args.tracks.split(","))
        files = [f for f in files if f.stem in wanted]
    print(f"# bench_planner_only {datetime.date.today()} on {platform.node()} ({os.cpu_count()} cores), "
          f"viability {args.viability}, {args.laps} laps")
    print("| circuit | flying lap (s) | QSS of its bound (s) | gap | ground / planned distance | failures | wall (s) |")
    print("| --- | --- | --- | --- | --- | --- | --- |")
    results = []
    for f in files:
        res = planner_only_lap(parse_tum_csv(f.read_text(), f.stem), args.viability, args.laps)
        results.append(res)
        fly = f"{res['flying_lap_s']:.1f}" if res["flying_lap_s"] else "-"
        qss = f"{res['qss_lap_s']:.2f}" if res["qss_lap_s"] else "-"
        gap = f"{100 * res['gap']:+.1f} %" if res["gap"] is not None else "-"
        print(f"| {f.stem} | {fly} | {qss} | {gap} | {res['ground_over_planned']:.4f} | {res['failures']} | "
              f"{res['wall_s']:.0f} |")
    write_json(args.out, {"date": str(datetime.date.today()), "machine": platform.node(), "rows": results})
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
