"""Track loader and Frenet geometry: geometric facts that fail when the maps are wrong."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from nearlimits.core import NearLimitsError, TrackError
from nearlimits.core.track import FOLD_LIMIT, Track, parse_tum_csv
from nearlimits.storage import data_path, load_obstacles, load_track

CIRCUITS = ("Budapest", "Monza", "Silverstone", "Spielberg", "Zandvoort", "Suzuka")


def circle_csv(radius=60.0, n=200, w_right=5.0, w_left=5.0, extra="") -> str:
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    rows = [f"{radius * math.cos(a):.6f},{radius * math.sin(a):.6f},{w_right},{w_left}" for a in t]
    return "# x_m,y_m,w_tr_right_m,w_tr_left_m\n" + "\n".join(rows) + extra + "\n"


@pytest.fixture(scope="module")
def circuits():
    return {name: load_track(data_path("tracks", f"{name}.csv")) for name in CIRCUITS}


def test_all_shipped_circuits_load_with_plausible_geometry(circuits):
    for name, tr in circuits.items():
        raw = np.loadtxt(data_path("tracks", f"{name}.csv"), delimiter=",", comments="#")
        d = np.diff(np.vstack([raw[:, :2], raw[:1, :2]]), axis=0)
        polyline_length = np.hypot(d[:, 0], d[:, 1]).sum()
        # the smoothed centreline is the same loop: its length matches the surveyed polygon's
        assert abs(tr.length_m - polyline_length) / polyline_length < 0.005, name
        # one turn, or none for the figure-eight (its bridge is in the notes)
        turns = 0.0 if name == "Suzuka" else 2 * np.pi
        assert abs(tr.theta_rad[-1] - tr.theta_rad[0]) == pytest.approx(turns, abs=0.1), name
        # inner widths never reach the fold of the Frenet map
        assert np.all(tr.kappa_1pm * tr.w_left_m <= FOLD_LIMIT + 1e-12)
        assert np.all(-tr.kappa_1pm * tr.w_right_m <= FOLD_LIMIT + 1e-12)
        assert tr.left_edge.shape == (len(tr.s_m), 2) and tr.right_edge.shape == (len(tr.s_m), 2)


def test_default_track_is_spielberg():
    assert load_track(None).name == "Spielberg"


def test_frenet_round_trip_within_a_millimetre(circuits):
    rng = np.random.default_rng(0)
    for tr in circuits.values():
        s = rng.uniform(0.0, tr.length_m, 2000)
        n = rng.uniform(-1.0, 1.0, 2000) * np.where(rng.random(2000) < 0.5, tr.width_left(s), tr.width_right(s))
        X, Y = tr.from_frenet(s, n)
        # at Suzuka's bridge a ground point lies on two parts of the track: the guess picks one
        guess = s + rng.uniform(-2.0, 2.0, 2000) if tr.notes and "bridge" in tr.notes[-1] else None
        s2, n2 = tr.to_frenet(X, Y, s_guess_m=guess)
        ds = (s2 - s + 0.5 * tr.length_m) % tr.length_m - 0.5 * tr.length_m
        assert np.max(np.abs(ds)) < 1e-3 and np.max(np.abs(n2 - n)) < 1e-3


def test_frenet_periodic_in_s_and_left_is_positive():
    tr = parse_tum_csv(circle_csv(radius=60.0), "circle")  # counter-clockwise: left = inside
    X, Y = tr.from_frenet(np.array([10.0, 10.0 + tr.length_m]), np.array([2.0, 2.0]))
    assert X[0] == pytest.approx(X[1], abs=1e-9) and Y[0] == pytest.approx(Y[1], abs=1e-9)
    Xc, Yc = tr.from_frenet(10.0, 0.0)
    # 2 m to the left is 2 m towards the centre
    assert math.hypot(X[0], Y[0]) == pytest.approx(math.hypot(Xc, Yc) - 2.0, abs=1e-6)


def test_circle_geometry_is_exact():
    R = 60.0
    tr = parse_tum_csv(circle_csv(radius=R), "circle", smoothing_m=0.0)
    assert tr.length_m == pytest.approx(2 * np.pi * R, rel=1e-5)
    assert np.allclose(tr.kappa_1pm, 1.0 / R, rtol=3e-4)
    # the default smoothing keeps a circle a circle: constant curvature, radius shrunk by ~sigma^2/2R
    smooth = parse_tum_csv(circle_csv(radius=R), "circle")
    assert np.std(smooth.kappa_1pm) < 1e-4 * np.mean(smooth.kappa_1pm)
    assert 1.0 / np.mean(smooth.kappa_1pm) == pytest.approx(R - 2.0**2 / (2 * R), abs=0.01)
    s = np.linspace(0, tr.length_m, 50)
    assert np.allclose(tr.curvature(s), 1.0 / R, rtol=2e-3)
    # heading is the derivative direction of the centreline
    h = 1e-3
    X1, Y1 = tr.from_frenet(s + h, 0 * s)
    X0, Y0 = tr.from_frenet(s - h, 0 * s)
    fd = np.arctan2(Y1 - Y0, X1 - X0)
    assert np.allclose(np.angle(np.exp(1j * (fd - tr.heading(s)))), 0.0, atol=1e-6)


def test_frenet_pinch_is_the_inside_width_over_the_radius(circuits):
    """kappa w at the inside edge: on a left-turning circle of R = 60 m the left edge is inside, so
    12 m on the left is 0.2 and 12 m on the right (outside) leaves the left's 5 m: 0.083. Spielberg's
    Remus hairpin (centreline R = 7.6 m, inside edge 5.2 m away) is the real-world case the
    planners struggle with (docs/near-limit-laps.md)."""
    wide_inside = parse_tum_csv(circle_csv(radius=60.0, w_left=12.0, w_right=5.0), "circle", smoothing_m=0.0)
    wide_outside = parse_tum_csv(circle_csv(radius=60.0, w_left=5.0, w_right=12.0), "circle", smoothing_m=0.0)
    assert wide_inside.frenet_pinch()[0] == pytest.approx(12.0 / 60.0, rel=3e-3)
    assert wide_outside.frenet_pinch()[0] == pytest.approx(5.0 / 60.0, rel=3e-3)
    pinch, s_m = circuits["Spielberg"].frenet_pinch()
    assert 0.6 < pinch < 0.75 and 1380.0 < s_m < 1420.0


def test_heading_derivative_is_curvature_on_a_real_circuit(circuits):
    tr = circuits["Spielberg"]
    s = np.linspace(5.0, tr.length_m - 5.0, 500)
    h = 0.01
    dtheta = np.angle(np.exp(1j * (tr.heading(s + h) - tr.heading(s - h)))) / (2 * h)
    assert np.allclose(dtheta, tr.curvature(s), atol=1e-4)


def test_fold_on_the_inside_is_clipped_and_reported():
    R = 20.0
    tr = parse_tum_csv(circle_csv(radius=R, w_left=19.0, w_right=3.0), "tight")
    assert np.all(tr.w_left_m <= FOLD_LIMIT * R * (1 + 1e-3))
    assert np.all(tr.w_right_m == pytest.approx(3.0, abs=1e-3))
    assert any("left width clipped" in note for note in tr.notes)


@pytest.mark.parametrize(
    "text, message",
    [
        (circle_csv(n=8), "too few points"),
        (circle_csv().replace("5.0,5.0\n", "nan,5.0\n", 1), "NaN or infinite"),
        (circle_csv().replace("5.0,5.0\n", "5.0,inf\n", 1), "NaN or infinite"),
        (circle_csv().replace("5.0,5.0\n", "-1.0,5.0\n", 1), "must be positive"),
        (circle_csv().replace("5.0,5.0\n", "0,5.0\n", 1), "must be positive"),
        (circle_csv().replace("5.0,5.0\n", "5.0,5.0,1.0\n", 1), "wrong column count"),
        (circle_csv().replace("5.0,5.0\n", "5.0\n", 1), "wrong column count"),
        (circle_csv().replace("5.0,5.0\n", "5.0,abc\n", 1), "not a number"),
        (circle_csv(radius=3.0, w_left=1.0, w_right=1.0), "curvature too sharp"),
        (circle_csv(radius=10.0, w_left=25.0, w_right=1.0), "curvature too sharp"),
        ("", "too few points"),
    ],
)
def test_bad_files_are_rejected_with_the_reason(text, message):
    with pytest.raises(TrackError, match=message):
        parse_tum_csv(text, "bad")


def figure_eight(width_m=4.0):
    t = np.linspace(0, 2 * np.pi, 300, endpoint=False)
    x, y = 200 * np.sin(t), 100 * np.sin(2 * t)
    return Track.from_arrays(x, y, np.full_like(x, width_m), np.full_like(x, width_m), name="eight")


def test_figure_eight_with_a_bridge_is_accepted_and_its_frenet_map_works():
    tr = figure_eight()
    # the crossing is at the origin, passed at the start and at half the lap
    assert len(tr.notes) == 1 and "bridge" in tr.notes[0]
    # it turns 0 times, yet s, n and the lap are the arc length's: a closed loop of the right length
    assert abs(tr.theta_rad[-1] - tr.theta_rad[0]) < 0.1
    t = np.linspace(0, 2 * np.pi, 20001)
    exact = np.sum(np.hypot(np.diff(200 * np.sin(t)), np.diff(100 * np.sin(2 * t))))
    assert tr.length_m == pytest.approx(exact, rel=2e-3)
    rng = np.random.default_rng(1)
    s = rng.uniform(0.0, tr.length_m, 500)
    n = rng.uniform(-3.0, 3.0, 500)
    X, Y = tr.from_frenet(s, n)
    # with the car's previous s as the guess the map is one-to-one, bridge included
    s2, n2 = tr.to_frenet(X, Y, s_guess_m=s + rng.uniform(-2.0, 2.0, 500))
    ds = (s2 - s + 0.5 * tr.length_m) % tr.length_m - 0.5 * tr.length_m
    assert np.max(np.abs(ds)) < 1e-3 and np.max(np.abs(n2 - n)) < 1e-3
    # away from the bridge no guess is needed
    half = 0.5 * tr.length_m
    far = np.minimum(s % half, half - s % half) > 30.0  # over 30 m of arc from s = 0 and s = L / 2
    s3, n3 = tr.to_frenet(X[far], Y[far])
    assert np.max(np.abs(n3 - n[far])) < 1e-3


def test_a_file_folding_over_itself_nearby_is_rejected():
    # a limacon: its small inner loop crosses the centreline 20 m of arc after itself
    t = np.linspace(0, 2 * np.pi, 600, endpoint=False)
    r = 60 + 70 * np.cos(t)
    x, y = r * np.cos(t), r * np.sin(t)
    with pytest.raises(TrackError, match="only 20.0 m apart along the track .* folds over itself"):
        Track.from_arrays(x, y, np.full_like(x, 2.0), np.full_like(x, 2.0), name="limacon")


def test_suzuka_a_real_figure_eight_loads_with_its_bridge():
    tr = load_track(data_path("tracks", "Suzuka.csv"))
    assert tr.length_m == pytest.approx(5807.0, rel=0.01)  # published lap length 5.807 km
    (note,) = tr.notes
    assert "bridge" in note
    s_a, s_b = (float(v.split(" m")[0]) for v in note.split("s = ")[1:])
    # the two parts at the bridge are at the same ground point, and cross at a large angle
    xa, ya = tr.position(s_a)
    xb, yb = tr.position(s_b)
    assert math.hypot(xa - xb, ya - yb) < 3.0
    angle = abs(np.angle(np.exp(1j * (tr.heading(s_a) - tr.heading(s_b)))))
    assert 0.5 < angle < math.pi - 0.5


def test_edges_crossing_across_a_narrow_waist_are_rejected():
    # a dog-bone: at the waist (x = 0) the two sides of the circuit are 20 m apart; 12 m widths
    # make the inner edges of the two sides cross each other although the centreline is simple
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    x, y = 250.0 * np.cos(t), np.sin(t) * (10.0 + 50.0 * np.cos(t) ** 4)
    Track.from_arrays(x, y, np.full_like(x, 8.0), np.full_like(x, 8.0), name="dogbone")
    with pytest.raises(TrackError, match="self-intersecting edges: the left edge"):
        Track.from_arrays(x, y, np.full_like(x, 12.0), np.full_like(x, 12.0), name="dogbone")


def test_load_track_errors_are_user_errors(tmp_path):
    with pytest.raises(NearLimitsError, match="does not exist"):
        load_track(tmp_path / "missing.csv")
    bad = tmp_path / "bad.csv"
    bad.write_text(circle_csv(n=5))
    with pytest.raises(TrackError, match="too few points"):
        load_track(bad)


def test_load_obstacles(tmp_path):
    f = tmp_path / "obs.json"
    f.write_text(json.dumps([{"s_m": 100.0, "n_m": 0.5, "radius_m": 1.0}]))
    (ob,) = load_obstacles(f)
    assert (ob.s_m, ob.n_m, ob.radius_m) == (100.0, 0.5, 1.0)
    f.write_text(json.dumps([{"s_m": 100.0, "n_m": 0.5, "radius_m": -1.0}]))
    with pytest.raises(NearLimitsError, match="radius_m"):
        load_obstacles(f)
