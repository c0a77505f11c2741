"""Benchmark of the model's kernel: batched constant-control 0.1 s rollouts (100 RK4 steps of 1 ms
at 20 m/s, the inner loop of the paper's Algorithm 1), rollouts per second.

    .venv/bin/python bench/bench_rollouts.py [--sizes 10000 100000] [--baseline-n 10000] [--no-write]

Configurations, each measured in a fresh subprocess (clean compile time and peak memory):

- ``plain``: the straightforward JAX formulation, jnp's exact atan/sin/cos/exp, ``jax.vmap`` of a
  single-state ``lax.scan`` of ``model.rk4_step``, one device (what the first model did);
- ``fast``: the shipped path: core._fastmath's polynomial functions, the field-major batched
  ``model.step``, the batch sharded over every device by ``core._parallel.batched_map``;
- ``fast-1dev``: the same on one device, to separate the two gains.

Reported per configuration: warm wall time (best of ``--repeats``) as rollouts/s, CPU seconds per
10^4 rollouts (all threads; less sensitive than wall time to other jobs on a shared machine),
compile time (first call minus a warm call), peak RSS of the process. Writes a dated entry with
machine and command into the "Rollouts" section of BENCHMARKS.md (that section only).
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SECTION = "## Rollouts"
MARKER = "<!-- bench/bench_rollouts.py -->"

_CHILD = r"""
import json, os, resource, sys, time
config, dtype_name, n, repeats = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
if config == "fast-1dev":
    os.environ["NEARLIMITS_HOST_DEVICES"] = "1"
import numpy as np
import jax, jax.numpy as jnp
from nearlimits.core import _fastmath, _parallel, berline, model

vehicle = berline()
dtype = jnp.dtype(dtype_name)
vx = 20.0
substeps = model.substeps_for_speed(vehicle, vx)
state0 = model.initial_state(vehicle, vx, 0.0, dtype)
rng = np.random.default_rng(0)
lo, hi = np.array(vehicle.control_lower), np.array(vehicle.control_upper)
controls = (lo + (hi - lo) * rng.random((n, 3))).astype(dtype)

if config == "plain":
    _fastmath.set_fast_math(False)

    def one(u):
        body = lambda s, _: (model.rk4_step(vehicle, s, u, 1.0, 1e-3), None)
        return jax.lax.scan(body, state0, None, length=100)[0]

    compiled = jax.jit(jax.vmap(one))
    run = lambda: np.asarray(compiled(jnp.asarray(controls)))
else:
    def kernel(u):
        s = jnp.broadcast_to(state0, (u.shape[0], model.STATE_SIZE))
        body = lambda s, _: (model.step(vehicle, s, u, 1.0, 1e-3, substeps), None)
        return jax.lax.scan(body, s, None, length=100)[0]

    # Chunks of 8192 rollouts per device keep the working set in cache (one 10^5 chunk is slower).
    run = lambda: _parallel.batched_map(kernel, controls, batch_size=8192 * _parallel.device_count())

t0 = time.perf_counter(); first = run(); t_first = time.perf_counter() - t0
walls, cpus = [], []
for _ in range(repeats):
    c0, t0 = time.process_time(), time.perf_counter()
    out = run()
    walls.append(time.perf_counter() - t0); cpus.append(time.process_time() - c0)
