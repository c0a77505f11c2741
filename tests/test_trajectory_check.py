"""Trajectory checks judge right: trajectories whose answer is known pass or fail where they should.

Cost on 2 shared cores: about 1-2 min (one closed-loop MPC drive of 300 m, a Spielberg lap and a
hairpin driven on the 9-DoF car, one small envelope sampling for the hull).
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
import typer
from typer.testing import CliRunner

from nearlimits.core import NearLimitsError, berline, paper_approximation
from nearlimits.core.closed_loop import drive
from nearlimits.core.raceline import centreline
from nearlimits.core.speed_profile import GripLimits
from nearlimits.core.tracking import braking_capability
from nearlimits.core.tracking_calibration import straight_line_drive
from nearlimits.core.trajectory_check import Trajectory, constraint_names, fast_check, resistance_mps2, usage_matrix
from nearlimits.core.trajectory_verdict import check_trajectory
from nearlimits.server.commands import check as check_command
from nearlimits.storage import load_track
from nearlimits.storage.timeseries import parse_trajectory_text

VEH = berline()
AP = paper_approximation()
CORNERING = ("ellipse",) + tuple(f"polytope[{i}]" for i in range(len(AP.b)))


@pytest.fixture(scope="module")
def spielberg():
    return load_track(None)


@pytest.fixture(scope="module")
def qss_line(spielberg):
    """Spielberg's centreline with the QSS profile of 0.85 of every limit (approximation, braking, the
    car's drive at speed)."""
    a0, k = straight_line_drive(VEH, 1.0)
    limits = GripLimits(AP.at_friction(0.85), 0.85 * braking_capability(VEH, 1.0), drive_curve=(0.85 * a0, 0.85 * k))
    return centreline(spielberg, limits)


def _hairpin(radius_m: float = 15.0, straight_m: float = 200.0):
    """Points (1 m apart) of a straight, a half circle of radius_m turning left, a straight back."""
    s = np.arange(0.0, straight_m, 1.0)
    th = np.arange(0.0, math.pi, 1.0 / radius_m)
    x = np.concatenate([s, straight_m + radius_m * np.sin(th), straight_m - s])
    y = np.concatenate([0.0 * s, radius_m * (1.0 - np.cos(th)), np.full(s.size, 2.0 * radius_m)])
    return x, y


def _braking_straight(decel_mps2: float):
    """A 300 m straight: 40 m/s for 50 m, braking at decel to 10 m/s, then 10 m/s."""
    s = np.arange(0.0, 300.0, 1.0)
    v = np.sqrt(np.clip(40.0**2 - 2.0 * decel_mps2 * (s - 50.0), 10.0**2, 40.0**2))
    return Trajectory.from_path(s, 0.0 * s, v_mps=v, closed=False)


def test_geometry_and_gauge_of_a_circle():
    """A 50 m circle at 20 m/s: curvature 1/50, length 2 pi R, lap 2 pi R / v; a_y = v^2 / R; the
    ellipse's usage is a_y / beta exactly, and usage scales linearly with the asked acceleration."""
    th = np.linspace(0.0, 2.0 * math.pi, 315, endpoint=False)
    tr = Trajectory.from_path(50.0 * np.cos(th), 50.0 * np.sin(th), v_mps=np.full(th.size, 20.0))
    assert tr.closed
    np.testing.assert_allclose(tr.kappa_1pm, 1.0 / 50.0, rtol=1e-4)
    assert tr.length_m == pytest.approx(2.0 * math.pi * 50.0, rel=1e-5)
    assert tr.duration_s == pytest.approx(2.0 * math.pi * 50.0 / 20.0, rel=1e-5)
    fc = fast_check(tr, VEH, AP)
    ay = 400.0 / 50.0
    np.testing.assert_allclose(fc.accel[:, 1], ay, rtol=1e-4)
    np.testing.assert_allclose(fc.usage_by_constraint[:, 0], ay / AP.beta_mps2, rtol=1e-4)
    assert not fc.segments
    # the gauge: on the boundary of each constraint the usage is 1, and it is homogeneous of degree 1
    v = 20.0
    brake = braking_capability(VEH, 1.0) + float(resistance_mps2(VEH, v))
    a0, k = straight_line_drive(VEH, 1.0)
    drive = a0 - k * v * v  # the car's full drive at 20 m/s (4.09 m/s^2, below the paper's a_X^max 4.12)
    on_edges = np.array([[AP.alpha_mps2, 0, 0], [AP.ax_max(v), 0, 0], [AP.ax_min(v), 0, 0], [-brake, 0, 0],
                         [drive, 0, 0]])
    m = usage_matrix(on_edges, v, AP, braking_capability(VEH, 1.0), VEH)
    names = constraint_names(AP)
    assert m[0, 0] == pytest.approx(1.0) and m[1, 2] == pytest.approx(1.0)
    assert m[2, 1] == pytest.approx(1.0) and m[3, names.index("braking")] == pytest.approx(1.0)
    assert m[4, names.index("drive")] == pytest.approx(1.0) and m[1, names.index("drive")] > 1.0
    a = np.array([[-3.0, 5.0, 1.2]])
    np.testing.assert_allclose(usage_matrix(1.7 * a, v, AP, 7.0, VEH), 1.7 * usage_matrix(a, v, AP, 7.0, VEH))


