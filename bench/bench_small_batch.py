"""A small sampler batch: what RK4's stages as a loop (``_integration.STAGE_LOOP_MAX_STATES``) save
in compile time and cost in run time, against the same batch with its stages unrolled.

    .venv/bin/python bench/bench_small_batch.py [--repeats 2]

Each measurement runs in a fresh subprocess with JAX's persistent cache off, so the first call
pays its whole compile. A condition is (samples, v_x0 in m/s, dtype); samples <= 256 use the
sampler's smallest batch, whose kernel sees 256 / (host devices) states. ``unrolled`` forces the
unrolled stages for that run only. For each run: the first ``sample_envelope`` call (compile
included), the fastest of three more calls (other seeds), and the accelerations' sum, which must
be the same in both forms. Prints one Markdown row per run, the forms alternating.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys

_CHILD = r"""
import json, sys, time
import numpy as np
from nearlimits.core import _integration, berline, sample_envelope
form, n, vx, dtype = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), sys.argv[4]
if form == "unrolled":
    rk4 = _integration._rk4_t
    _integration._rk4_t = lambda car, s, u, mu, dt, stage_loop=None: rk4(
        car, s, u, mu, dt, False if stage_loop is None else stage_loop)
t = time.perf_counter()
first = sample_envelope(berline(), vx_mps=vx, n_samples=n, seed=1, dtype=dtype)
first_s = time.perf_counter() - t
warm = []
for seed in (2, 3, 4):
    t = time.perf_counter()
    sample_envelope(berline(), vx_mps=vx, n_samples=n, seed=seed, dtype=dtype)
    warm.append(time.perf_counter() - t)
print(json.dumps({"first_s": first_s, "warm_s": min(warm), "sum": float(np.asarray(first.accel).sum())}))
"""

CONDITIONS = ((200, 20.0, "float32"), (200, 5.0, "float32"), (250, 20.0, "float64"))


def measure(form: str, n: int, vx: float, dtype: str) -> dict:
    env = {**os.environ, "NEARLIMITS_JAX_CACHE": "off"}
    out = subprocess.run([sys.executable, "-c", _CHILD, form, str(n), str(vx), dtype],
                         capture_output=True, text=True, env=env, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2, help="runs of each form per condition")
    args = parser.parse_args()
    print("| samples, v_x0, dtype | form | first call, s | warm call, s | sum of accelerations |")
    print("| --- | --- | --- | --- | --- |")
    for n, vx, dtype in CONDITIONS:
        for _ in range(args.repeats):
            for form in ("unrolled", "loop"):
                r = measure(form, n, vx, dtype)
                condition = f"{n}, {vx:g} m/s, {dtype}"
                cells = (condition, form, f"{r['first_s']:.2f}", f"{r['warm_s']:.3f}", f"{r['sum']:.12g}")
                print("| " + " | ".join(cells) + " |", flush=True)


if __name__ == "__main__":
    main()
