"""core.geometry: hulls and 2D boundaries. Synthetic clouds only (no sampling): < 2 s."""

import numpy as np
import pytest

from nearlimits.core import ParameterError
from nearlimits.core.geometry import boundary_2d, convex_hull_3d, hull_contains, polygon_area, projection_boundaries


def test_hull_contains_every_point_and_faces_point_outward():
    rng = np.random.default_rng(0)
    p = rng.normal(size=(3000, 3)) * [4.0, 3.0, 1.5]
    vertices, faces = convex_hull_3d(p)
    assert hull_contains(vertices, p).all()
    centre = p.mean(axis=0)
    tri = vertices[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    assert np.all(np.einsum("ij,ij->i", normal, tri.mean(axis=1) - centre) > 0)
    # Points well outside are outside.
    assert not hull_contains(vertices, p.max(axis=0, keepdims=True) * 1.5).any()


def test_flat_cloud_is_an_error_naming_the_field():
    p = np.zeros((10, 3))
    p[:, :2] = np.random.default_rng(1).random((10, 2))
    with pytest.raises(ParameterError, match="^accel"):
        convex_hull_3d(p)


def _notched_disc(n=20000, seed=0):
    """Unit disc with a wedge cut out around the -x axis (|angle - pi| < 0.3 for r > 0.5)."""
    rng = np.random.default_rng(seed)
    r = np.sqrt(rng.random(n))
    a = rng.uniform(-np.pi, np.pi, n)
    keep = ~((np.abs(np.abs(a) - np.pi) < 0.3) & (r > 0.5))
    return np.stack([r * np.cos(a), r * np.sin(a)], axis=1)[keep]


def test_concave_boundary_shows_a_notch_the_convex_one_hides():
    p = _notched_disc()
    convex = boundary_2d(p, "convex")
    concave = boundary_2d(p, "concave")
    assert np.allclose(convex[0], convex[-1]) and np.allclose(concave[0], concave[-1])
    assert polygon_area(convex) > 0 and polygon_area(concave) > 0  # counter-clockwise
    # The notch: along -x the concave boundary reaches only ~0.5, the convex one ~cos(0.3).
    left_concave = concave[np.abs(concave[:, 1]) < 0.05][:, 0].min()
    assert -0.6 < left_concave < -0.45
    assert polygon_area(concave) < polygon_area(convex) - 0.05
    # A disc without notch: both boundaries agree within a few percent of the area.
    rng = np.random.default_rng(2)
    r, a = np.sqrt(rng.random(20000)), rng.uniform(-np.pi, np.pi, 20000)
    disc = np.stack([r * np.cos(a), r * np.sin(a)], axis=1)
    assert polygon_area(boundary_2d(disc, "concave")) == pytest.approx(
        polygon_area(boundary_2d(disc, "convex")), rel=0.03
    )


def test_projection_boundaries_have_the_three_planes():
    rng = np.random.default_rng(3)
    b = projection_boundaries(rng.normal(size=(500, 3)), "concave")
    assert set(b) == {"ax_ay", "ax_apsi", "ay_apsi"} and all(v.shape[1] == 2 for v in b.values())
    with pytest.raises(ParameterError, match="^kind"):
        boundary_2d(rng.normal(size=(50, 2)), "alpha")
