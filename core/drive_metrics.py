"""Metrics of a closed-loop run (:func:`nearlimits.core.closed_loop.drive`), from its final loop state.

Definitions (the keys of ``DriveResult.metrics``):

- lateral error (``rms_lateral_error_m``, ``max_lateral_error_m``): signed distance (left positive)
  from the plant's CoM to the path of the plan in force (its dense reference polyline), every 1 ms;
  RMS and max over the run.
- track violations: the car's footprint is the rectangle through the outer edges of its four
  tires (x from -l_r to l_f, |y| <= half_track_m + tire_half_width_m, the planner's half-width);
  sampled every 10 ms, a violation is a corner beyond a track edge. ``track_violations`` counts
  excursions (maximal runs of violating samples), ``max_track_violation_m`` is the deepest one and
  ``violation_events`` lists the first 100 (start time, arc length, depth, duration).
- collisions: the footprint rectangle intersecting an obstacle's disc, sampled every 10 ms;
  counted once per obstacle and contact episode.
- lateral acceleration (``max_lateral_accel_*``, ``p99_lateral_accel_mps2``): the plant's physical
  body-frame CoM acceleration a_y = v_y_dot + psi_dot v_x; the max over every 1 ms step, the 99th
  percentile of |a_y| over 10 ms samples.
- lap time: from the start (rolling start at ``start_speed_mps``) until the CoM's arc length has
  advanced by one lap length, interpolated at 1 ms; ``lap_times_s`` every lap.
  ``flying_lap_time_s``: the last complete lap's time when two or more were completed (the first
  lap starts rolling at ``start_speed_mps``), else the first lap's (None without a lap).
- ``qss_lap_time_s``: the quasi-steady-state lap time (``core.speed_profile``) of the race line the
  planner's viability bound uses (its ``viability_line``); a planner bounded by the centreline (or
  by an array) has none, and then it is the QSS lap of the minimum-curvature line of the track for
  the car at full limits: the planner's approximation (the paper's when it has none) at the
  plant's mu and the car's straight-line braking (computed only when a lap was completed: it takes
  seconds). ``qss_line`` says which. ``lap_time_gap`` = flying_lap_time_s / qss_lap_time_s - 1 (a
  fraction: 0.03 is 3 % slower than the QSS lap).
- arc lengths along the run (violation events, ``speed_profile``) follow the car from its start
  by continuation: each point is projected onto the centreline from the previous point's arc
  length (advanced by the distance driven since), as the loop locates the car, never from the
  nearest centreline sample, which at a bridge of a self-crossing circuit may lie on the other level.
- ``distance_m``: arc length covered by the CoM along the centreline (the goal exactly when the run
  completed); ``average_speed_mps`` = distance / simulated time.
- replans, ``solver_failures`` (no new plan or a plan with success False; a raised planner error
  counts as a failure too), ``missed_deadlines`` (compute time beyond the replanning period),
  ``solve_time_ms`` (median, p95, max, mean wall-clock time of ``plan()``), ``solver_stats`` (the
  planner's own counters where it has them), ``compute_time`` (per replan: t_s, compute_ms,
  success, missed).
- ``speed_profile``: the replay's speed against the arc length covered, beside the track's
  1 g curve speed sqrt(g / |kappa|) (capped at 100 m/s).
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np

from ._errors import NearLimitsError
from .approximation import ConvexApproximation, paper_approximation
from .drive_loop import CHECK_EVERY_STEPS, DT_S, DriveConfig, LoopState, Recording
from .model import IPSI, IVX, IVY, IX, IY
from .planners.viability import raceline_profile
from .raceline import RaceLine
from .speed_profile import grip_limits
from .vehicle import GRAVITY_MPS2, VehicleParams

MAX_VIOLATION_EVENTS = 100
"""Excursions listed one by one in ``violation_events`` (all are counted)."""
CONTINUATION_CHUNK = 25
"""Points projected together from one arc-length guess (0.25 s of 10 ms samples: at most ~25 m driven,
well inside the reach of to_frenet's Newton steps from the guess)."""


def continued_arc_length(track, X, Y, s0_m: float, chunk: int = CONTINUATION_CHUNK) -> np.ndarray:
    """Arc length (m, in [0, length)) of each point of a path driven in time order from ``s0_m``, by
    continuation: each chunk of points is projected from the previous chunk's last arc length plus
    the distance driven since (see the module doc: the bridge of a self-crossing circuit)."""
    X, Y = np.asarray(X, dtype=float), np.asarray(Y, dtype=float)
    out = np.empty(len(X))
    s_prev = float(s0_m)
    for i in range(0, len(X), chunk):
        xs, ys = X[i : i + chunk], Y[i : i + chunk]
        x0, y0 = (X[i - 1], Y[i - 1]) if i else (xs[0], ys[0])
        walked = np.cumsum(np.hypot(np.diff(xs, prepend=x0), np.diff(ys, prepend=y0)))
        s, _ = track.to_frenet(xs, ys, s_guess_m=s_prev + walked)
        out[i : i + chunk] = s
        s_prev = float(out[min(i + chunk, len(X)) - 1])
    return out


def footprint_corners(vehicle: VehicleParams, X, Y, psi) -> tuple[np.ndarray, np.ndarray]:
    """Ground (X, Y) of the footprint's 4 corners for each pose: arrays (k, 4), m."""
    hw = vehicle.half_track_m + vehicle.tire_half_width_m
    bx = np.array([vehicle.lf_m, vehicle.lf_m, -vehicle.lr_m, -vehicle.lr_m])
    by = np.array([hw, -hw, hw, -hw])
    c, s = np.cos(psi)[:, None], np.sin(psi)[:, None]
    return X[:, None] + c * bx - s * by, Y[:, None] + s * bx + c * by


def count_runs(mask: np.ndarray) -> int:
    """Number of maximal runs of True in a boolean array."""
    if mask.size == 0:
        return 0
    m = mask.astype(np.int8)
    return int(m[0] + np.count_nonzero(np.diff(m) == 1))


def collision_count(vehicle: VehicleParams, X, Y, psi, obstacles_xy: Sequence[tuple[float, float, float]]) -> int:
    """Contact episodes between the footprint rectangle and each obstacle disc ((X, Y, radius), m)."""
    hw = vehicle.half_track_m + vehicle.tire_half_width_m
    count = 0
    for ox, oy, r in obstacles_xy:
        dx, dy = ox - X, oy - Y
        c, s = np.cos(psi), np.sin(psi)
        lx, ly = c * dx + s * dy, -s * dx + c * dy  # obstacle centre in the body frame
        qx = np.clip(lx, -vehicle.lr_m, vehicle.lf_m)
        qy = np.clip(ly, -hw, hw)
        hit = (lx - qx) ** 2 + (ly - qy) ** 2 < r * r
        count += count_runs(hit)
    return count


def track_violations(vehicle: VehicleParams, track, C: np.ndarray, s_com_m=None) -> tuple[int, float, list[dict]]:
    """(excursions, deepest m, events) of the footprint beyond the track edges over check states C (j, 14).
    ``s_com_m``: the CoM's arc length at each state (m; :func:`continued_arc_length`), the guess each
    corner is projected from; None: the nearest centreline sample (wrong at a bridge)."""
    if not len(C):
        return 0, 0.0, []
    cx, cy = footprint_corners(vehicle, C[:, IX], C[:, IY], C[:, IPSI])
    s_c, _ = track.to_frenet(C[:, IX], C[:, IY], s_guess_m=s_com_m)
    s_c = np.asarray(s_c)
    sc, nc = track.to_frenet(cx, cy, s_guess_m=np.repeat(s_c[:, None], 4, axis=1))
    over = np.maximum(nc - track.width_left(sc), -track.width_right(sc) - nc)
    worst = over.max(axis=1)
    bad = worst > 0.0
    events = []
    starts = np.flatnonzero(bad & ~np.concatenate([[False], bad[:-1]]))
    for i0 in starts:
        i1 = i0 + int(np.argmax(~bad[i0:])) if not bad[i0:].all() else len(bad)
        events.append(
            {
                "t_s": float((CHECK_EVERY_STEPS * (i0 + 1)) * DT_S),
                "s_m": float(s_c[i0]),
                "depth_m": float(worst[i0:i1].max()),
                "duration_s": float((i1 - i0) * CHECK_EVERY_STEPS * DT_S),
            }
        )
    return count_runs(bad), float(max(0.0, worst.max())), events


def obstacle_collisions(config: DriveConfig, C: np.ndarray) -> int:
    """Contact episodes with the run's obstacles over check states C (j, 14)."""
    if not len(C):
        return 0
    obs_xy = []
    for ob in config.obstacles:
        ox, oy = config.track.from_frenet(ob.s_m, ob.n_m)
        obs_xy.append((float(ox), float(oy), ob.radius_m))
    return collision_count(config.vehicle, C[:, IX], C[:, IY], C[:, IPSI], obs_xy)


def solver_stats(planner) -> dict:
    """The planner's solver counters (solver name, truncated and rescued solves), where it has them."""
    stats = getattr(planner, "stats", None)
    if not isinstance(stats, dict):
        return {}
    out = {k: int(stats[k]) for k in ("solves", "truncated", "rescued", "total_iterations") if k in stats}
    options = getattr(planner, "options", None)
    if getattr(options, "solver", None):
        out["solver"] = options.solver
        out["compiled"] = bool(getattr(planner, "compiled", False))
    return out


def stats_ms(values_s: Sequence[float]) -> dict:
    """Median, p95, max and mean of durations given in s, in ms."""
    if not values_s:
        return {"median": 0.0, "p95": 0.0, "max": 0.0, "mean": 0.0}
    a = 1e3 * np.asarray(values_s, float)
    return {
        "median": float(np.median(a)),
        "p95": float(np.percentile(a, 95)),
        "max": float(a.max()),
        "mean": float(a.mean()),
    }


def speed_profile(config: DriveConfig, S: np.ndarray) -> tuple[np.ndarray, dict]:
    """(speed m/s of each replay state, the ``speed_profile`` dict)."""
    track, L = config.track, config.track.length_m
    speed = np.hypot(S[:, IVX], S[:, IVY]) if len(S) else np.zeros(0)
    if len(S):
        s_rec = continued_arc_length(track, S[:, IX], S[:, IY], config.start_s_m)
        # arc length covered since the start, unwrapped along the run
        s_rel = np.unwrap((np.asarray(s_rec) - config.start_s_m) * (2 * np.pi / L)) * (L / (2 * np.pi))
    else:
        s_rel = np.zeros(0)
    kappa_grid = np.abs(np.asarray(track.kappa_1pm, float))
    v1g = np.minimum(np.sqrt(GRAVITY_MPS2 / np.maximum(kappa_grid, 1e-9)), 100.0)
    return speed, {
        "s_m": s_rel.tolist(),
        "v_mps": speed.tolist(),
        "track_s_m": np.asarray(track.s_m, float).tolist(),
        "v_1g_mps": v1g.tolist(),
    }


def compute_time(state: LoopState) -> dict:
    """Per replan: simulated time (s), compute time (ms), success and missed deadline."""
    return {
        "t_s": [r.t_s for r in state.replans],
        "compute_ms": [1e3 * r.compute_s for r in state.replans],
        "success": [r.success for r in state.replans],
        "missed": [bool(r.missed) for r in state.replans],
    }


def _progress_metrics(config: DriveConfig, state: LoopState, wall_s: float) -> dict:
    """Distance, laps, times and speeds."""
    completed = state.finish_t_s is not None
    # at the finish time the CoM has covered exactly the goal distance
    distance = float(config.goal_m) if completed else float(state.distance_m)
    sim_time = float(state.finish_t_s if completed else state.t_s)
    marks = list(state.lap_marks_s)
    return {
        "laps": int(config.laps) if config.distance_m is None else None,
        "goal_distance_m": float(config.goal_m),
        "start_s_m": float(config.start_s_m),
        "distance_m": distance,
        "completed": bool(completed),
        "cancelled": state.end_reason == "cancelled",
        "end_reason": state.end_reason,
        "lap_time_s": marks[0] if marks else None,
        "lap_times_s": [float(b - a) for a, b in itertools.pairwise([0.0, *marks])],
        "sim_time_s": sim_time,
        "wall_time_s": float(wall_s),
        "sim_speed_ratio": float(sim_time / wall_s) if wall_s > 0 else 0.0,
        "average_speed_mps": float(distance / sim_time) if sim_time > 0 else 0.0,
    }


def qss_reference(config: DriveConfig, laps_done: int = 1) -> tuple[float | None, str]:
    """(QSS lap time s or None, which line it is) of the run: see ``qss_lap_time_s`` in the module doc.
    Without a planner line and without a completed lap (``laps_done`` 0) it is not computed: the
    minimum-curvature QP and profile take seconds on a real circuit and such a run has no gap."""
    line = getattr(config.planner, "viability_line", None)
    if isinstance(line, RaceLine):
        return float(line.lap_time_s), f"the planner's viability line ({line.method}, mu {line.mu:g})"
    if laps_done < 1:
        return None, "not computed: no lap completed and the planner has no race line"
    approx = getattr(config.planner, "approximation", None)
    if not isinstance(approx, ConvexApproximation):
        approx = paper_approximation()
    try:
        line = raceline_profile(config.track, config.vehicle, grip_limits(approx, config.vehicle, config.mu))
    except NearLimitsError as exc:  # a track the QP cannot solve: the run's metrics still stand
        return None, f"no minimum-curvature line: {exc}"
    return float(line.lap_time_s), f"minimum-curvature line at full limits ({approx.source}, mu {config.mu:g})"


def lap_gap_metrics(config: DriveConfig, lap_times_s: Sequence[float]) -> dict:
    """``flying_lap_time_s``, ``qss_lap_time_s``, ``qss_line`` and ``lap_time_gap`` (module doc)."""
    flying = float(lap_times_s[-1] if len(lap_times_s) >= 2 else lap_times_s[0]) if len(lap_times_s) else None
    qss, source = qss_reference(config, len(lap_times_s))
    gap = flying / qss - 1.0 if flying is not None and qss else None
    return {"flying_lap_time_s": flying, "qss_lap_time_s": qss, "qss_line": source, "lap_time_gap": gap}


def _planner_metrics(config: DriveConfig, state: LoopState) -> dict:
    """Replans, failures, errors, deadlines and solve times."""
    return {
        "replans": len(state.replans),
        "solver_failures": sum(not r.success for r in state.replans),
        "solver_stats": solver_stats(config.planner),
        "planner_errors": int(state.planner_errors),
        "first_planner_error": state.first_planner_error,
        "missed_deadlines": sum(bool(r.missed) for r in state.replans),
        "deadline_ms": 1e3 * config.period_s,
        "solve_time_ms": stats_ms([r.compute_s for r in state.replans]),
    }


def drive_metrics(config: DriveConfig, state: LoopState, rec: Recording, wall_s: float) -> dict:
    """The ``metrics`` dict of a finished run (JSON-able; definitions in the module docstring)."""
    C = rec.check_states
    s_com = continued_arc_length(config.track, C[:, IX], C[:, IY], config.start_s_m) if len(C) else None
    violations, max_violation, events = track_violations(config.vehicle, config.track, C, s_com)
    speed, profile = speed_profile(config, rec.states)
    ay_all = rec.ay_mps2 if rec.ay_mps2.size else np.zeros(1)
    n_err = state.lateral_samples
    progress = _progress_metrics(config, state, wall_s)
    return {
        "planner": config.planner_name,
        "track": config.track.name,
        **progress,
        **lap_gap_metrics(config, progress["lap_times_s"]),
        "max_speed_mps": float(speed.max()) if speed.size else 0.0,
        "track_violations": int(violations),
        "max_track_violation_m": max_violation,
        "violation_events": events[:MAX_VIOLATION_EVENTS],
        "collisions": int(obstacle_collisions(config, rec.check_states)),
        "obstacles": len(config.obstacles),
        **_planner_metrics(config, state),
        "rms_lateral_error_m": float(math.sqrt(state.lateral_sq_sum_m2 / n_err)) if n_err else 0.0,
        "max_lateral_error_m": float(state.lateral_max_m),
        "max_lateral_accel_mps2": float(state.ay_max_mps2),
        "max_lateral_accel_g": float(state.ay_max_mps2 / GRAVITY_MPS2),
        "p99_lateral_accel_mps2": float(np.percentile(np.abs(ay_all), 99)),
        "replan_hz": config.replan_hz,
        "wait_for_planner": bool(config.wait_for_planner),
        "speed_profile": profile,
        "compute_time": compute_time(state),
    }


__all__ = [
    "MAX_VIOLATION_EVENTS",
    "collision_count",
    "compute_time",
    "continued_arc_length",
    "lap_gap_metrics",
    "qss_reference",
    "count_runs",
    "drive_metrics",
    "footprint_corners",
    "solver_stats",
    "speed_profile",
    "stats_ms",
    "track_violations",
]
