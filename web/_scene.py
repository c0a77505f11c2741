"""Drawing helpers shared by the viser views: colour maps, labelled axes, mesh orientation.

Drawing only: no physics, no file I/O. Colours are uint8 RGB arrays, as viser wants them.
"""

from __future__ import annotations

import numpy as np

# viridis sampled at 9 stops (matplotlib's table); interpolating 9 stops is visually identical
# at point-cloud sizes and avoids importing matplotlib on the hot path.
_VIRIDIS = np.array(
    [
        [68, 1, 84],
        [71, 44, 122],
        [59, 81, 139],
        [44, 113, 142],
        [33, 144, 141],
        [39, 173, 129],
        [92, 200, 99],
        [170, 220, 50],
        [253, 231, 37],
    ],
    dtype=float,
)
# Diverging blue-white-red for signed quantities (steering, torque): zero is white.
_COOLWARM = np.array([[59, 76, 192], [141, 176, 254], [221, 221, 221], [244, 154, 123], [180, 4, 38]], dtype=float)

COLORMAPS = {"viridis": _VIRIDIS, "coolwarm": _COOLWARM}


def colormap(values: np.ndarray, lo: float | None = None, hi: float | None = None, name: str = "viridis") -> np.ndarray:
    """Map values to uint8 RGB (n, 3) through a colour map; lo/hi default to the data's range.

    Non-finite values get grey, so a bad value is visible rather than silently coloured.
    """
    v = np.asarray(values, dtype=float).reshape(-1)
    table = COLORMAPS[name]
    finite = np.isfinite(v)
    if lo is None:
        lo = float(np.min(v[finite])) if finite.any() else 0.0
    if hi is None:
        hi = float(np.max(v[finite])) if finite.any() else 1.0
    span = hi - lo if hi > lo else 1.0
    x = np.clip((np.where(finite, v, lo) - lo) / span, 0.0, 1.0) * (len(table) - 1)
    i0 = np.minimum(np.floor(x).astype(int), len(table) - 2)
    frac = (x - i0)[:, None]
    rgb = table[i0] * (1.0 - frac) + table[i0 + 1] * frac
    rgb[~finite] = 128.0
    return np.round(rgb).astype(np.uint8)


def symmetric_range(values: np.ndarray) -> tuple[float, float]:
    """(-m, m) with m the largest |value|: a diverging map keeps zero in the middle."""
    v = np.asarray(values, dtype=float)
    m = float(np.max(np.abs(v[np.isfinite(v)]))) if np.isfinite(v).any() else 1.0
    m = m if m > 0 else 1.0
    return -m, m


def local_density(points: np.ndarray, bins: int = 24) -> np.ndarray:
    """Points per cell of a bins^3 grid over the cloud's bounding box, looked up per point.

    O(n): fast enough to recolour 10^5 points per slider move, and it shows what the paper's
    density figure shows (where uniformly sampled controls pile up).
    """
    p = np.asarray(points, dtype=float)
    lo = p.min(axis=0)
    span = np.maximum(p.max(axis=0) - lo, 1e-9)
    idx = np.minimum(((p - lo) / span * bins).astype(int), bins - 1)
    flat = (idx[:, 0] * bins + idx[:, 1]) * bins + idx[:, 2]
    counts = np.bincount(flat, minlength=bins**3)
    return counts[flat].astype(float)


def outward_faces(vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Reorder each triangle of a convex mesh so its normal points away from the centroid.

    qhull's simplices come in arbitrary winding; viser culls back faces and lights by normal.
    """
    v = np.asarray(vertices, dtype=float)
    f = np.asarray(faces, dtype=np.int64).copy()
    if len(f) == 0:
        return f.astype(np.uint32)
    centre = v.mean(axis=0)
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    normal = np.cross(b - a, c - a)
    inward = np.einsum("ij,ij->i", normal, a - centre) < 0.0
    f[inward] = f[inward][:, [0, 2, 1]]
    return f.astype(np.uint32)


def mesh_edges(faces: np.ndarray) -> np.ndarray:
    """Unique undirected edges (k, 2) of a triangle mesh, for a wireframe made of line segments."""
    f = np.asarray(faces, dtype=np.int64)
    e = np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]])
    e.sort(axis=1)
    return np.unique(e, axis=0)


def add_axes(
    scene, root: str, extent: float, scale: float, labels: tuple[str, str, str], ticks: tuple[float, ...] = ()
) -> None:
    """Three labelled axis lines through the origin, each from -extent to +extent (data units).

    ``scale`` maps data units to scene units; labels name the quantity and its unit.
    """
    colors = ((220, 60, 60), (60, 170, 60), (60, 90, 220))
    for k in range(3):
        lo = np.zeros(3)
        hi = np.zeros(3)
        lo[k], hi[k] = -extent * scale, extent * scale
        scene.add_line_segments(
            f"{root}/axis{k}",
            points=np.array([[lo, hi]], dtype=np.float32),
            colors=np.array([[colors[k], colors[k]]], dtype=np.uint8),
            thickness=2.0,
            thickness_units="screen",
        )
        tip = hi * 1.08
        scene.add_label(f"{root}/axis{k}/label", labels[k], position=tuple(tip))
        for t in ticks:
            pos = np.zeros(3)
            pos[k] = t * scale
            scene.add_label(f"{root}/axis{k}/tick{t:+g}", f"{t:+g}", position=tuple(pos))


COLOR_MODES = ("steering angle", "front torque", "rear torque", "density", "yaw acceleration")
"""What the point colours show."""


def point_colors(samples, mode: str) -> tuple[np.ndarray, str]:
    """uint8 RGB per sample and a legend line (quantity, unit, range) for the chosen mode."""
    accel = np.asarray(samples.accel, dtype=float)
    controls = np.asarray(samples.controls, dtype=float)
    if mode == "steering angle":
        deg = np.degrees(controls[:, 2])
        lo, hi = symmetric_range(deg)
        return colormap(deg, lo, hi, "coolwarm"), f"steering angle δ, deg: blue {lo:.0f} … red {hi:+.0f}"
    if mode == "front torque":
        t = controls[:, 0]
        lo, hi = symmetric_range(t)
        return colormap(
            t, lo, hi, "coolwarm"
        ), f"front torque T_f per wheel, N m: blue {lo:.0f} (braking) … red {hi:+.0f}"
    if mode == "rear torque":
        t = controls[:, 1]
        return colormap(
            t, None, None, "viridis"
        ), f"rear torque T_r per wheel, N m: purple {t.min():.0f} … yellow {t.max():.0f}"
    if mode == "density":
        d = local_density(accel)
        return colormap(
            np.log1p(d), None, None, "viridis"
        ), f"local density (log points per cell): purple sparse … yellow {d.max():.0f} per cell"
    if mode == "yaw acceleration":
        lo, hi = symmetric_range(accel[:, 2])
        return colormap(accel[:, 2], lo, hi, "coolwarm"), f"a_ψ, rad/s²: blue {lo:.1f} … red {hi:+.1f}"
    raise ValueError(f"unknown colour mode {mode!r}; choose from {COLOR_MODES}")
