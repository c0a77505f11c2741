"""TUM race trajectory CSV and racetrack-database race lines: formats, conventions, errors."""

from __future__ import annotations

import math

import numpy as np
import pytest

from nearlimits.core import NearLimitsError
from nearlimits.core.track import parse_tum_csv
from nearlimits.storage.files import data_path
from nearlimits.storage.trajectory import (
    TUM_HEADER,
    RaceTrajectory,
    format_race_trajectory,
    parse_race_trajectory,
    parse_raceline_xy,
    read_race_trajectory,
    read_raceline_xy,
    write_race_trajectory,
)


def circle_trajectory(radius_m=50.0, k=100, clockwise=False) -> RaceTrajectory:
    t = np.arange(k) * (2 * np.pi / k)
    sign = -1.0 if clockwise else 1.0
    x, y = radius_m * np.cos(sign * t), radius_m * np.sin(sign * t)
    psi = np.angle(np.exp(1j * (sign * t + sign * 0.5 * np.pi)))  # ENU heading of the tangent
    return RaceTrajectory(s_m=t * radius_m, x_m=x, y_m=y, psi_rad=psi, kappa_1pm=np.full(k, sign / radius_m),
                          vx_mps=np.full(k, 20.0) + 0.01 * np.arange(k), ax_mps2=0.1 * np.sin(t),
                          length_m=2 * np.pi * radius_m)


def test_round_trip_is_exact_and_the_file_is_tum_shaped(tmp_path):
    traj = circle_trajectory()
    path = write_race_trajectory(tmp_path / "traj_race_cl.csv", traj)
    lines = path.read_text().splitlines()
    assert lines[0].startswith("#") and lines[1].startswith("#") and lines[2] == TUM_HEADER
    rows = [list(map(float, line.split(";"))) for line in lines[3:]]
    assert len(rows) == len(traj.s_m) + 1  # closed: the first point repeated at s = length
    assert rows[-1][0] == traj.length_m and rows[-1][1:3] == rows[0][1:3]
    back = read_race_trajectory(path)
    for f in ("s_m", "x_m", "y_m", "kappa_1pm", "vx_mps", "ax_mps2"):
        assert np.array_equal(getattr(back, f), getattr(traj, f)), f
    assert back.length_m == traj.length_m
    # psi goes through one conversion each way (0 = north in the file): equal to rounding
    assert np.max(np.abs(np.angle(np.exp(1j * (back.psi_rad - traj.psi_rad))))) < 1e-15 * 8


def test_written_heading_is_tum_north_zero():
    # at (R, 0) a counter-clockwise circle heads north (+y): TUM's psi there is 0, ENU's pi/2
    text = format_race_trajectory(circle_trajectory())
    first = [float(v) for v in text.splitlines()[3].split(";")]
    assert first[3] == pytest.approx(0.0, abs=1e-12)
    # heading west (-x) at the top of the circle: ENU pi, TUM +pi/2 (counter-clockwise from north)
    row = [float(v) for v in text.splitlines()[3 + 25].split(";")]
    assert row[3] == pytest.approx(0.5 * math.pi, abs=1e-12)


def test_heading_convention_inferred_from_the_path():
    traj = circle_trajectory(clockwise=True)
    tum = format_race_trajectory(traj)
    assert parse_race_trajectory(tum, heading="infer").heading_convention == "tum"
    # the same file written with atan2(dy, dx) headings (an ENU file under TUM's header)
    lines = tum.splitlines()
    enu_rows = []
    for line, psi in zip(lines[3:], np.append(traj.psi_rad, traj.psi_rad[0]), strict=True):
        cols = line.split("; ")
        cols[3] = repr(float(psi))
        enu_rows.append("; ".join(cols))
    back = parse_race_trajectory("\n".join(lines[:3] + enu_rows), heading="infer")
    assert back.heading_convention == "enu"
    assert np.allclose(np.angle(np.exp(1j * (back.psi_rad - traj.psi_rad))), 0.0, atol=1e-12)


@pytest.mark.parametrize(
    "edit, message",
    [
        (lambda rows: rows.__setitem__(5, rows[5].replace("; ", ";", 1).replace(";", "; abc;", 1)),
         "line 9: expected 7 columns"),
        (lambda rows: rows.__setitem__(4, "; ".join(["1.0", "2.0", "x", "0", "0", "20", "0"])),
         "line 8, column y_m: not a number"),
        (lambda rows: rows.__setitem__(4, "; ".join(["7.0", "2.0", "3.0", "0", "0", "nan", "0"])),
         "line 8, column vx_mps: must be finite"),
        (lambda rows: rows.__setitem__(6, "; ".join(["0.5"] + rows[6].split("; ")[1:])),
         "line 10, column s_m: must increase"),
        (lambda rows: rows.__setitem__(6, "; ".join(rows[6].split("; ")[:5] + ["-3", "0"])),
         "line 10, column vx_mps: must be positive"),
    ],
)
def test_bad_trajectory_files_name_the_line_and_column(edit, message):
    lines = format_race_trajectory(circle_trajectory()).splitlines()
    rows = lines[3:]
    edit(rows)
    with pytest.raises(NearLimitsError, match=message):
        parse_race_trajectory("\n".join(lines[:3] + rows), "bad.csv")


def test_missing_file_is_a_user_error(tmp_path):
    with pytest.raises(NearLimitsError, match="does not exist"):
        read_race_trajectory(tmp_path / "nope.csv")


def test_racetrack_database_race_line_lies_on_its_track():
    x, y = read_raceline_xy(data_path("tracks", "racelines", "Spielberg.csv"))
    assert len(x) > 500
    tr = parse_tum_csv(data_path("tracks", "Spielberg.csv").read_text(), "Spielberg")
    s, n = tr.to_frenet(x, y)
    # within the track's edges everywhere (a few cm of the two files' smoothing aside)
    assert np.all(n <= tr.width_left(s) + 0.05) and np.all(n >= -tr.width_right(s) - 0.05)
    # and it is a race line: it uses the width (not the centreline)
    assert np.max(np.abs(n)) > 3.0
    seg = np.hypot(np.diff(x, append=x[0]), np.diff(y, append=y[0]))
    assert abs(seg.sum() - tr.length_m) / tr.length_m < 0.02


def test_bad_race_line_file_names_the_line_and_column():
    with pytest.raises(NearLimitsError, match="line 3, column y_m: not a number"):
        parse_raceline_xy("# x_m,y_m\n0,0\n1,abc\n2,0\n3,1\n", "rl.csv")
    with pytest.raises(NearLimitsError, match="line 2: expected 2 columns"):
        parse_raceline_xy("# x_m,y_m\n0,0,1\n", "rl.csv")
    with pytest.raises(NearLimitsError, match="too few points"):
        parse_raceline_xy("# x_m,y_m\n0,0\n", "rl.csv")
