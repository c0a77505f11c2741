"""Shapes of sampled acceleration clouds: 3D convex hull, 2D boundaries (convex and concave).

Units follow the data (a_X, a_Y in m/s^2, a_psi in rad/s^2); nothing here knows about vehicles.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, Delaunay, QhullError

from ._errors import ParameterError


def _points(points, dim: int, field: str) -> np.ndarray:
    p = np.asarray(points, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != dim:
        raise ParameterError(field, f"must be an (n, {dim}) array, got shape {p.shape}")
    if p.shape[0] < dim + 1:
        raise ParameterError(field, f"needs at least {dim + 1} points, got {p.shape[0]}")
    if not np.all(np.isfinite(p)):
        raise ParameterError(field, "must be finite (no NaN or inf)")
    return p


def convex_hull_3d(accel) -> tuple[np.ndarray, np.ndarray]:
    """Convex hull of an (n, 3) cloud: (vertices (k, 3), faces (m, 3) int indices into vertices).

    Faces are triangles oriented with outward normals (counter-clockwise seen from outside).
    A degenerate (flat) cloud raises ParameterError.
    """
    p = _points(accel, 3, "accel")
    try:
        hull = ConvexHull(p)
    except QhullError as exc:
        raise ParameterError(
            "accel", f"the points span no volume (flat or repeated): {str(exc).splitlines()[0]}"
        ) from None
    index = np.full(p.shape[0], -1, dtype=np.int64)
    index[hull.vertices] = np.arange(hull.vertices.size)
    faces = index[hull.simplices]
    vertices = p[hull.vertices]
    # Qhull gives outward normals in hull.equations; orient each triangle to agree.
    tri = vertices[faces]
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    flip = np.einsum("ij,ij->i", normal, hull.equations[:, :3]) < 0.0
    faces[flip] = faces[flip][:, ::-1]
    return vertices, faces


def hull_contains(vertices, points, tol: float = 1e-9) -> np.ndarray:
    """Boolean mask: which (n, 3) points lie inside the convex hull of ``vertices`` (Delaunay)."""
    tri = Delaunay(np.asarray(vertices, dtype=np.float64))
    return tri.find_simplex(np.asarray(points, dtype=np.float64), tol=tol) >= 0


def _close(poly: np.ndarray) -> np.ndarray:
    return np.vstack([poly, poly[:1]])


def boundary_2d(points, kind: str = "convex", n_bins: int | None = None) -> np.ndarray:
    """Closed boundary polygon (k, 2) of a 2D cloud, counter-clockwise, first vertex repeated last.

    kind="convex": the convex hull.

    kind="concave": the outer radial boundary, which shows non-convex features such as the
    concavity at maximum braking. How it is computed: the points are normalised by the half-range
    of each axis (so both axes weigh alike even in mixed units), the centre is the middle of the
    bounding box, the plane around it is cut into ``n_bins`` equal angular sectors (default
    clip(sqrt(n) / 3, 24, 180): narrow sectors turn sparse stretches of boundary into spikes), and
    in each sector the sample farthest from the centre is a vertex; the vertices are joined in angle
    order. Empty sectors are skipped. It is exact for a cloud that is star-shaped about the centre
    (every boundary point visible from it), which holds for acceleration envelopes (they contain a
    neighbourhood of the coasting point); a pocket that is not visible from the centre is bridged
    over, as a convex hull would.
    """
    p = _points(points, 2, "points")
    if kind == "convex":
        try:
            hull = ConvexHull(p)
        except QhullError as exc:
            raise ParameterError("points", f"the points span no area: {str(exc).splitlines()[0]}") from None
        return _close(p[hull.vertices])  # Qhull orders 2D hull vertices counter-clockwise
    if kind != "concave":
        raise ParameterError("kind", f"must be 'convex' or 'concave', got {kind!r}")
    lo, hi = p.min(axis=0), p.max(axis=0)
    half = np.where(hi > lo, 0.5 * (hi - lo), 1.0)
    q = (p - 0.5 * (lo + hi)) / half
    if n_bins is None:
        n_bins = int(np.clip(np.sqrt(p.shape[0]) / 3.0, 24, 180))
    if not 3 <= n_bins <= 10_000:
        raise ParameterError("n_bins", f"must be in [3, 10000], got {n_bins}")
    angle = np.arctan2(q[:, 1], q[:, 0])
    radius = np.hypot(q[:, 0], q[:, 1])
    sector = np.minimum(((angle + np.pi) / (2.0 * np.pi) * n_bins).astype(np.int64), n_bins - 1)
    # Farthest point per sector: sort by (sector, radius) and keep each sector's last entry.
    order = np.lexsort((radius, sector))
    last = np.r_[sector[order][1:] != sector[order][:-1], True]
    chosen = order[last]
    chosen = chosen[np.argsort(angle[chosen], kind="stable")]
    if chosen.size < 3:
        raise ParameterError("points", "too few distinct directions for a boundary (need 3 sectors with points)")
    return _close(p[chosen])


def polygon_area(poly) -> float:
    """Signed area of a closed or open polygon (k, 2) (shoelace); positive counter-clockwise."""
    p = np.asarray(poly, dtype=np.float64)
    x, y = p[:, 0], p[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


PROJECTIONS = {"ax_ay": (0, 1), "ax_apsi": (0, 2), "ay_apsi": (1, 2)}
"""The three planes of the paper's figures: (a_X, a_Y), (a_X, a_psi), (a_Y, a_psi) column pairs."""


def projection_boundaries(accel, kind: str = "convex") -> dict[str, np.ndarray]:
    """Boundaries of the three 2D projections of an (n, 3) cloud, keyed as in :data:`PROJECTIONS`."""
    p = _points(accel, 3, "accel")
    return {name: boundary_2d(p[:, list(cols)], kind) for name, cols in PROJECTIONS.items()}


__all__ = ["convex_hull_3d", "hull_contains", "boundary_2d", "polygon_area", "projection_boundaries", "PROJECTIONS"]
