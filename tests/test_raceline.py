"""Race lines and QSS speed profiles: geometric and physical facts with known answers."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from nearlimits.core import NearLimitsError, ParameterError
from nearlimits.core.approximation import ConvexApproximation, paper_approximation
from nearlimits.core.raceline import centreline, line_half_width, min_curvature_line
from nearlimits.core.raceline_mintime import min_time_line
from nearlimits.core.speed_profile import (
    DRIVE_BLEND_MPS2,
    GripLimits,
    ax_interval,
    grip_limits,
    qss_speed_profile,
)
from nearlimits.core.track import Track, parse_tum_csv
from nearlimits.core.tracking import braking_capability
from nearlimits.core.tracking_calibration import straight_line_drive
from nearlimits.core.vehicle import berline
from nearlimits.storage.files import data_path

SHIPPED = ("Budapest", "Monza", "Silverstone", "Spielberg", "Zandvoort", "Suzuka")


@pytest.fixture(scope="module")
def car():
    return berline()


@pytest.fixture(scope="module")
def limits(car):
    approx = ConvexApproximation.from_dict(json.loads(data_path("berline-approximation.json").read_text()))
    return grip_limits(approx, car)


def ring(radius_m=60.0, width_m=5.0, n=240):
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    x, y = radius_m * np.cos(t), radius_m * np.sin(t)
    return Track.from_arrays(x, y, np.full(n, width_m), np.full(n, width_m), name="ring", smoothing_m=0.0)


def steady_lateral_limit(approx: ConvexApproximation) -> float:
    """Largest |a_y| with a_x = 0 and a_psi = 0 inside the approximation, from its numbers."""
    rows = zip(approx.A, approx.b, strict=True)
    limits = [approx.beta_mps2] + [bi / abs(row[1]) for row, bi in rows if row[1] != 0.0]
    return min(limits)


def test_min_curvature_line_on_a_ring_hugs_the_outer_edge(car, limits):
    # the straightest line inside a ring is the largest circle: the outer edge, less the car's half
    # width and the margin (counter-clockwise ring: outside = right = negative n)
    tr = ring()
    line = min_curvature_line(tr, car, limits)
    half = line_half_width(car)
    assert half == pytest.approx(car.half_track_m + car.tire_half_width_m + 0.15)
    assert np.max(np.abs(line.n_m - (-(5.0 - half)))) < 0.01
    radius = np.hypot(line.x_m, line.y_m)
    assert np.max(np.abs(radius - (60.0 + 5.0 - half))) < 0.01
    assert np.allclose(line.kappa_1pm, 1.0 / (65.0 - half), rtol=1e-3)


def test_qss_on_a_circle_is_the_steady_lateral_limit(car, limits):
    tr = ring()
    line = min_curvature_line(tr, car, limits)
    a_lat = steady_lateral_limit(limits.approximation)  # 8.93 m/s^2: the polytope's 1.1 a_y <= 9.82
    assert 8.5 < a_lat < limits.approximation.beta_mps2
    radius = 1.0 / np.mean(line.kappa_1pm)
    v = math.sqrt(a_lat * radius)
    assert np.allclose(line.v_mps, v, rtol=2e-3)
    assert line.lap_time_s == pytest.approx(line.length_m / v, rel=2e-3)
    # and the ideal circle itself, as arrays: exact
    R, k = 50.0, 400
    s = np.arange(k) * (2 * np.pi * R / k)
    prof = qss_speed_profile(s, np.full(k, 1.0 / R), 2 * np.pi * R, limits)
    assert np.allclose(prof.v_mps, math.sqrt(a_lat * R), rtol=1e-9)
    assert np.allclose(prof.ax_mps2, 0.0, atol=1e-9)


def test_friction_scales_the_circle_speed_by_sqrt_mu(car):
    approx = paper_approximation()
    R, k = 50.0, 200
    s = np.arange(k) * (2 * np.pi * R / k)
    v = [qss_speed_profile(s, np.full(k, 1.0 / R), 2 * np.pi * R, grip_limits(approx, car, mu)).v_mps[0]
         for mu in (1.0, 0.6)]
    assert v[1] / v[0] == pytest.approx(math.sqrt(0.6), rel=1e-9)
    assert grip_limits(approx, car, 0.6).braking_mps2 == pytest.approx(braking_capability(car, 0.6))


def stadium(straight_m=400.0, radius_m=40.0, ramp_m=30.0, ds=1.0):
    """(s, kappa, length) of a stadium: straight, clothoid ramp, arc, ramp, twice."""
    arc = math.pi * radius_m - ramp_m  # the ramps turn (1/R) ramp / 2 each: the arc makes up the rest
    pieces = []
    for _ in range(2):
        pieces += [np.zeros(int(straight_m / ds)), np.linspace(0.0, 1.0 / radius_m, int(ramp_m / ds), endpoint=False),
                   np.full(int(arc / ds), 1.0 / radius_m), np.linspace(1.0 / radius_m, 0.0, int(ramp_m / ds),
                                                                       endpoint=False)]
    kappa = np.concatenate(pieces)
    return np.arange(len(kappa)) * ds, kappa, len(kappa) * ds


def test_braking_into_a_hairpin_takes_v2_over_2b(limits):
    s, kappa, length = stadium()
    prof = qss_speed_profile(s, kappa, length, limits)
    B = limits.braking_mps2
    v = prof.v_mps
    top = int(np.argmax(v[:400]))  # the end of the first straight's acceleration
    ramp = 400  # the ramp into the hairpin starts here
    assert 50 < top < ramp - 10
    # on the straight every braking step is v_i^2 - v_{i+1}^2 = 2 B ds exactly
    dv2 = v[top:ramp - 1] ** 2 - v[top + 1:ramp] ** 2
    assert np.allclose(dv2, 2.0 * B * 1.0, rtol=1e-9)
    # so the braking distance is v^2 / 2B (from the top speed to the ramp's entry speed), within a step
    assert s[ramp] - s[top] == pytest.approx((v[top] ** 2 - v[ramp] ** 2) / (2.0 * B), abs=1.0)


def test_a_long_straight_accelerates_at_the_cars_drive_not_the_extrapolated_polynomial(car):
    """On a 1 km straight the profile accelerates at min(a_X^max(v), a_0 - k v^2) (the car's full
    drive against its drag, ``straight_line_drive``); without ``drive_curve`` it follows the
    paper's polynomial, fitted over 5-40 m/s, and ends the straight faster than the car can."""
    approx = paper_approximation()
    with_car = grip_limits(approx, car)
    assert with_car.drive_curve == straight_line_drive(car)
    paper_only = grip_limits(approx, car, drive_curve=False)
    s, kappa, length = stadium(straight_m=1000.0)
    fast, slow = (qss_speed_profile(s, kappa, length, lim) for lim in (paper_only, with_car))
    # from the corner's exit to the last sample before braking begins
    straight = slice(int(np.argmin(slow.v_mps[:1000])), int(np.argmax(slow.v_mps[:1000])) - 1)
    a0, k = with_car.drive_curve
    v = slow.v_mps[straight]
    car_drive = np.minimum(approx.ax_max(v), a0 - k * v**2)
    assert np.all(slow.ax_mps2[straight] <= car_drive)
    np.testing.assert_allclose(slow.ax_mps2[straight], car_drive, atol=DRIVE_BLEND_MPS2)  # the blend's width
    top_paper, top_car = fast.v_mps[:1000].max(), slow.v_mps[:1000].max()
    assert top_car < top_paper - 1.5  # m/s (2.3 here): the drag the polynomial does not know
    assert slow.lap_time_s > fast.lap_time_s


