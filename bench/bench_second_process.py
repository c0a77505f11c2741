"""First and second ``nearlimits simulate`` process: wall and user CPU time, and their ratio.

    .venv/bin/python bench/bench_second_process.py [--repeats 3] [--folder /tmp/nl-bench-cache]

Each repeat empties the cache folder, runs the command once (the first process: traces, compiles,
writes JAX's persistent cache and the program file of core/program_cache.py), then once more on
the same folder (the second process). ``import nearlimits.core`` alone is timed too, as the floor
under any second process. ``--also-traced`` adds the same pair with the program files off (only
JAX's persistent cache: how it was before core/program_cache.py). Prints a Markdown table and the
first/second ratios of wall and of user CPU time (the latter less moved by other work on the
machine); the kinds of run alternate, so a change of machine load hits all of them.
"""

from __future__ import annotations

import argparse
import datetime
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

COMMAND = ["simulate", "--vx", "20", "--tf", "-1500", "--tr", "-1500", "--steer", "5", "--duration", "2"]
CLI = [sys.executable, "-c", "from nearlimits.server.cli import main; main()"]
# The same CLI with core/program_cache.py's folder off: simulate traces, lowers and reads JAX's cache.
CLI_TRACED = [
    sys.executable,
    "-c",
    "import nearlimits.core.program_cache as pc; pc.program_folder = lambda: None; "
    "from nearlimits.server.cli import main; main()",
]


def timed(argv: list[str], env: dict) -> tuple[float, float]:
    """(wall s, user CPU s) of one child process; raises if it fails."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime
    t0 = time.perf_counter()
    subprocess.run(argv, env=env, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    return wall, resource.getrusage(resource.RUSAGE_CHILDREN).ru_utime - before


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--folder", type=Path, default=None, help="cache folder (emptied); default: a temporary one")
    ap.add_argument("--also-traced", action="store_true", help="also time the program files off (before)")
    args = ap.parse_args()
    folder = args.folder or Path(tempfile.mkdtemp(prefix="nl-bench-cache-"))
    out = Path(tempfile.mkdtemp(prefix="nl-bench-out-")) / "run.json"
    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    env["NEARLIMITS_JAX_CACHE"] = str(folder)
    runs: dict[str, list[tuple[float, float]]] = {k: [] for k in ("first", "second", "import", "tfirst", "tsecond")}
    load = [os.getloadavg()[0]]
    kinds = [("first", "second", CLI)] + ([("tfirst", "tsecond", CLI_TRACED)] if args.also_traced else [])
    for _ in range(args.repeats):
        for first, second, cli in kinds:
            shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir(parents=True)
            runs[first].append(timed(cli + COMMAND + ["--out", str(out)], env))
            runs[second].append(timed(cli + COMMAND + ["--out", str(out)], env))
        runs["import"].append(timed([sys.executable, "-c", "import nearlimits.core"], env))
        load.append(os.getloadavg()[0])
    shutil.rmtree(folder, ignore_errors=True)

    def cell(key: str, i: int) -> str:
        return ", ".join(f"{r[i]:.2f} s" for r in runs[key])

    print(
        f"# bench_second_process {datetime.datetime.now():%Y-%m-%d %H:%M} on {platform.node()} "
        f"({os.cpu_count()} cores), load {min(load):.1f}-{max(load):.1f}"
    )
    print(f"command: nearlimits {' '.join(COMMAND)}")
    print("| run | wall | user CPU |")
    print("| --- | --- | --- |")
    print(f"| first process (empty cache) | {cell('first', 0)} | {cell('first', 1)} |")
    print(f"| second process (cache written by the first) | {cell('second', 0)} | {cell('second', 1)} |")
    if args.also_traced:
        print(f"| first process, program files off | {cell('tfirst', 0)} | {cell('tfirst', 1)} |")
        print(f"| second process, program files off (before) | {cell('tsecond', 0)} | {cell('tsecond', 1)} |")
    print(f"| `import nearlimits.core` alone | {cell('import', 0)} | {cell('import', 1)} |")
    for label, first, second in (("", "first", "second"), ("program files off: ", "tfirst", "tsecond")):
        if not runs[second]:
            continue
        for i, what in ((0, "wall"), (1, "user CPU")):
            ratios = [f[i] / s[i] for f, s in zip(runs[first], runs[second], strict=True)]
            a, b = (statistics.median(r[i] for r in runs[k]) for k in (first, second))
            print(
                f"{label}{what} ratio first/second: median {a / b:.2f}x (per pair: "
                + ", ".join(f"{r:.2f}x" for r in ratios)
                + ")"
            )


if __name__ == "__main__":
    main()
