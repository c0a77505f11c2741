"""Per-replan parameters of the planners' NLP: local linear track models around the guess, and
the obstacle slots (which obstacles, which side to pass them on, the guess bent round them).

The NLP's s stays a free variable; the track enters through models fitted around the guess's s
(global interpolants over a lap made every evaluation 2x slower, see docs/planners.md). Rows and
slot layout: ``nlp.TRACK_ROWS`` and ``nlp.OBSTACLE_ROWS``.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..track import Track
from .base import Obstacle
from .nlp import OBSTACLE_ROWS, TRACK_ROWS
from .options import HorizonOptions


def track_params(track: Track, viable_speed: Callable, s_guess: np.ndarray, n_guess: np.ndarray | None = None,
                 field: Callable | None = None) -> np.ndarray:
    """Local linear models of curvature, widths and viable speed around the guess's s (m, one per
    node), (TRACK_ROWS, N+1): each quantity is q0 + q1 (s - s_ref) near its node.

    Curvature on interval k is the least-squares line through 9 samples over the guessed
    interval widened by a quarter on each side (it averages, rather than misses, a peak between
    nodes); widths and the viable speed v_max(s) (``viable_speed``, m/s of s in m) are bounds, so
    they get the least-squares slope through 9 samples within half an interval either side of the
    node, shifted down to lie below every sample (a tangent where a width or the profile bends
    extrapolates a slope that holds for a few metres only; see docs/planners.md).

    With a ``field`` v_max(s, n) (m/s; :class:`.viability.OffsetField`) and the guess's offsets
    ``n_guess`` (m), the viable speed is modelled along s at the guess's n, and across the track by
    the secant slope over n_guess -+ 1 m, the model shifted down to lie below the field at those
    three offsets; without one the bound does not depend on n (rows 9-10 stay 0).
    """
    P = np.zeros((TRACK_ROWS, len(s_guess)))
    P[0] = s_guess
    s_next = np.append(s_guess[1:], s_guess[-1] + max(s_guess[-1] - s_guess[-2], 0.5))
    span = np.maximum(s_next - s_guess, 0.5)
    frac = np.linspace(-0.25, 1.25, 9)
    ss = s_guess[:, None] + span[:, None] * frac[None, :]  # (N+1, 9)
    kap = track.curvature(ss)
    dx = ss - s_guess[:, None]
    mx, mk = dx.mean(axis=1), kap.mean(axis=1)
    slope = ((dx - mx[:, None]) * (kap - mk[:, None])).sum(axis=1) / ((dx - mx[:, None]) ** 2).sum(axis=1)
    P[1] = mk - slope * mx
    P[2] = slope
    half = 0.5 * np.maximum(span, 2.0)
    dv = half[:, None] * np.linspace(-1.0, 1.0, 9)[None, :]
    if field is not None:
        n_col = np.asarray(n_guess, dtype=float)[:, None]
        viable_speed = lambda s_m: field(s_m, n_col)  # noqa: E731
    for row, fn in ((3, track.width_left), (5, track.width_right), (7, viable_speed)):
        q = fn(s_guess[:, None] + dv)
        slope = (dv * (q - q.mean(axis=1)[:, None])).sum(axis=1) / (dv**2).sum(axis=1)
        P[row + 1] = slope
        P[row] = (q - slope[:, None] * dv).min(axis=1)  # shifted down onto the lowest sample
    if field is not None:
        n0 = np.asarray(n_guess, dtype=float)
        f_minus, f_0, f_plus = (field(s_guess, n0 + d) for d in (-1.0, 0.0, 1.0))
        slope_n = 0.5 * (f_plus - f_minus)
        P[7] += np.minimum(0.0, np.minimum(f_minus - (f_0 - slope_n), f_plus - (f_0 + slope_n)))
        P[9] = slope_n
        P[10] = n0
    return P


def obstacle_slots(track: Track, options: HorizonOptions, s_local0: float, x_guess: np.ndarray,
                   obstacles: tuple[Obstacle, ...]) -> tuple[int, list[tuple[int, float, Obstacle]]]:
    """(M, [(slot, s_o, obstacle)]): the number of obstacle slots the NLP needs (0 when none is in
    reach of the horizon, else one per given obstacle up to ``max_obstacles``) and the obstacles in
    reach with their slot and their s on the NLP's lap (``s_local0``: the NLP's s_0, m)."""
    L = track.length_m
    reach = options.v_max_mps * options.horizon_s * 0.5 + 50.0
    near = []
    for index, ob in enumerate(obstacles):
        ds = (ob.s_m - s_local0 + 0.5 * L) % L - 0.5 * L
        if -20.0 <= ds <= max(reach, x_guess[-1, 0] - s_local0 + 20.0):
            near.append((abs(ds), index, s_local0 + ds, ob))
    M = min(len(obstacles), options.max_obstacles)
    if not near:
        return 0, []
    if len(obstacles) <= M:
        # one slot per given obstacle, in the given order: the same obstacle keeps its slot (and
        # its multipliers carry over) while obstacles enter and leave the horizon
        return M, [(index, s_o, ob) for _, index, s_o, ob in near]
    near.sort(key=lambda t: t[0])
    return M, [(j, s_o, ob) for j, (_, _, s_o, ob) in enumerate(near[:M])]


def obstacle_params(track: Track, options: HorizonOptions, M: int, chosen, x_guess: np.ndarray,
                    sides: dict) -> np.ndarray:
    """The (OBSTACLE_ROWS, M) obstacle parameters of the slots ``chosen`` (see :func:`obstacle_slots`);
    unused slots are inactive. Bends ``x_guess`` round each obstacle and records new passing sides
    in ``sides`` (both updated in place).

    Semi-axes: a_n = r + half_width + margin, a_s = (r + half_length + margin) / m_o with
    m_o = 1 - n_o kappa(s_o) the local metric (a step ds at offset n_o is m_o ds metres on the ground).
    """
    o = options
    P = np.zeros((OBSTACLE_ROWS, M))
    P[2:4, :] = 1.0
    for j, s_o, ob in chosen:
        metric = max(0.1, 1.0 - ob.n_m * float(track.curvature(ob.s_m)))
        a_s = (ob.radius_m + o.half_length_m + o.obstacle_margin_m) / metric
        a_n = ob.radius_m + o.half_width_m + o.obstacle_margin_m
        side = pass_side(track, ob, s_o, a_s, a_n, x_guess, sides)
        P[:, j] = (s_o, ob.n_m, a_s, a_n, 1.0, side)
        push_guess_aside(x_guess, P[:, j])
    return P


def pass_side(track: Track, ob: Obstacle, s_o: float, a_s: float, a_n: float, x_guess: np.ndarray,
              sides: dict) -> float:
    """+1 to pass on the left, -1 on the right; decided once per obstacle (kept in ``sides``).

    First decision: the side the guess (the previous plan, shifted) already passes on, if it
    clears the obstacle; otherwise the side with more free width beside it.
    """
    key = (round(ob.s_m, 3), round(ob.n_m, 3), round(ob.radius_m, 3))
    if key in sides:
        return sides[key]
    near = np.abs(x_guess[1:, 0] - s_o) < a_s
    offsets = x_guess[1:, 1][near] - ob.n_m
    if near.any() and np.all(np.abs(offsets) >= a_n) and (np.all(offsets > 0) or np.all(offsets < 0)):
        side = 1.0 if offsets[0] > 0 else -1.0
    else:
        room_left = float(track.width_left(ob.s_m)) - (ob.n_m + a_n)
        room_right = float(track.width_right(ob.s_m)) + (ob.n_m - a_n)
        side = 1.0 if room_left >= room_right else -1.0
    sides[key] = side
    return side


def push_guess_aside(x_guess: np.ndarray, p: np.ndarray) -> None:
    """Bend the guess (in place) round an obstacle (its parameter column ``p``), to its passing side.

    A guess through the obstacle's centre sits where the clearance constraint's lateral gradient
    vanishes, and the solver then prefers braking to a stop in front of it. Points within 1.2
    semi-axes of the obstacle (along s) are moved just outside it, with a linear taper over the
    next 1.3 semi-axes; the solver then refines the pass on that side.
    """
    s_c, n_c, a_s, a_n, _, side = p[:6]
    ds = np.abs(x_guess[:, 0] - s_c)
    weight = np.clip((2.5 * a_s - ds) / (1.3 * a_s), 0.0, 1.0)
    weight[0] = 0.0
    if not np.any(weight > 0.0):
        return
    target = n_c + side * (a_n + 0.2)
    n = x_guess[:, 1]
    needs = side * (n - target) < 0.0  # only move points that are not already past the target
    x_guess[:, 1] = np.where(needs, (1.0 - weight) * n + weight * target, n)
