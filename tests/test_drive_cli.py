"""``nearlimits drive`` and ``nearlimits compare`` from the command line.

Cost on 2 shared cores: about 40-70 s (each run is a fresh process: imports, JIT compile, NLP build).
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from nearlimits.storage import data_path

EXE = [sys.executable, "-m", "nearlimits.server.cli"]


def _run(*args, timeout=300):
    return subprocess.run([*EXE, *map(str, args)], capture_output=True, text=True, timeout=timeout)


@pytest.mark.parametrize(
    "args, needle",
    [
        (["drive", "--planner", "foo", "--out", "x.json"], "planner"),
        (["drive", "--planner", "2di", "--laps", "0", "--out", "x.json"], "laps"),
        (["drive", "--planner", "2di", "--track", "/nonexistent.csv", "--out", "x.json"], "does not exist"),
        (["drive", "--out", "x.json"], "planner"),
        (["compare", "--out", "d", "--segment-m", "5"], "segment"),
        (["drive", "--planner", "2di", "--mu", "3", "--out", "x.json"], "mu"),
        (["compare", "--out", "d", "--mu", "0", "--segment-m", "60"], "mu"),
        (["drive", "--planner", "2di", "--tire", "/nonexistent.tir", "--out", "x.json"], "nonexistent.tir"),
    ],
)
def test_bad_arguments_exit_2_with_one_line(tmp_path, args, needle):
    p = subprocess.run([*EXE, *args], capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert p.returncode == 2
    lines = [ln for ln in p.stderr.strip().splitlines() if ln.strip()]
    assert len(lines) == 1 and needle in lines[0]
    assert "Traceback" not in p.stderr


def test_malformed_obstacles_file_exits_2(tmp_path):
    bad = tmp_path / "obs.json"
    bad.write_text(json.dumps({"obstacles": [{"s_m": 10.0, "n_m": 0.0, "radius_m": -1.0}]}))
    p = _run("drive", "--planner", "2di", "--obstacles", bad, "--out", tmp_path / "m.json")
    assert p.returncode == 2
    assert "radius_m" in p.stderr and "Traceback" not in p.stderr


def test_shipped_obstacle_file_loads():
    from nearlimits.storage import load_obstacles

    obs = load_obstacles(data_path("obstacles", "spielberg-obstacles.json"))
    assert len(obs) >= 3 and all(o.radius_m > 0 for o in obs)


def test_drive_writes_metrics_and_replay(tmp_path):
    out = tmp_path / "m.json"
    p = _run("drive", "--planner", "2di", "--segment-m", 150, "--out", out, "--quiet")
    assert p.returncode == 0, p.stderr
    m = json.loads(out.read_text())
    for key in (
        "lap_time_s",
        "completed",
        "track_violations",
        "collisions",
        "solver_failures",
        "missed_deadlines",
        "rms_lateral_error_m",
        "max_lateral_error_m",
        "max_lateral_accel_mps2",
        "replay_path",
    ):
        assert key in m
    assert set(m["solve_time_ms"]) >= {"median", "p95", "max"}
    assert m["completed"] and m["distance_m"] == pytest.approx(150.0)
    assert m["solver_stats"]["solver"] == "fatrop" and m["solver_stats"]["solves"] == m["replans"]
    replay = json.loads(Path(m["replay_path"]).read_text())
    assert len(replay["t_s"]) == len(replay["X"]) > 0 and replay["plans"]


def test_compare_writes_table_and_figures(tmp_path):
    """One obstacle 60 m in, inside the 80 m segment: the obstacle runs meet it (the shipped file's
    four lie beyond 300 m, out of reach, and would only cost NLPs with four slots no other test
    builds; :func:`test_default_obstacles_are_the_shipped_file_on_the_track` checks that file)."""
    obstacles = tmp_path / "one.json"
    obstacles.write_text(json.dumps({"obstacles": [{"s_m": 60.0, "n_m": 0.0, "radius_m": 1.0}]}))
    p = _run("compare", "--segment-m", 80, "--obstacles", obstacles, "--out", tmp_path, "--quiet", timeout=600)
    assert p.returncode == 0, p.stderr
    table = json.loads((tmp_path / "table1.json").read_text())
    rows = {(r["planner"], r["obstacles"]) for r in table["rows"]}
    assert rows == {("2di", False), ("kinematic", False), ("2di", True), ("kinematic", True)}
    for r in table["rows"]:
        assert r["metrics"]["collisions"] == 0 and r["metrics"]["distance_m"] >= 80.0 - 1.0
    assert "| proposed" in (tmp_path / "table1.md").read_text()
    for png in ("fig8_speed.png", "fig9_compute_time.png"):
        data = (tmp_path / png).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and 5_000 < len(data) < 300_000


def test_default_obstacles_are_the_shipped_file_on_the_track():
    """``compare``'s default obstacles: Spielberg's shipped file (four discs, each inside the track
    edges, the first one on the start straight); a circuit without a file gets ``count`` discs on
    its centreline, spread over the lap from 300 m on."""
    from nearlimits.storage import default_obstacles, load_track

    spielberg = load_track(None)
    shipped = default_obstacles(spielberg)
    assert [o.s_m for o in shipped] == [300.0, 1200.0, 2150.0, 4000.0]
    for o in shipped:
        assert -spielberg.width_right(o.s_m) < o.n_m - o.radius_m and o.n_m + o.radius_m < spielberg.width_left(o.s_m)
    monza = load_track("Monza")
    spread = default_obstacles(monza, count=3)
    assert [o.n_m for o in spread] == [0.0, 0.0, 0.0] and spread[0].s_m == 300.0
    assert spread[-1].s_m < monza.length_m and np.all(np.diff([o.s_m for o in spread]) > 1000.0)


def test_drive_on_a_wet_road_brakes_for_turn_1_within_its_grip(tmp_path):
    """--mu 0.5 is the plant's road and the planner's: from 10 m/s down Spielberg's 400 m start
    straight into turn 1 (radius 13 m), the 2DI plans with half the grip, so the car stays on the
    track, and no tire gives more than mu_y F_z: lateral acceleration within 0.5 g (the book tire's
    peak mu_y is below 1 at the berline's loads). Measured: 0 violations, max a_y 3.95 m/s^2, max
    lateral error 0.002 m; with the plant's mu alone (the planner planning on mu 1) the car left the
    track by 3.66 m in turn 1. About 80 s here."""
    out = tmp_path / "wet.json"
    p = _run("drive", "--planner", "2di", "--mu", 0.5, "--segment-m", 520, "--out", out, "--quiet", timeout=600)
    assert p.returncode == 0, p.stderr
    m = json.loads(out.read_text())
    assert m["completed"] and m["track_violations"] == 0 and m["collisions"] == 0
    assert m["max_lateral_accel_mps2"] <= 0.5 * 9.81
    assert m["max_lateral_accel_mps2"] >= 0.3 * 9.81  # it did corner near the wet limit
