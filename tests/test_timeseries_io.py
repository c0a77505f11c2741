"""Trajectory files: every format reads to the same physical trajectory; every bad file gets one
error naming the column and the line (or index)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from nearlimits.core import NearLimitsError
from nearlimits.storage import data_path
from nearlimits.storage.timeseries import parse_trajectory_text, read_trajectory_file
from nearlimits.storage.trajectory import RaceTrajectory, format_race_trajectory

R_M, V_MPS, N = 60.0, 20.0, 240
"""A circle of 60 m driven at 20 m/s, 240 points (1.57 m apart)."""


def _circle():
    th = np.linspace(0.0, 2.0 * math.pi, N, endpoint=False)
    t = th * R_M / V_MPS
    return t, R_M * np.cos(th), R_M * np.sin(th), th + 0.5 * math.pi


def _series_csv(rows, header="t_s,x_m,y_m,psi_rad,vx_mps") -> str:
    return header + "\n" + "".join(",".join(repr(float(v)) for v in r) + "\n" for r in rows)


def _assert_circle(traj, closed=True):
    assert traj.closed is closed
    np.testing.assert_allclose(traj.v_mps, V_MPS, rtol=2e-3)
    np.testing.assert_allclose(np.abs(traj.kappa_1pm), 1.0 / R_M, rtol=2e-3)


def test_tum_race_trajectory_reads_as_a_closed_loop_with_its_speeds():
    t, x, y, psi = _circle()
    s = t * V_MPS
    rt = RaceTrajectory(
        s_m=s,
        x_m=x,
        y_m=y,
        psi_rad=psi,
        kappa_1pm=np.full(N, 1.0 / R_M),
        vx_mps=np.full(N, V_MPS),
        ax_mps2=np.zeros(N),
        length_m=2.0 * math.pi * R_M,
    )
    f = parse_trajectory_text(format_race_trajectory(rt), "circle.csv")
    assert f.kind == "tum" and f.speeds == "given"
    traj = f.trajectory()
    _assert_circle(traj)
    assert traj.length_m == pytest.approx(2.0 * math.pi * R_M, rel=1e-4)
    assert traj.duration_s == pytest.approx(2.0 * math.pi * R_M / V_MPS, rel=1e-4)


def test_race_line_has_no_speeds_and_is_closed():
    f = read_trajectory_file(data_path("tracks", "racelines", "Spielberg.csv"))
    assert f.kind == "raceline" and f.speeds == "none" and f.closed is True
    assert f.x_m.size > 500


def test_time_series_csv_and_json_give_the_same_trajectory():
    """Speeds from the times alone (no vx_mps) match the true 20 m/s; CSV, semicolons, JSON columns
    and JSON rows read alike."""
    t, x, y, psi = _circle()
    rows = np.column_stack([t, x, y])
    a = parse_trajectory_text(_series_csv(rows, "t_s,x_m,y_m"), "a.csv")
    assert a.kind == "timeseries" and a.speeds == "from_time"
    b = parse_trajectory_text(_series_csv(rows, "t_s,x_m,y_m").replace(",", ";"), "b.csv")
    c = parse_trajectory_text(json.dumps({"t_s": t.tolist(), "x_m": x.tolist(), "y_m": y.tolist()}), "c.json")
    d = parse_trajectory_text(
        json.dumps([{"t_s": float(ti), "x_m": float(xi), "y_m": float(yi)} for ti, xi, yi in rows]), "d.json"
    )
    trajs = [f.trajectory(closed=True) for f in (a, b, c, d)]
    for tr in trajs:
        _assert_circle(tr)
        np.testing.assert_allclose(tr.v_mps, trajs[0].v_mps)
    with_speed = parse_trajectory_text(_series_csv(np.column_stack([t, x, y, psi, np.full(N, V_MPS)])), "e.csv")
    assert with_speed.speeds == "given"
    _assert_circle(with_speed.trajectory(closed=True))


def test_replay_log_speed_is_the_velocity_magnitude():
    """Our replay's body-frame vx, vy: the speed along the path is hypot(vx, vy), also inside {"replay": ...}."""
    t, x, y, psi = _circle()
    beta = 0.05
    replay = {
        "t_s": t.tolist(),
        "X": x.tolist(),
        "Y": y.tolist(),
        "psi": (psi - beta).tolist(),
        "vx": np.full(N, V_MPS * math.cos(beta)).tolist(),
        "vy": np.full(N, V_MPS * math.sin(beta)).tolist(),
    }
    for text in (json.dumps(replay), json.dumps({"metrics": {}, "replay": replay})):
        f = parse_trajectory_text(text, "replay.json")
        assert f.kind == "replay"
        _assert_circle(f.trajectory(closed=True))


@pytest.mark.parametrize(
    "mutate, column, where",
    [
        (lambda r: r.__setitem__((5, 0), r[3, 0]), "t_s", "line 7"),  # time goes back
        (lambda r: r.__setitem__((8, 1), float("nan")), "x_m", "line 10"),  # NaN
        (lambda r: r.__setitem__((12, 2), r[12, 2] + 80.0), "x_m", "line 14"),  # an 80 m jump
        (lambda r: r.__setitem__((20, 4), 150.0), "vx_mps", "line 22"),  # 540 km/h
        (lambda r: r.__setitem__((21, 4), -3.0), "vx_mps", "line 23"),  # reversing
    ],
)
def test_bad_rows_are_named(mutate, column, where):
    t, x, y, psi = _circle()
    rows = np.column_stack([t, x, y, psi, np.full(N, V_MPS)])
    mutate(rows)
    with pytest.raises(NearLimitsError) as err:
        parse_trajectory_text(_series_csv(rows), "bad.csv")
    msg = str(err.value)
    assert "bad.csv" in msg and column in msg and where in msg, msg


def test_bad_files_get_one_clear_error():
    t, x, y, _ = _circle()
    few = _series_csv(np.column_stack([t, x, y])[:6], "t_s,x_m,y_m")
    cases = {
        few: "at least 10 points",
        "time,x,y\n1,2,3\n": "header must name t_s, x_m, y_m",
        "t_s,x_m,y_m\n0,1,2\n1,oops,2\n": "line 3, column x_m: not a number",
        "t_s,x_m,y_m\n0,1,2\n1,2\n": "line 3: expected 3 columns",
        '{"t_s": [0, 1], "x_m": [0, "a"], "y_m": [0, 0]}': "column x_m, index 1",
        '{"foo": 1}': "neither a time series",
        "{not json": "not valid JSON",
    }
    for text, expected in cases.items():
        with pytest.raises(NearLimitsError) as err:
            parse_trajectory_text(text, "f")
        assert expected in str(err.value), (text[:30], str(err.value))
    with pytest.raises(NearLimitsError, match="does not exist"):
        read_trajectory_file("/nonexistent/trajectory.csv")