def test_qss_profile_at_085_of_the_limits_passes(qss_line, spielberg):
    """The QSS lap at 0.85 of every limit asks at most ~0.85-0.95 of anything (braking has the drag's
    help on top) and the 9-DoF car drives it within 1 m and 10 % of the planned speed, on the track."""
    tr = Trajectory.from_path(qss_line.x_m, qss_line.y_m, v_mps=qss_line.v_mps, closed=True)
    assert tr.duration_s == pytest.approx(qss_line.lap_time_s, rel=5e-3)
    rep = check_trajectory(tr, VEH, AP, 1.0, track=spielberg, simulate=True)
    assert rep.fast.usage.max() < 0.95, rep.worst_point
    d = rep.drive.summary
    assert d["completed"] and not d["left_track"], d
    assert d["max_lateral_error_m"] < 1.0 and d["max_speed_error"] < 0.10, d
    assert abs(d["time_lost_s"]) < 0.02 * tr.duration_s, d
    assert d["real_time_factor"] > 1.0, d
    assert rep.feasible, rep.reasons
    out = json.loads(json.dumps(rep.to_dict()))  # JSON-ready
    assert out["feasible"] is True and len(out["points"]["usage"]) == len(tr)


def test_qss_profile_times_115_fails_at_the_corners(qss_line):
    """Speeds x 1.15 ask 1.3225 x every acceleration, 1.12 x the limits where the QSS was at 0.85:
    every limited corner is named, at its arc length, by a cornering constraint."""
    tr = Trajectory.from_path(qss_line.x_m, qss_line.y_m, v_mps=1.15 * qss_line.v_mps, closed=True)
    rep = check_trajectory(tr, VEH, AP, 1.0, simulate=False)
    assert not rep.feasible and rep.fast.segments
    kap = np.abs(tr.kappa_1pm)
    n = len(tr)
    # apexes: the QSS profile's speed minima (where it sat on its lateral limit) in corners under 100 m radius
    v = qss_line.v_mps
    apexes = [i for i in range(n) if kap[i] > 0.01 and v[i] == v[np.arange(i - 15, i + 16) % n].min()]
    assert len(apexes) >= 5
    covered = np.zeros(n, dtype=bool)
    for g in rep.fast.segments:
        covered |= (
            (tr.s_m >= g["start_s_m"]) & (tr.s_m <= g["end_s_m"])
            if g["start_s_m"] <= g["end_s_m"]
            else (tr.s_m >= g["start_s_m"]) | (tr.s_m <= g["end_s_m"])
        )
    for i in apexes:
        assert covered[i], f"apex at s = {tr.s_m[i]:.0f} m not in a segment"
        assert rep.fast.usage[i] > 1.0
        assert rep.fast.names[rep.fast.worst[i]] in CORNERING, (tr.s_m[i], rep.fast.names[rep.fast.worst[i]])
    # the tightest corner of the lap is the worst lateral demand and is named there
    k = int(np.argmax(kap))
    assert covered[k] and rep.fast.names[rep.fast.worst[k]] in CORNERING


