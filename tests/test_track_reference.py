"""core.track_reference: the smoothed Frenet reference keeps the ground and lowers the pinch."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from nearlimits.core import TrackError
from nearlimits.core.track import Track
from nearlimits.core.track_reference import smoothed_reference
from nearlimits.storage import data_path, load_track


def stadium(radius_m=12.0, straight_m=150.0, width_m=5.0) -> Track:
    """Two straights joined by half circles of ``radius_m``, ``width_m`` on each side: at the
    hairpins the inside edge is ``width_m`` from a centreline of radius ``radius_m``."""
    pts = []
    for k in range(int(straight_m)):
        pts.append((k - straight_m / 2, -radius_m))
    for a in np.linspace(-math.pi / 2, math.pi / 2, 60, endpoint=False):
        pts.append((straight_m / 2 + radius_m * math.cos(a), radius_m * math.sin(a)))
    for k in range(int(straight_m)):
        pts.append((straight_m / 2 - k, radius_m))
    for a in np.linspace(math.pi / 2, 3 * math.pi / 2, 60, endpoint=False):
        pts.append((-straight_m / 2 + radius_m * math.cos(a), radius_m * math.sin(a)))
    xy = np.asarray(pts)
    w = np.full(len(xy), width_m)
    return Track.from_arrays(xy[:, 0], xy[:, 1], w, w, "stadium")


def edge_error_m(original: Track, moved: Track) -> float:
    """Largest distance (m) of the moved track's edges from the original's, measured as the
    original Frenet offset of each moved edge sample against the original width there."""
    guess = moved.s_m * original.length_m / moved.length_m
    worst = 0.0
    sides = ((moved.left_edge, original.width_left, 1.0), (moved.right_edge, original.width_right, -1.0))
    for edge, width, sign in sides:
        s_o, n_o = original.to_frenet(edge[:, 0], edge[:, 1], s_guess_m=guess)
        worst = max(worst, float(np.abs(n_o - sign * width(s_o)).max()))
    return worst


def test_hairpins_are_unpinched_and_the_edges_stay_where_they_were():
    track = stadium()
    before, _ = track.frenet_pinch()
    assert before == pytest.approx(5.0 / 12.0, abs=0.02)
    moved = smoothed_reference(track, max_pinch=0.3)
    after, _ = moved.frenet_pinch()
    assert after <= 0.3 + 0.01 < before
    assert edge_error_m(track, moved) < 1e-3
    # the reference moved towards the inside of the hairpins and stays inside the track
    s_o, n_o = track.to_frenet(moved.x_m, moved.y_m)
    assert np.all(n_o < track.width_left(s_o) - 0.99) and np.all(n_o > -track.width_right(s_o) + 0.99)
    assert n_o.max() > 1.0  # left turns: the inside is the left
    # the total width is the same ground: left + right within a few cm of 10 m (normals tilt slightly)
    assert np.all(np.abs(moved.w_left_m + moved.w_right_m - 10.0) < 0.3)
    assert "Frenet reference smoothed" in moved.notes[-1]


def test_points_inside_the_track_stay_inside():
    track = stadium()
    moved = smoothed_reference(track)
    rng = np.random.default_rng(3)
    s = rng.uniform(0.0, track.length_m, 5000)
    n = rng.uniform(-6.0, 6.0, 5000)
    keep = np.abs(np.abs(n) - 5.0) > 0.01
    X, Y = track.from_frenet(s[keep], n[keep])
    inside_before = np.abs(n[keep]) < 5.0
    guess = s[keep] * moved.length_m / track.length_m
    s2, n2 = moved.to_frenet(X, Y, s_guess_m=guess)
    inside_after = (n2 < moved.width_left(s2)) & (n2 > -moved.width_right(s2))
    assert np.array_equal(inside_before, inside_after)


def test_a_hairpin_round_a_point_is_refused_naming_the_reason():
    """Inside edge 0.4 m from the centre of a 6 m hairpin: a reference with kappa w <= 0.3 would
    have to turn tighter than any circuit (TUM's Shanghai has such a corner at s = 4789 m)."""
    track = stadium(radius_m=6.0, width_m=5.6)
    with pytest.raises(TrackError, match=r"no Frenet reference with kappa w <= 0.3 .*track itself is valid"):
        smoothed_reference(track)


def test_a_wide_open_circuit_is_returned_unchanged():
    track = stadium(radius_m=60.0, width_m=5.0)
    assert track.frenet_pinch()[0] < 0.1
    assert smoothed_reference(track) is track


def test_shipped_circuits_reach_the_target_with_the_same_edges():
    for name in ("Spielberg", "Suzuka"):
        track = load_track(data_path("tracks", f"{name}.csv"))
        moved = smoothed_reference(track)
        assert moved.frenet_pinch()[0] <= 0.31, name
        assert edge_error_m(track, moved) < 1e-3, name
        assert abs(moved.length_m - track.length_m) < 0.01 * track.length_m, name


@pytest.mark.parametrize("kwargs, message", [
    ({"max_pinch": 0.0}, "max_pinch must be in (0, 0.9]"),
    ({"max_pinch": 1.2}, "max_pinch must be in (0, 0.9]"),
    ({"margin_m": -1.0}, "margin_m must be in [0, 10] m"),
])
def test_bad_arguments_name_the_range(kwargs, message):
    with pytest.raises(TrackError, match=re.escape(message)):
        smoothed_reference(stadium(), **kwargs)
