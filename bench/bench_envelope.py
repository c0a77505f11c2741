"""Benchmark of envelope sampling (Algorithm 1): warm time, compile time, peak memory, and the
ratio against the CommonRoad MB model driven by a Python RK4 loop (what users have today).

    .venv/bin/python bench/bench_envelope.py [--big 1000000] [--baseline-n 20]

Prints a Markdown block for BENCHMARKS.md. Timings are wall-clock on whatever machine runs it;
compare only ratios measured in the same run. Peak memory is the process's max RSS (Linux),
measured in a fresh subprocess per size so that one size does not inherit another's peak.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
import time

import numpy as np

_CHILD = r"""
import json, resource, sys, time
from nearlimits.core import berline
from nearlimits.core.envelope import sample_envelope
n = int(sys.argv[1])
t = time.perf_counter(); s = sample_envelope(berline(), 20.0, n_samples=n, seed=0); dt = time.perf_counter() - t
print(json.dumps({"n": n, "s": dt, "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def _timed(fn):
    t = time.perf_counter()
    out = fn()
    return time.perf_counter() - t, out


def commonroad_mb_rate(n: int) -> float | None:
    """Rollouts per second of CommonRoad's MB model (29 states) with a Python RK4 loop, 100 x 1 ms."""
    try:
        from vehiclemodels.init_mb import init_mb
        from vehiclemodels.parameters_vehicle2 import parameters_vehicle2
        from vehiclemodels.vehicle_dynamics_mb import vehicle_dynamics_mb
    except ImportError:
        return None
    p = parameters_vehicle2()
    rng = np.random.default_rng(0)
    x0 = np.asarray(init_mb([0.0, 0.0, 0.0, 20.0, 0.0, 0.0, 0.0], p), dtype=float)
    h = 1e-3

    def f(x, u):
        return np.asarray(vehicle_dynamics_mb(list(x), u, p), dtype=float)

    t = time.perf_counter()
    for _ in range(n):
        u = [rng.uniform(-0.4, 0.4), rng.uniform(-9.0, 4.0)]  # steering rate rad/s, long. accel m/s^2
        x = x0.copy()
        for _ in range(100):
            k1 = f(x, u)
            k2 = f(x + 0.5 * h * k1, u)
            k3 = f(x + 0.5 * h * k2, u)
            k4 = f(x + h * k3, u)
            x = x + (h / 6.0) * (k1 + 2 * k2 + 2 * k3 + k4)
    return n / (time.perf_counter() - t)


def numpy_reference_rate(n: int) -> float:
    """Rollouts per second of the same 9-DoF model run by numpy (bench/_numpy_reference.py)."""
    sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
    import _numpy_reference

    from nearlimits.core import berline
    from nearlimits.core.envelope import draw_controls

    controls = draw_controls(berline(), n, 0)
    t = time.perf_counter()
    _numpy_reference.rollout_accelerations(berline(), 20.0, controls)
    return n / (time.perf_counter() - t)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--interactive", type=int, default=20_000)
    ap.add_argument("--big", type=int, default=1_000_000, help="largest size for the memory check (0 to skip)")
    ap.add_argument("--baseline-n", type=int, default=20)
    ap.add_argument("--numpy-n", type=int, default=256, help="batch for the numpy reference of the same model")
    args = ap.parse_args()

    from nearlimits.core import berline
    from nearlimits.core.envelope import sample_envelope

    car = berline()
    rows = {}
    for dtype in ("float32", "float64"):
        cold, _ = _timed(lambda dtype=dtype: sample_envelope(car, 20.0, n_samples=args.n, seed=0, dtype=dtype))
        warm, _ = _timed(lambda dtype=dtype: sample_envelope(car, 20.0, n_samples=args.n, seed=1, dtype=dtype))
        rows[dtype] = {"cold_s": cold, "warm_s": warm, "compile_s": max(0.0, cold - warm), "rate": args.n / warm}
    sample_envelope(car, 20.0, n_samples=args.interactive, seed=0)
    inter, _ = _timed(lambda: sample_envelope(car, 20.0, n_samples=args.interactive, seed=1))
    memory = []
    for n in [args.n] + ([args.big] if args.big else []):
        out = subprocess.run([sys.executable, "-c", _CHILD, str(n)], capture_output=True, text=True, check=True)
        memory.append(json.loads(out.stdout.strip().splitlines()[-1]))
    mb = commonroad_mb_rate(args.baseline_n)
    numpy_rate = numpy_reference_rate(args.numpy_n)

    stamp = datetime.datetime.now().strftime("%Y-%m-%d %H:%M")
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    machine = platform.processor() or platform.machine()
    print(f"### {stamp}, {machine}, {os.cpu_count()} cores, load average {load:.1f} at the end")
    print(
        f"`.venv/bin/python bench/bench_envelope.py --n {args.n} --interactive {args.interactive} --big {args.big} "
        f"--baseline-n {args.baseline_n} --numpy-n {args.numpy_n}`"
    )
    print("(20 m/s, mu 1, v_y0 0, T = 0.1 s, dt = 1 ms, berline)\n")
    print("| measure | value |\n| --- | --- |")
    for dtype, r in rows.items():
        print(f"| {args.n} samples {dtype}, warm | {r['warm_s']:.2f} s ({r['rate']:.0f} rollouts/s) |")
        print(f"| {dtype} first call (compile + run) | {r['cold_s']:.2f} s (compile ~{r['compile_s']:.2f} s) |")
    print(f"| {args.interactive} samples float32, warm (interactive path) | {inter:.2f} s |")
    for m in memory:
        print(
            f"| peak RSS, {m['n']} samples in a fresh process | {m['rss_mb']:.0f} MB ({m['s']:.1f} s incl. compile) |"
        )
    ours = rows["float32"]["rate"]
    print(f"| numpy reference of the same model (batch of {args.numpy_n}) | {numpy_rate:.1f} rollouts/s |")
    print(f"| ratio, ours float32 / numpy reference | {ours / numpy_rate:.0f}x |")
    if mb is not None:
        ours = rows["float32"]["rate"]
        print(
            f"| CommonRoad MB + Python RK4 ({args.baseline_n} rollouts) | {mb:.1f} rollouts/s; "
            f"10^5 would take {1e5 / mb / 60:.0f} min |"
        )
        print(f"| ratio, ours float32 / CommonRoad MB | {ours / mb:.0f}x |")
    else:
        print("| CommonRoad MB | not installed (pip install commonroad-vehicle-models) |")


if __name__ == "__main__":
    main()
