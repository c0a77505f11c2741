"""`nearlimits simulate`: the JSON it writes and the one-line errors for bad arguments."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

from nearlimits.core.vehicle import GRAVITY_MPS2
from nearlimits.storage import data_path

CLI = [sys.executable, "-c", "from nearlimits.server.cli import main; main()"]


def simulate(*args):
    return subprocess.run(CLI + ["simulate", *args], capture_output=True, text=True, timeout=300)


# One manoeuvre, three processes (a few seconds each: JAX start and compile): the first and second
# on one cache folder, the third with the cache off. The second also reports which of scipy and
# CasADi it loaded: simulate needs neither (docs/architecture.md, lazy imports).
MANOEUVRE = ["--vx", "20", "--tf", "-1500", "--tr", "-1500", "--steer", "5", "--duration", "0.5"]
CLI_REPORTING_MODULES = [
    sys.executable,
    "-c",
    "import atexit, sys; atexit.register(lambda: print('loaded:', *sorted({m.split('.')[0] for m in sys.modules}"
    " & {'scipy', 'casadi'}))); from nearlimits.server.cli import main; main()",
]


@pytest.fixture(scope="module")
def three_runs(tmp_path_factory):
    """Per run ("first", "second", "uncached"): its JSON file, stdout and the program files (name ->
    mtime) in the cache folder after it."""
    tmp = tmp_path_factory.mktemp("simulate")
    cache = tmp / "cache"
    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    runs = {}
    for run, setting in (("first", str(cache)), ("second", str(cache)), ("uncached", "off")):
        out = tmp / f"{run}.json"
        proc = subprocess.run(
            (CLI_REPORTING_MODULES if run == "second" else CLI) + ["simulate", *MANOEUVRE, "--out", str(out)],
            env={**env, "NEARLIMITS_JAX_CACHE": setting},
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert proc.returncode == 0, proc.stderr
        programs = cache / "nearlimits-programs"
        files = {p.name: p.stat().st_mtime_ns for p in programs.iterdir()} if programs.is_dir() else {}
        runs[run] = (out, proc.stdout, files)
    return runs


def test_simulate_writes_the_trajectory(three_runs):
    out, _, _ = three_runs["first"]
    data = json.loads(out.read_text())
    for key in ("t", "X", "Y", "psi", "vx", "vy", "yaw_rate", "roll", "pitch"):
        assert len(data[key]) == 501
    assert set(data["omega"]) == {"FL", "FR", "RL", "RR"}
    assert data["t"][-1] == pytest.approx(0.5)
    # Braking: the speed falls by roughly 7-10 m/s^2 x 0.5 s; steering left turns the car left.
    assert 14.5 < data["vx"][-1] < 16.8
    assert data["psi"][-1] > 0.0


@pytest.mark.parametrize(
    "args,message",
    [
        (["--vx", "0", "--tf", "0", "--duration", "1"], "vx: must be in [0.5, 100] m/s"),
        (["--vx", "10", "--tf", "2000", "--duration", "1"], "tf: must be in [-1500, 1250] N m"),
        (["--vx", "10", "--tf", "0", "--steer", "45", "--duration", "1"], "steer: must be in [-30, 30] deg"),
        (["--vx", "10", "--tf", "0", "--mu", "3", "--duration", "1"], "mu: must be in [0.05, 1.5]"),
        (["--vx", "10", "--tf", "0", "--duration", "1", "--vehicle", "missing.json"], "does not exist"),
        (["--vx", "10", "--tf", "0", "--duration", "1", "--tire", "missing.tir"], "does not exist"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(tmp_path, args, message):
    proc = simulate(*args, "--out", str(tmp_path / "x.json"))
    assert proc.returncode == 2
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and message in lines[0], proc.stderr
    assert not (tmp_path / "x.json").exists()


def _steady_lateral_accel(path) -> float:
    """Mean a_Y = v_x r + dv_y/dt over the last 0.5 s of a run, m/s^2."""
    d = json.loads(path.read_text())
    t, vx, vy, r = (np.asarray(d[k]) for k in ("t", "vx", "vy", "yaw_rate"))
    ay = vx * r + np.gradient(vy, t)
    return float(ay[t >= t[-1] - 0.5].mean())


def test_tire_option_raises_the_saturated_cornering_limit(tmp_path):
    """8 deg of steering at 20 m/s asks for far more than the grip (v^2 delta / L = 19 m/s^2), so the
    car corners at its tires' limit: the berline on CommonRoad's tire (mu_y 1.0489 at every load)
    holds more lateral acceleration than on the book tire (mu_y 0.96 at its front load), and
    neither exceeds its tire's peak mu_y g."""
    ay = {}
    for label, extra in (("book", []), ("adams", ["--tire", str(data_path("tires", "commonroad-adams.tir"))])):
        out = tmp_path / f"{label}.json"
        proc = simulate("--vx", "20", "--tf", "0", "--steer", "8", "--duration", "2", "--out", str(out), *extra)
        assert proc.returncode == 0, proc.stderr
        ay[label] = _steady_lateral_accel(out)
        assert json.loads(out.read_text())["inputs"]["vehicle"] == (
            "berline" if label == "book" else "berline + commonroad-adams"
        )
    assert ay["adams"] > 1.08 * ay["book"]
    assert ay["book"] < 0.99 * GRAVITY_MPS2 and ay["adams"] < 1.0489 * GRAVITY_MPS2


def test_second_process_runs_the_program_from_disk_with_the_same_result(three_runs):
    """The first process writes the compiled rollout into the cache folder; the second runs it from
    there (writing nothing, loading neither scipy nor CasADi) and writes the same file byte for byte
    as a process with no cache at all (the traced path)."""
    (first, _, programs), (second, stdout, after), (uncached, _, _) = (
        three_runs[k] for k in ("first", "second", "uncached")
    )
    assert len(programs) == 1, "the first process wrote no program"
    assert after == programs, "the second process compiled and wrote the program again"
    assert stdout.splitlines()[-1] == "loaded:", "simulate imported scipy or CasADi"
    assert second.read_bytes() == first.read_bytes() and uncached.read_bytes() == first.read_bytes()
    assert 14.5 < json.loads(first.read_text())["vx"][-1] < 16.8  # braking, as in test_simulate_writes_the_trajectory