def test_profile_is_feasible_everywhere_and_closes_exactly(limits):
    # an asymmetric lap (two different corners): the closing segment must obey the same limits
    s, kappa, length = stadium()
    kappa = kappa * np.where(np.arange(len(kappa)) < len(kappa) // 2, 1.0, 1.6)
    prof = qss_speed_profile(s, kappa, length, limits)
    ds = np.diff(np.append(s, length))
    dkap = (np.roll(kappa, -1) - kappa) / ds
    lo, hi = ax_interval(limits, prof.v_mps, kappa, dkap)
    assert np.all(prof.ax_mps2 >= lo - 1e-9) and np.all(prof.ax_mps2 <= hi + 1e-9)
    v_next = np.roll(prof.v_mps, -1)
    assert np.allclose(v_next**2, prof.v_mps**2 + 2 * prof.ax_mps2 * ds, rtol=1e-12)
    assert np.all(prof.v_mps <= prof.v_lateral_mps + 1e-12)
    assert prof.lap_time_s == pytest.approx(np.sum(2 * ds / (prof.v_mps + v_next)), rel=1e-12)
    # a profile started anywhere on the lap is the same: rotate the lap by a third
    r = len(s) // 3
    again = qss_speed_profile(s, np.roll(kappa, -r), length, limits)
    assert np.allclose(again.v_mps, np.roll(prof.v_mps, -r), atol=1e-8)


@pytest.mark.parametrize("drive_lateral_mps2", [math.inf, 8.0])
def test_profile_is_the_fastest_feasible_one(car, drive_lateral_mps2):
    """Every sample's speed is held down by a limit it meets: its lateral limit, braking at lo(v)
    into the next sample, or driving at hi(v) from the previous one (forward-backward's optimum).
    A too-slow answer of the braking root-finder passes the feasibility checks, not this one. On
    Spielberg's centreline, with and without the drive lost while cornering."""
    approx = ConvexApproximation.from_dict(json.loads(data_path("berline-approximation.json").read_text()))
    lim = grip_limits(approx, car, drive_lateral_mps2=drive_lateral_mps2)
    tr = parse_tum_csv(data_path("tracks", "Spielberg.csv").read_text(), "Spielberg")
    base = centreline(tr, lim)
    s, kappa, v, ax = base.s_m, base.kappa_1pm, base.v_mps, base.ax_mps2
    ds = np.diff(np.append(s, base.length_m))
    lo, hi = ax_interval(lim, v, kappa, (np.roll(kappa, -1) - kappa) / ds)
    lateral = v >= qss_speed_profile(s, kappa, base.length_m, lim).v_lateral_mps - 1e-9
    braking = np.abs(ax - lo) < 1e-6
    driving = np.roll(np.abs(ax - hi) < 1e-6, 1)
    assert np.all(lateral | braking | driving), np.flatnonzero(~(lateral | braking | driving))[:10]
    assert 0.1 < np.mean(braking & ~lateral) < 0.9 and np.mean(driving & ~lateral) > 0.1


@pytest.mark.parametrize("name", SHIPPED)
def test_race_line_beats_the_centreline_on_every_shipped_circuit(name, car, limits):
    tr = parse_tum_csv(data_path("tracks", f"{name}.csv").read_text(), name)
    line = min_curvature_line(tr, car, limits)
    base = centreline(tr, limits)
    assert line.lap_time_s < 0.97 * base.lap_time_s
    half = line_half_width(car)
    # inside the track, the car's half width and the margin kept from both edges (mm of spline)
    assert np.all(line.n_m <= tr.w_left_m - half + 0.01) and np.all(line.n_m >= -tr.w_right_m + half - 0.01)
    assert np.sum(line.kappa_1pm**2 * np.diff(np.append(line.s_m, line.length_m))) < \
        np.sum(base.kappa_1pm**2 * np.diff(np.append(base.s_m, base.length_m)))
    assert np.max(np.abs(line.ay_mps2)) <= limits.approximation.beta_mps2 + 1e-9


def test_min_time_line_is_faster_than_the_min_curvature_line(car, limits):
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    x, y = 150 * np.cos(t), 80 * np.sin(t) * (1 + 0.3 * np.cos(2 * t))
    tr = Track.from_arrays(x, y, np.full_like(x, 5.0), np.full_like(x, 5.0), name="egg")
    mincurv = min_curvature_line(tr, car, limits)
    mintime = min_time_line(tr, car, limits, warm=mincurv)
    info = mintime.info
    # the OCP's discretisation rates the min-curvature QSS lap as the QSS itself does (within 0.2 %)
    assert info["warm_lap_time_s"] == pytest.approx(mincurv.lap_time_s, rel=2e-3)
    assert info["ocp_lap_time_s"] < mincurv.lap_time_s
    # and the new line is faster under the QSS profile too, not only in the OCP's own terms
    assert mintime.lap_time_s < mincurv.lap_time_s
    assert mintime.lap_time_s == pytest.approx(info["ocp_lap_time_s"], rel=5e-3)
    half = line_half_width(car)
    assert np.all(mintime.n_m <= tr.w_left_m - half + 0.01) and np.all(mintime.n_m >= -tr.w_right_m + half - 0.01)


def test_bad_inputs_are_named_errors(car, limits):
    narrow = ring(width_m=0.9)
    with pytest.raises(NearLimitsError, match="narrower than the car plus margins"):
        min_curvature_line(narrow, car, limits)
    with pytest.raises(ParameterError, match="s_m"):
        qss_speed_profile(np.array([0.0, 2.0, 1.0]), np.zeros(3), 3.0, limits)
    with pytest.raises(ParameterError, match="kappa_1pm"):
        qss_speed_profile(np.arange(4.0), np.array([0.0, np.nan, 0.0, 0.0]), 4.0, limits)
    with pytest.raises(ParameterError, match="mu"):
        grip_limits(limits.approximation, car, 3.0)
    with pytest.raises(ParameterError, match="braking_mps2"):
        GripLimits(limits.approximation, -1.0)


def _cli_app():
    import typer

    from nearlimits.server.commands import raceline as raceline_command

    app = typer.Typer()

    @app.callback()
    def _root() -> None:
        """test app"""

    raceline_command.register(app)
    return app


def egg_csv(path):
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    x, y = 150 * np.cos(t), 80 * np.sin(t) * (1 + 0.3 * np.cos(2 * t))
    rows = [f"{a:.6f},{b:.6f},5.0,5.0" for a, b in zip(x, y, strict=True)]
    path.write_text("# x_m,y_m,w_tr_right_m,w_tr_left_m\n" + "\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize("method", ["mincurv", "mintime"])
def test_raceline_command_writes_the_tum_csv_and_its_summary(tmp_path, method):
    from typer.testing import CliRunner

    from nearlimits.storage.trajectory import read_race_trajectory

    out = tmp_path / "traj_race_cl.csv"
    res = CliRunner().invoke(_cli_app(), ["raceline", "--track", str(egg_csv(tmp_path / "egg.csv")),
                                          "--method", method, "--mu", "0.8", "--out", str(out)])
    assert res.exit_code == 0, res.output
    summary = json.loads(out.with_suffix(".json").read_text())
    traj = read_race_trajectory(out)
    assert summary["method"] == method and summary["mu"] == 0.8
    assert summary["lap_time_s"] < summary["centreline_lap_time_s"]
    # the CSV holds the summary's profile, and its lap time is the profile's
    assert np.allclose(traj.vx_mps, summary["profile"]["v_mps"], rtol=1e-12)
    ds = np.diff(np.append(traj.s_m, traj.length_m))
    assert np.sum(2 * ds / (traj.vx_mps + np.roll(traj.vx_mps, -1))) == pytest.approx(summary["lap_time_s"], rel=1e-9)
    # mu 0.8 scales the approximation: no lateral acceleration above 0.8 x the paper's beta
    assert np.max(np.abs(summary["profile"]["ay_mps2"])) <= 0.8 * paper_approximation().beta_mps2 + 1e-9
    if method == "mintime":
        assert summary["info"]["ocp_lap_time_s"] < summary["info"]["mincurv_qss_lap_time_s"]
    # the summary says which car limits the profile obeyed: the berline's braking and drive at mu 0.8
    car = berline()
    limits = summary["info"]["limits"]
    assert limits["braking_mps2"] == pytest.approx(braking_capability(car, 0.8))
    assert limits["drive_curve"] == pytest.approx(list(straight_line_drive(car, 0.8)))
    assert limits["drive_lateral_mps2"] is None


def test_raceline_command_without_the_drive_curve_is_the_papers_approximation_alone(tmp_path):
    """``--no-drive-curve`` drops the car's drive at speed from the limits (the summary says so)
    and, on Monza's long straights, gives a faster QSS lap than the default."""
    from typer.testing import CliRunner

    laps = {}
    for flag in ("--drive-curve", "--no-drive-curve"):
        out = tmp_path / f"{flag.strip('-')}.csv"
        res = CliRunner().invoke(_cli_app(), ["raceline", "--track", "Monza", flag, "--out", str(out)])
        assert res.exit_code == 0, res.output
        summary = json.loads(out.with_suffix(".json").read_text())
        laps[flag] = summary["lap_time_s"]
        assert (summary["info"]["limits"]["drive_curve"] is None) == (flag == "--no-drive-curve")
    assert laps["--no-drive-curve"] < laps["--drive-curve"] - 0.5  # s: Monza's QSS, 134.14 against 135.09


def test_raceline_command_rejects_bad_arguments(tmp_path):
    from typer.testing import CliRunner

    res = CliRunner().invoke(_cli_app(), ["raceline", "--mu", "5", "--out", str(tmp_path / "t.csv")])
    assert isinstance(res.exception, ParameterError) and res.exception.field == "mu"
    res = CliRunner().invoke(_cli_app(), ["raceline", "--method", "fast", "--out", str(tmp_path / "t.csv")])
    assert isinstance(res.exception, ParameterError) and res.exception.field == "method"
    res = CliRunner().invoke(_cli_app(), ["raceline", "--out", str(tmp_path / "t.json")])
    assert isinstance(res.exception, ParameterError) and res.exception.field == "out"
    assert not list(tmp_path.iterdir())
