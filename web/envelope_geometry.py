"""Pure geometry of the envelope view (tested without a browser): the convex approximation as a
closed solid at one v_x, and the 2D projections (a_X, a_Y), (a_Y, a_psi), (a_X, a_psi) as one image,
each with the outline of the approximation's shadow (matplotlib's Agg, no display)."""

from __future__ import annotations

import io

import numpy as np
from scipy.optimize import linprog
from scipy.spatial import ConvexHull, HalfspaceIntersection

from . import _scene

APSI_BOX_RADPS2 = 40.0
"""|a_psi| bound added to the approximation's half-spaces so the drawn solid is closed even for an
approximation without a_psi rows, rad/s^2 (far outside the paper's polytope, |a_psi| < 10)."""


def approximation_halfspaces(approx, vx_mps: float, n_ellipse: int = 72) -> np.ndarray:
    """Half-spaces [n | c] with n . (a_X, a_Y, a_psi) + c <= 0 describing the approximation at v_x.

    The ellipse cylinder becomes the n_ellipse chords of an inscribed polygon (never larger than
    the true set); the a_X bounds are evaluated at vx_mps; the polytope rows are used as they are.
    """
    theta = np.linspace(0.0, 2.0 * np.pi, n_ellipse, endpoint=False)
    px = approx.alpha_mps2 * np.cos(theta)
    py = approx.beta_mps2 * np.sin(theta)
    qx, qy = np.roll(px, -1), np.roll(py, -1)
    nx, ny = qy - py, -(qx - px)  # outward normal of each chord (counter-clockwise polygon)
    c = -(nx * px + ny * py)
    rows = [np.column_stack([nx, ny, np.zeros_like(nx), c])]
    rows.append(
        np.array([[-1.0, 0.0, 0.0, float(approx.ax_min(vx_mps))], [1.0, 0.0, 0.0, -float(approx.ax_max(vx_mps))]])
    )
    A = np.asarray(approx.A, dtype=float)
    rows.append(np.column_stack([A, -np.asarray(approx.b, dtype=float)]))
    rows.append(np.array([[0.0, 0.0, 1.0, -APSI_BOX_RADPS2], [0.0, 0.0, -1.0, -APSI_BOX_RADPS2]]))
    hs = np.concatenate(rows)
    norms = np.linalg.norm(hs[:, :3], axis=1)
    return hs / norms[:, None]


def approximation_mesh(approx, vx_mps: float, n_ellipse: int = 72) -> tuple[np.ndarray, np.ndarray] | None:
    """Surface (vertices (k,3), faces (m,3)) of the convex approximation at v_x, or None if empty.

    Built by intersecting the half-spaces (scipy's HalfspaceIntersection, from the Chebyshev
    centre, the point deepest inside) and taking the hull of the corners.
    """
    hs = approximation_halfspaces(approx, vx_mps, n_ellipse)
    normals, offsets = hs[:, :3], hs[:, 3]
    # max r  s.t.  n_i . x + r |n_i| <= -c_i  (|n_i| = 1 after normalisation)
    res = linprog(
        c=[0.0, 0.0, 0.0, -1.0],
        A_ub=np.column_stack([normals, np.ones(len(hs))]),
        b_ub=-offsets,
        bounds=[(None, None)] * 3 + [(0.0, None)],
        method="highs",
    )
    if not res.success or res.x[3] <= 1e-6:
        return None
    inner = res.x[:3]
    corners = HalfspaceIntersection(hs, inner).intersections
    hull = ConvexHull(corners)
    used = np.unique(hull.simplices)
    remap = np.full(len(corners), -1)
    remap[used] = np.arange(len(used))
    vertices = corners[used]
    return vertices, _scene.outward_faces(vertices, remap[hull.simplices])


def shadow_polygon(points_2d: np.ndarray) -> np.ndarray:
    """Closed convex outline (k+1, 2) of 2D points: a convex solid's projection is this outline."""
    p = np.asarray(points_2d, dtype=float)
    h = ConvexHull(p)
    ring = p[h.vertices]
    return np.vstack([ring, ring[:1]])


PROJECTIONS = (
    (0, 1, "a_X [m/s²]", "a_Y [m/s²]"),
    (1, 2, "a_Y [m/s²]", "a_ψ [rad/s²]"),
    (0, 2, "a_X [m/s²]", "a_ψ [rad/s²]"),
)


def _raster(
    x: np.ndarray, y: np.ndarray, rgb: np.ndarray, extent: tuple[float, float, float, float], size: int = 220
) -> np.ndarray:
    """Paint each point's colour into a size x size white image (one pixel per point).

    Rasterising in numpy instead of a matplotlib scatter keeps a 10^5-point panel under 10 ms.
    """
    x0, x1, y0, y1 = extent
    img = np.full((size, size, 3), 255, np.uint8)
    i = np.clip(((y1 - y) / (y1 - y0) * (size - 1)).astype(int), 0, size - 1)
    j = np.clip(((x - x0) / (x1 - x0) * (size - 1)).astype(int), 0, size - 1)
    img[i, j] = rgb
    return img


def projection_image(
    accel: np.ndarray, colors: np.ndarray, approx_vertices: np.ndarray | None, title: str = ""
) -> np.ndarray:
    """The three 2D projections as one RGB image (matplotlib Agg), with the approximation's outline."""
    import matplotlib

    matplotlib.use("Agg", force=False)
    from matplotlib.figure import Figure

    fig = Figure(figsize=(3.3, 7.6), dpi=100)
    axes = fig.subplots(3, 1)
    for ax, (i, j, xl, yl) in zip(axes, PROJECTIONS, strict=True):
        ring = None
        if approx_vertices is not None and len(approx_vertices) >= 3:
            ring = shadow_polygon(approx_vertices[:, [i, j]])
        both_x = accel[:, i] if ring is None else np.concatenate([accel[:, i], ring[:, 0]])
        both_y = accel[:, j] if ring is None else np.concatenate([accel[:, j], ring[:, 1]])
        pad_x = 0.05 * (np.ptp(both_x) or 1.0)
        pad_y = 0.05 * (np.ptp(both_y) or 1.0)
        extent = (both_x.min() - pad_x, both_x.max() + pad_x, both_y.min() - pad_y, both_y.max() + pad_y)
        ax.imshow(
            _raster(accel[:, i], accel[:, j], colors, extent), extent=extent, aspect="auto", interpolation="nearest"
        )
        if ring is not None:
            ax.plot(ring[:, 0], ring[:, 1], color="black", lw=1.0)
        ax.set_xlabel(xl, fontsize=8, labelpad=1)
        ax.set_ylabel(yl, fontsize=8, labelpad=1)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    if title:
        axes[0].set_title(title, fontsize=8)
    fig.subplots_adjust(left=0.2, right=0.97, top=0.96, bottom=0.06, hspace=0.35)
    buf = io.BytesIO()
    fig.savefig(buf, format="raw", dpi=100)
    w, h = fig.canvas.get_width_height()
    return np.frombuffer(buf.getvalue(), dtype=np.uint8).reshape(h, w, 4)[:, :, :3].copy()
