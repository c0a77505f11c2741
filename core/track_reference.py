"""A smoother Frenet reference for a circuit: the same edges, re-expressed around a line that keeps
the inside edge far from its centre of curvature.

The planners' Frenet dynamics divide by the metric 1 - n kappa of their reference line; at the
inside edge of a corner it is 1 - kappa w (``Track.frenet_pinch``). A surveyed centreline through
a hairpin can come within a third of its radius of the inside edge (Spielberg's Remus:
kappa w = 0.68), where a car covers three metres of s for each metre driven and every error of
the planner's curvature model is tripled. The centreline is a coordinate choice, not a path
anyone drives: :func:`smoothed_reference` moves it, corner by corner, towards a smoother line
until kappa w <= ``max_pinch`` everywhere, keeps it ``margin_m`` inside both edges, and returns a
:class:`Track` whose widths are the exact distances from that line, along its normals, to the
original edges (the ground the car may use is unchanged; only the coordinates change).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.ndimage import gaussian_filter1d

from ._errors import TrackError
from .track import Track

DEFAULT_MAX_PINCH = 0.3
"""kappa w at most 0.3: the metric stays >= 0.7, errors are amplified at most 1.4x."""
DEFAULT_MARGIN_M = 1.0
"""How far the reference keeps from either edge (m; at most a third of the local width)."""
_SMOOTHING_M = 4.0
"""Standard deviation of one smoothing pass (m of arc length): a few of them spread a hairpin's
turn over tens of metres without touching the straights (the passes act only near a pinch)."""
_MAX_PASSES = 80


def smoothed_reference(track: Track, max_pinch: float = DEFAULT_MAX_PINCH, margin_m: float = DEFAULT_MARGIN_M) -> Track:
    """``track`` re-expressed around a reference line with |kappa| w_inside <= ``max_pinch``
    (dimensionless, in (0, 0.9]) everywhere it can be reached while staying ``margin_m`` (m, >= 0)
    inside both edges. Where the pinch is already below ``max_pinch`` the line stays on the
    centreline. The result's ``notes`` say how far the line moved and the pinch before and after."""
    if not (0.0 < max_pinch <= 0.9):
        raise TrackError(f"{track.name}: max_pinch must be in (0, 0.9], got {max_pinch}")
    if not (0.0 <= margin_m <= 10.0):
        raise TrackError(f"{track.name}: margin_m must be in [0, 10] m, got {margin_m}")
    before, _ = track.frenet_pinch()
    offset = _reference_offsets(track, max_pinch, margin_m)
    if not np.any(offset):
        return track
    x, y = track.from_frenet(track.s_m, offset)
    try:
        draft = Track.from_arrays(x, y, track.w_right_m + offset, track.w_left_m - offset, track.name,
                                  step_m=track.step_m, smoothing_m=0.0)
    except TrackError as exc:
        # Where a hairpin's inside edge is nearly a point, the line is clipped onto it and turns
        # tighter than any circuit: the input track is fine, this reference is not.
        raise TrackError(
            f"{track.name}: no Frenet reference with kappa w <= {max_pinch:g} inside this circuit's edges "
            f"({str(exc).removeprefix(track.name + ': ')} on the smoothed line); the track itself is valid: "
            f"use it as it is, or a larger max_pinch (at most 0.9)"
        ) from None
    w_left, w_right = _widths_to_edges(track, draft, x, y)
    moved = Track._finish(track.name, draft.s_m, draft.x_m, draft.y_m, w_right, w_left, draft.length_m)
    after, where = moved.frenet_pinch()
    note = (f"Frenet reference smoothed: max kappa w {before:.2f} -> {after:.2f} (at s = {where:.0f} m), the line "
            f"moved up to {np.abs(offset).max():.2f} m from the centreline")
    return dataclasses.replace(moved, notes=track.notes + moved.notes + (note,))