assert out.dtype == dtype and np.all(np.isfinite(out)), "non-finite or promoted rollout"
print(json.dumps({
    "config": config, "dtype": dtype_name, "n": n, "devices": _parallel.device_count(),
    "wall_s": min(walls), "cpu_s": min(cpus), "compile_s": max(0.0, t_first - min(walls)),
    "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    "mean_final_vx": float(np.mean(out[:, 3])),
}))
"""


def _machine() -> str:
    model_name = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model_name = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    load = ", ".join(f"{x:.1f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "n/a"
    return f"{model_name}, {cores} cores, Python {platform.python_version()}; load average at start {load}"


def _measure(config: str, dtype: str, n: int, repeats: int) -> dict:
    env = dict(os.environ)
    proc = subprocess.run(
        [sys.executable, "-c", _CHILD, config, dtype, str(n), str(repeats)],
        capture_output=True,
        text=True,
        env=env,
        cwd=ROOT,
    )
    if proc.returncode != 0:
        raise RuntimeError(f"{config} {dtype} n={n} failed:\n{proc.stderr[-3000:]}")
    result = json.loads(proc.stdout.strip().splitlines()[-1])
    print(
        f"  {config:9s} {dtype:7s} n={n:>7d}: {n / result['wall_s']:9.0f} rollouts/s "
        f"(cpu {result['cpu_s']:.2f} s, compile {result['compile_s']:.1f} s, rss {result['rss_mb']:.0f} MB)",
        flush=True,
    )
    return result


def _table(results: list[dict], baseline: dict) -> str:
    lines = [
        "| config | dtype | rollouts | devices | rollouts/s (wall) | vs plain (wall) | CPU s per 10^4 "
        "| vs plain (CPU) | compile s | peak RSS MB |",
        "| --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for r in results:
        base = baseline.get(r["dtype"])
        rate = r["n"] / r["wall_s"]
        cpu = r["cpu_s"] / r["n"] * 1e4
        if base is not None:
            wall_ratio = f"{rate / (base['n'] / base['wall_s']):.1f}x"
            cpu_ratio = f"{(base['cpu_s'] / base['n'] * 1e4) / cpu:.1f}x"
        else:
            wall_ratio = cpu_ratio = "n/a"
        lines.append(
            f"| {r['config']} | {r['dtype']} | {r['n']:,} | {r['devices']} | {rate:,.0f} | {wall_ratio} | "
            f"{cpu:.2f} | {cpu_ratio} | {r['compile_s']:.1f} | {r['rss_mb']:.0f} |"
        )
    return "\n".join(lines)


def _write_entry(entry: str) -> None:
    path = ROOT / "BENCHMARKS.md"
    text = path.read_text()
    start = text.index(SECTION)
    marker = text.index(MARKER, start) + len(MARKER)
    # Newest entry first, right under the marker; other sections untouched.
    path.write_text(text[:marker] + "\n\n" + entry.rstrip() + "\n" + text[marker:])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10_000, 100_000])
    parser.add_argument("--dtypes", nargs="+", default=["float32", "float64"])
    parser.add_argument("--baseline-n", type=int, default=10_000, help="rollouts for the plain and fast-1dev runs")
    parser.add_argument("--repeats", type=int, default=2)
    parser.add_argument("--no-write", action="store_true", help="print only; leave BENCHMARKS.md alone")
    args = parser.parse_args()

    machine = _machine()
    print(machine, flush=True)
    results, baseline = [], {}
    for dtype in args.dtypes:
        baseline[dtype] = _measure("plain", dtype, args.baseline_n, args.repeats)
        results.append(baseline[dtype])
        if dtype == args.dtypes[0]:
            results.append(_measure("fast-1dev", dtype, args.baseline_n, args.repeats))
        for n in args.sizes:
            results.append(_measure("fast", dtype, n, args.repeats))
    command = "python " + " ".join([os.path.relpath(sys.argv[0], ROOT)] + sys.argv[1:])
    entry = "\n".join(
        [
            f"### {datetime.date.today().isoformat()}: batched 0.1 s rollouts at 20 m/s (100 x 1 ms RK4, 1 sub-step)",
            "",
            f"Machine: {machine}. Command: `{command}`. Ratios are against the `plain` run of the same dtype "
            "in this run (plain: exact jnp math, vmap of a single-state scan, one device; fast: polynomial "
            "math, field-major batched kernel, batch sharded over all host devices in chunks of at most 8192 "
            "rollouts per device). CPU time sums all threads; on a shared machine, CPU time per rollout is the "
            "steadier figure.",
            "",
            _table(results, baseline),
        ]
    )
    print("\n" + entry)
    if not args.no_write:
        _write_entry(entry)
        print(f"\nwritten to {ROOT / 'BENCHMARKS.md'} ({SECTION})")


if __name__ == "__main__":
    main()
