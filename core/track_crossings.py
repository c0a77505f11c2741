"""Crossings of closed polylines: a track's centreline and edges, and which crossings are bridges.

A figure-eight circuit (Suzuka) crosses itself at a bridge: the two parts are far apart along the
track. A crossing of parts close in arc length is a fold of a broken file. See ``core.track``.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from ._errors import TrackError

BRIDGE_MIN_GAP_M = 20.0
"""A centreline crossing is a bridge (a figure-eight, Suzuka) when the two parts that cross are
more than 2 x (the sum of their widths) + this far apart in arc length; closer crossings are a
fold of a broken file. Edge crossings are accepted only within BRIDGE_ZONE widths of a bridge."""
BRIDGE_ZONE = 3.0
"""Edge crossings within this many times the two parts' summed widths (in arc length) of a
centreline bridge belong to the bridge (where the edges of both levels overlap by design)."""


def _segments_cross(p: np.ndarray, q: np.ndarray, i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """Proper crossing test of segments p[i]-q[i] and p[j]-q[j] (arrays of index pairs)."""

    def orient(a, b, c):
        return (b[:, 0] - a[:, 0]) * (c[:, 1] - a[:, 1]) - (b[:, 1] - a[:, 1]) * (c[:, 0] - a[:, 0])

    a, b, c, d = p[i], q[i], p[j], q[j]
    d1, d2 = orient(c, d, a), orient(c, d, b)
    d3, d4 = orient(a, b, c), orient(a, b, d)
    return (d1 * d2 < 0.0) & (d3 * d4 < 0.0)


def self_intersections(ring: np.ndarray) -> np.ndarray:
    """Index pairs (m, 2), i < j, of every two crossing segments of a closed polyline ring (k, 2).

    Candidate pairs come from a KD-tree on segment midpoints (two segments can only cross when
    their midpoints are closer than the longest segment), so this is O(k log k) rather than O(k^2).
    """
    p = np.asarray(ring, dtype=float)
    q = np.roll(p, -1, axis=0)
    k = len(p)
    mid = 0.5 * (p + q)
    seg_len = np.hypot(*(q - p).T)
    pairs = cKDTree(mid).query_pairs(float(seg_len.max()) + 1e-9, output_type="ndarray")
    if len(pairs) == 0:
        return np.zeros((0, 2), dtype=int)
    i, j = np.minimum(pairs[:, 0], pairs[:, 1]), np.maximum(pairs[:, 0], pairs[:, 1])
    gap = j - i
    keep = (gap > 1) & (gap < k - 1)  # neighbours share a vertex
    i, j = i[keep], j[keep]
    hit = _segments_cross(p, q, i, j)
    order = np.lexsort((j[hit], i[hit]))
    return np.column_stack([i[hit], j[hit]])[order].astype(int)


def first_self_intersection(ring: np.ndarray) -> tuple[int, int] | None:
    """Indices of two crossing segments of a closed polyline ring (k, 2), or None if it is simple."""
    hits = self_intersections(ring)
    return None if len(hits) == 0 else (int(hits[0, 0]), int(hits[0, 1]))


def _arc_gap(s_a, s_b, length: float):
    """Distance between arc lengths on a closed loop of ``length``, m."""
    d = np.abs(np.asarray(s_a) - np.asarray(s_b)) % length
    return np.minimum(d, length - d)


def find_bridges(name: str, s_grid, xs, ys, width_m, length: float) -> np.ndarray:
    """Centreline crossings (index pairs) that are bridges; a crossing of parts close in arc
    length is a fold of the file and raises TrackError (see BRIDGE_MIN_GAP_M)."""
    hits = self_intersections(np.column_stack([xs, ys]))
    for i, j in hits:
        gap = float(_arc_gap(s_grid[i], s_grid[j], length))
        need = 2.0 * (width_m[i] + width_m[j]) + BRIDGE_MIN_GAP_M
        if gap <= need:
            raise TrackError(
                f"{name}: centreline self-intersects near s = {s_grid[i]:.1f} m and s = {s_grid[j]:.1f} m, only "
                f"{gap:.1f} m apart along the track (a bridge needs more than {need:.1f} m: the file folds over itself)"
            )
    return hits


def bridge_zone(s_grid, width_m, bridges, length: float) -> np.ndarray:
    """Mask of the samples within BRIDGE_ZONE summed widths (arc length) of a bridge's crossing."""
    zone = np.zeros(len(s_grid), dtype=bool)
    for pair in bridges:
        reach = BRIDGE_ZONE * float(width_m[pair[0]] + width_m[pair[1]])
        for c in pair:
            zone |= _arc_gap(s_grid, s_grid[c], length) <= reach
    return zone
