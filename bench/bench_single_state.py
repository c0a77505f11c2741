"""One state at a time: what the 9-DoF step costs to compile and to run when it is not batched.

    .venv/bin/python bench/bench_single_state.py [--distance-m 400]

The closed-loop plant, ``nearlimits simulate`` and any user stepping one car call the model on one
state (14,). Each measurement runs in a fresh subprocess with JAX's persistent cache off, so every
first call pays its whole compile:

- ``step``: the first eager ``model.step`` of one float64 state (2 RK4 sub-steps), then the mean
  of 500 more calls;
- ``scan``: a jitted 100-step ``lax.scan`` of that step (compile, then one call);
- ``jacrev``: eager ``jax.jacrev`` of one step with respect to the controls;
- ``drive``: a ``drive`` of ``--distance-m`` on the default circuit (2DI, ``wait_for_planner``),
  the time spent in the closed-loop period program on the first drive (compiles included) and on
  a second one in the same process.

Prints one Markdown row per measurement. Run it on two commits back to back to compare them.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

_CHILD = r"""
import json, sys, time
import jax, jax.numpy as jnp
jax.config.update("jax_enable_x64", True)
from nearlimits.core import berline, model
what, distance = sys.argv[1], float(sys.argv[2])
car = berline()
s0 = model.initial_state(car, 15.0, 0.6, jnp.float64)
u = jnp.asarray([500.0, -200.0, 0.1])
out = {}
if what == "step":
    t = time.perf_counter(); model.step(car, s0, u, 0.8, 1e-3, 2).block_until_ready()
    out["first_s"] = time.perf_counter() - t
    t = time.perf_counter()
    for _ in range(500):
        r = model.step(car, s0, u, 0.8, 1e-3, 2)
    r.block_until_ready(); out["warm_ms"] = (time.perf_counter() - t) / 500 * 1e3
elif what == "scan":
    body = lambda x, _: (model.step(car, x, u, 0.8, 1e-3, 2), None)
    f = jax.jit(lambda s: jax.lax.scan(body, s, None, length=100)[0])
    t = time.perf_counter(); f(s0).block_until_ready(); out["first_s"] = time.perf_counter() - t
    t = time.perf_counter()
    for _ in range(20):
        r = f(s0)
    r.block_until_ready(); out["warm_ms"] = (time.perf_counter() - t) / 20 * 1e3
elif what == "jacrev":
    t = time.perf_counter(); jax.jacrev(lambda c: model.step(car, s0, c, 0.8, 1e-3, 1))(u).block_until_ready()
    out["first_s"] = time.perf_counter() - t
else:
    from nearlimits.core import drive_loop
    from nearlimits.core.closed_loop import drive
    from nearlimits.storage import load_track
    spent = [0.0]
    inner = drive_loop.run_period  # the loop's own name for it (core.tracking_period; core.tracking before)
    def timed(*a, **k):
        t = time.perf_counter(); r = jax.block_until_ready(inner(*a, **k))
        spent[0] += time.perf_counter() - t; return r
    drive_loop.run_period = timed
    track = load_track(None)
    for key in ("first_s", "warm_ms"):
        spent[0] = 0.0
        drive(track, "2di", distance_m=distance, wait_for_planner=True)
        out[key] = spent[0] * (1.0 if key == "first_s" else 1e3)
print(json.dumps(out))
"""


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--distance-m", type=float, default=400.0)
    args = ap.parse_args()
    env = dict(os.environ, NEARLIMITS_JAX_CACHE="0")
    print("| measurement | first call, s (compile included) | warm |")
    print("| --- | --- | --- |")
    for what in ("step", "scan", "jacrev", "drive"):
        done = subprocess.run([sys.executable, "-c", _CHILD, what, str(args.distance_m)], env=env,
                              capture_output=True, text=True, check=True)
        r = json.loads(done.stdout.strip().splitlines()[-1])
        warm = {"step": "{:.3f} ms a call", "scan": "{:.2f} ms a call", "drive": "{:.0f} ms of period program"}
        warm_text = warm[what].format(r["warm_ms"]) if "warm_ms" in r else "-"
        print(f"| {what} | {r['first_s']:.2f} | {warm_text} |", flush=True)


if __name__ == "__main__":
    main()
