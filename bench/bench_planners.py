"""Solve time of both MPC planners over 50 replans on a Spielberg segment (the plan followed
perfectly, one replan every 0.1 s), with and without obstacles.

    .venv/bin/python bench/bench_planners.py

Prints wall-clock and CPU-time median / p95 / max per replan (ms), iterations and failures.
The first solve (cold) is excluded; NLP builds happen in prepare(), outside the timing.
"""

from __future__ import annotations

import os
import platform
import time

import numpy as np

from nearlimits.core.planners import Obstacle, PlannerState, make_planner
from nearlimits.storage import load_track


def advance(plan, dt):
    f = lambda a: float(np.interp(dt, plan.t_s, a))  # noqa: E731
    return PlannerState(f(plan.s_m), f(plan.n_m), f(plan.xi_rad), f(plan.vx_mps), f(plan.vy_mps),
                        f(plan.yaw_rate_radps))


def run(name, track, obstacles, n=50, s0=1000.0):
    planner = make_planner(name, track)
    planner.prepare(obstacles)
    state = PlannerState(s0, 0.0, 0.0, 20.0, 0.0, 0.0)
    wall, cpu, iters = [], [], []
    for i in range(n + 1):
        c0 = time.process_time()
        plan = planner.plan(state, obstacles)
        c1 = time.process_time()
        if i > 0:
            wall.append(plan.solve_time_s * 1e3)
            cpu.append((c1 - c0) * 1e3)
            iters.append(planner.last_iterations)
        state = advance(plan, 0.1)
    w, c = np.array(wall), np.array(cpu)
    print(f"{name:9s} obstacles={len(obstacles)}  wall ms median {np.median(w):5.1f} p95 {np.percentile(w, 95):5.1f} "
          f"max {w.max():5.1f} | cpu ms median {np.median(c):5.1f} p95 {np.percentile(c, 95):5.1f} max {c.max():5.1f} "
          f"| iterations median {np.median(iters):.0f} max {max(iters)} | failures {planner.n_failures} "
          f"| s {s0:.0f} -> {state.s_m:.0f} m")


if __name__ == "__main__":
    track = load_track(None)
    print(f"{time.strftime('%Y-%m-%d %H:%M')}  {platform.processor() or platform.machine()}  cores {os.cpu_count()}  "
          f"load {os.getloadavg()[0]:.1f}")
    obstacles = (Obstacle(1040.0, 0.0, 1.0), Obstacle(1090.0, 1.5, 1.0), Obstacle(1150.0, -1.5, 1.0))
    for name in ("2di", "kinematic"):
        run(name, track, ())
        run(name, track, obstacles)