def test_hairpin_at_twice_its_limit_speed_fails_there():
    """Twice the ellipse's limit speed sqrt(beta R) through a 15 m hairpin asks four times beta there,
    and only there; driven, the car cannot follow around the hairpin (it brakes for it), while the
    first 100 m of straight are followed."""
    x, y = _hairpin()
    v = 2.0 * math.sqrt(AP.beta_mps2 * 15.0)
    tr = Trajectory.from_path(x, y, v_mps=np.full(x.size, v), closed=False)
    rep = check_trajectory(tr, VEH, AP, 1.0, simulate=True)
    assert not rep.feasible
    hairpin = (200.0, 200.0 + math.pi * 15.0)
    (seg,) = rep.fast.segments
    assert hairpin[0] - 10.0 <= seg["start_s_m"] and seg["end_s_m"] <= hairpin[1] + 10.0
    assert seg["start_s_m"] <= hairpin[0] + 5.0 and seg["end_s_m"] >= hairpin[1] - 5.0
    assert seg["constraint"] in CORNERING and seg["peak_usage"] > 3.5
    d = rep.drive
    assert any(g["start_s_m"] <= hairpin[1] and g["end_s_m"] >= hairpin[0] for g in d.segments)
    assert not d.not_followed[tr.s_m < 100.0].any()
    assert d.summary["time_lost_s"] > 1.0


def test_braking_beyond_the_car_fails_on_braking_not_cornering():
    """8 m/s^2 on a straight is beyond the berline's 7.3 m/s^2 (+ drag) though inside a_X^min: it
    fails on braking and on nothing else; 6.5 m/s^2 passes."""
    rep = check_trajectory(_braking_straight(8.0), VEH, AP, 1.0, simulate=False)
    assert not rep.feasible
    assert {g["constraint"] for g in rep.fast.segments} == {"braking"}
    assert rep.worst_point["constraint"] == "braking"
    others = [i for i, name in enumerate(rep.fast.names) if name != "braking"]
    assert rep.fast.usage_by_constraint[:, others].max() < 1.0  # ellipse, a_X bounds, polytope, drive inside
    (seg,) = rep.fast.segments
    assert 45.0 <= seg["start_s_m"] and seg["end_s_m"] <= 150.0
    assert check_trajectory(_braking_straight(6.5), VEH, AP, 1.0, simulate=False).feasible


def test_accelerating_beyond_the_cars_drive_at_speed_fails_on_drive_only():
    """3.6 m/s^2 from 55 to 70 m/s on a straight is inside the approximation (a_X^max held at its
    40 m/s value, 3.94 m/s^2) but beyond the berline's drive against its drag there (3.4 to 2.9):
    it fails on the car's drive and on nothing else; 2.5 m/s^2 passes."""
    def straight(accel):
        s = np.arange(0.0, 600.0, 1.0)
        v = np.sqrt(np.clip(55.0**2 + 2.0 * accel * s, 55.0**2, 70.0**2))
        return Trajectory.from_path(s, 0.0 * s, v_mps=v, closed=False)

    rep = check_trajectory(straight(3.6), VEH, AP, 1.0, simulate=False)
    assert not rep.feasible and rep.worst_point["constraint"] == "drive"
    assert {g["constraint"] for g in rep.fast.segments} == {"drive"}
    others = [i for i, name in enumerate(rep.fast.names) if name != "drive"]
    assert rep.fast.usage_by_constraint[:, others].max() < 1.0
    assert check_trajectory(straight(2.5), VEH, AP, 1.0, simulate=False).feasible