def _reference_offsets(track: Track, max_pinch: float, margin_m: float) -> np.ndarray:
    """Lateral offsets (m, at the track's samples) of the smoothed line from the centreline.

    Each pass blends the line towards its Gaussian-smoothed copy where the pinch is too high (a
    smooth mask, so the blend leaves no kink), projects it back onto the centreline's normals and
    clips it inside the edges. Smoothing a corner spreads its turn and moves the line towards the
    inside edge: both lower kappa w, so the passes converge; the target is 0.95 ``max_pinch`` to
    leave room for the exact widths computed afterwards."""
    s = track.s_m
    width = track.w_left_m + track.w_right_m
    margin = np.minimum(margin_m, width / 3.0)
    lo, hi = -track.w_right_m + margin, track.w_left_m - margin
    offset = np.zeros_like(s)
    sigma = _SMOOTHING_M / track.step_m
    for _ in range(_MAX_PASSES):
        x, y = track.from_frenet(s, offset)
        pinch = _polyline_pinch(x, y, track.w_left_m - offset, track.w_right_m + offset)
        too_high = pinch > 0.95 * max_pinch
        if not np.any(too_high):
            break
        mask = np.clip(3.0 * gaussian_filter1d(too_high.astype(float), 3.0 * sigma, mode="wrap"), 0.0, 1.0)
        xs = x + mask * (gaussian_filter1d(x, sigma, mode="wrap") - x)
        ys = y + mask * (gaussian_filter1d(y, sigma, mode="wrap") - y)
        s_new, n_new = track.to_frenet(xs, ys, s_guess_m=s)
        s_cont = s + (np.asarray(s_new) - s + 0.5 * track.length_m) % track.length_m - 0.5 * track.length_m
        order = np.argsort(s_cont)
        offset = np.interp(s, s_cont[order], np.asarray(n_new)[order], period=track.length_m)
        offset = np.clip(offset, lo, hi)
    return offset


def _polyline_pinch(x: np.ndarray, y: np.ndarray, w_left: np.ndarray, w_right: np.ndarray) -> np.ndarray:
    """|kappa| times the inside width at each vertex of a closed polyline (periodic differences)."""
    dx = (np.roll(x, -1) - np.roll(x, 1)) / 2.0
    dy = (np.roll(y, -1) - np.roll(y, 1)) / 2.0
    ddx = np.roll(x, -1) - 2.0 * x + np.roll(x, 1)
    ddy = np.roll(y, -1) - 2.0 * y + np.roll(y, 1)
    kappa = (dx * ddy - dy * ddx) / np.maximum(np.hypot(dx, dy), 1e-9) ** 3
    return np.abs(kappa) * np.where(kappa > 0.0, w_left, w_right)


def _widths_to_edges(track: Track, draft: Track, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(left, right) distances, m, from each sample of ``draft`` along its normal to the edges of
    ``track``; (x, y) is the polyline ``draft`` was built through, which maps draft s to track s."""
    arc = np.concatenate([[0.0], np.cumsum(np.hypot(np.diff(x, append=x[0]), np.diff(y, append=y[0])))])
    s_guess = np.interp(draft.s_m * arc[-1] / draft.length_m, arc, np.append(track.s_m, track.length_m))
    normal = np.column_stack([-np.sin(draft.theta_rad), np.cos(draft.theta_rad)])
    base = np.column_stack([draft.x_m, draft.y_m])
    left = _distance_to_edge(track, base, normal, 1.0, s_guess, draft.w_left_m)
    right = _distance_to_edge(track, base, -normal, -1.0, s_guess, draft.w_right_m)
    return left, right


def _distance_to_edge(track, base, direction, side, s_guess, approx_m):
    """Distance (m) along ``direction`` from each point of ``base`` to ``track``'s left (side +1)
    or right (side -1) edge: bisection on the original track's Frenet offset to 0.1 mm, so the
    edges are exactly the original ones at the new samples."""
    def beyond(t):
        px, py = (base + t[:, None] * direction).T
        s_o, n_o = track.to_frenet(px, py, s_guess_m=s_guess)
        edge = track.width_left(s_o) if side > 0 else -track.width_right(s_o)
        return side * (n_o - edge)

    lo = np.zeros_like(approx_m)
    if np.any(beyond(lo) >= 0.0):
        raise TrackError(f"{track.name}: the smoothed reference left the track")
    hi = 1.5 * approx_m + 1.0
    for _ in range(6):
        short = beyond(hi) <= 0.0
        if not np.any(short):
            break
        hi = np.where(short, 2.0 * hi, hi)
    for _ in range(int(math.ceil(math.log2(float(hi.max()) / 1e-4)))):
        mid = 0.5 * (lo + hi)
        out = beyond(mid) > 0.0
        hi = np.where(out, mid, hi)
        lo = np.where(out, lo, mid)
    return 0.5 * (lo + hi)


__all__ = ["DEFAULT_MARGIN_M", "DEFAULT_MAX_PINCH", "smoothed_reference"]