def test_lower_friction_fails_the_dry_profile(qss_line):
    """The dry QSS lap at 0.85 of mu = 1 asks 1.7 x the limits on a mu = 0.5 road (one friction rule)."""
    tr = Trajectory.from_path(qss_line.x_m, qss_line.y_m, v_mps=qss_line.v_mps, closed=True)
    dry, wet = fast_check(tr, VEH, AP, 1.0), fast_check(tr, VEH, AP, 0.5)
    lateral = np.abs(tr.kappa_1pm) > 0.01
    np.testing.assert_allclose(wet.usage_by_constraint[lateral, 0], 2.0 * dry.usage_by_constraint[lateral, 0])
    assert wet.usage.max() > 1.6 and sum(g["share"] for g in wet.segments) > 0.5


def test_sampled_hull_contains_a_moderate_turn_not_the_hairpin():
    """Against the hull of 5000 sampled accelerations (the complete set, v_y0 up to 0.2 v_x): a steady
    0.5 beta circle is well inside, the hairpin at twice its limit (a_y ~ 4 beta) far outside."""
    th = np.linspace(0.0, 2.0 * math.pi, 200, endpoint=False)
    v = math.sqrt(0.5 * AP.beta_mps2 * 30.0)
    calm = fast_check(
        Trajectory.from_path(30.0 * np.cos(th), 30.0 * np.sin(th), v_mps=np.full(th.size, v)), VEH, AP, hull=True
    )
    assert calm.hull_usage.max() < 0.7 and calm.hull_bins_mps == (12.5,)
    x, y = _hairpin()
    wild = fast_check(
        Trajectory.from_path(x, y, v_mps=np.full(x.size, 2.0 * math.sqrt(AP.beta_mps2 * 15.0))), VEH, AP, hull=True
    )
    assert wild.hull_usage.max() > 3.0


@pytest.fixture(scope="module")
def replay():
    """A 300 m closed-loop MPC drive's replay on Spielberg (the simulation waits for each plan)."""
    return drive(load_track(None), "2di", distance_m=300, wait_for_planner=True).replay


def test_our_closed_loop_replay_passes(replay, spielberg):
    """What the 9-DoF car did under the 2DI planner asks no more than the approximation, and the car
    can drive it again from the replay alone."""
    f = parse_trajectory_text(json.dumps(replay), "replay")
    assert f.kind == "replay"
    tr = f.trajectory()
    assert not tr.closed and tr.length_m == pytest.approx(300.0, abs=5.0)
    rep = check_trajectory(tr, VEH, AP, 1.0, track=spielberg, simulate=True)
    assert rep.fast.usage.max() <= 1.0, rep.worst_point
    assert rep.drive.summary["completed"] and not rep.drive.summary["left_track"]
    assert rep.feasible, rep.reasons


def test_cli_writes_report_and_summary(tmp_path):
    """``nearlimits check`` on a time series CSV: exit 0, JSON and Markdown written, braking named."""
    tr = _braking_straight(8.0)
    path = tmp_path / "brake.csv"
    path.write_text(
        "t_s,x_m,y_m\n"
        + "".join(f"{float(t)!r},{float(x)!r},{float(y)!r}\n" for t, x, y in zip(tr.t_s, tr.x_m, tr.y_m, strict=True))
    )
    app = typer.Typer()
    app.callback()(lambda: None)
    check_command.register(app)
    out = tmp_path / "report.json"
    res = CliRunner().invoke(app, ["check", str(path), "--out", str(out), "--no-simulate"])
    assert res.exit_code == 0, res.output
    data = json.loads(out.read_text())
    assert data["feasible"] is False and data["worst_point"]["constraint"] == "braking"
    assert data["source"]["format"] == "timeseries" and data["source"]["speeds"] == "from_time"
    assert "NOT FEASIBLE" in (tmp_path / "report.md").read_text()
    bad = tmp_path / "bad.csv"
    bad.write_text("t_s,x_m,y_m\n" + "".join(f"{t},{t},0\n" for t in (0, 1, 2, 3, 2.5, 5, 6, 7, 8, 9, 10)))
    res = CliRunner().invoke(app, ["check", str(bad), "--out", str(tmp_path / "bad.json"), "--no-simulate"])
    assert isinstance(res.exception, NearLimitsError) and "t_s" in str(res.exception) and "line 6" in str(res.exception)
