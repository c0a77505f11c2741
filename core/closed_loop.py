"""Closed-loop driving: an MPC planner replanning at a fixed rate, a tracking controller, the 9-DoF plant.

Loop (per replanning period T = 1 / replan_hz, 0.1 s by default):

1. The plant's state at the period's start (t_k) is mapped to Frenet coordinates
   (``track.to_frenet``) and handed to the planner as a :class:`PlannerState`.
2. The planner's compute time c is measured (wall clock around ``plan()``). The simulation does
   not wait for it: if c <= T the new plan is in force from t_k (latency below one period is
   ignored); if c > T the replan **missed its deadline**: the previous plan stays in force for
   ceil(c / T) periods, the late plan takes over at t_k + ceil(c/T) T (it was computed from the
   state at t_k, and the arc-length tracking below picks it up where the car actually is), and the
   next solve starts then. ``wait_for_planner=True`` applies every plan at once (the simulation
   waits) while still counting the misses, and lifts the planner's own solve-time budget
   (``max_solve_time_s``, 0.08 s by default) for planners built here: tests use it so that
   physical outcomes do not depend on the load of a shared CPU.
3. The plan (Frenet nodes every step_s) becomes a dense Cartesian reference: s(t), n(t) by cubic
   Hermite interpolation with the plan's own s_dot, n_dot at the nodes, then
   ``track.from_frenet`` every 10 ms; speed linear between nodes, longitudinal acceleration
   constant per interval (as planned).
4. The plant (``nearlimits.core.model.step``, float64, 1 ms, adaptive RK4 sub-steps) and the
   low-level controller (``core.tracking``, every 1 ms) run one period inside one jitted
   ``lax.scan``: Python runs once per replan.

Metrics (definitions):
- lateral error: signed distance (left positive) from the plant's CoM to the currently executed
  plan's path (the dense polyline above), every 1 ms; RMS and max over the run.
- track violations: the car's footprint is the rectangle through the outer edges of its four
  tires (x from -l_r to l_f, |y| <= half_track_m + tire_half_width_m, the planner's half-width); sampled every
  10 ms, a violation is a corner beyond a track edge; ``track_violations`` counts excursions
  (maximal runs of violating samples), ``max_track_violation_m`` the deepest one.
- collisions: the footprint rectangle intersecting an obstacle's disc; counted once per
  obstacle and contact episode.
- lateral acceleration: the plant's physical body-frame CoM acceleration a_y = v_y_dot + psi_dot v_x
  every 1 ms.
- lap time: from the start (rolling start at ``start_speed_mps``) until the CoM's arc length has
  advanced by one lap length, interpolated at 1 ms.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any, Callable, Sequence

import numpy as np

from ._errors import ParameterError, check_number
from .tracking import LOG_FIELDS, Reference, TrackingGains, braking_capability, run_period, understeer_gradient
from .model import IPSI, IVX, IVY, IX, IY, IYAW, IROLL, STATE_SIZE, V_STOP_MPS
from .planners.base import Obstacle, Plan, PlannerState
from .vehicle import GRAVITY_MPS2, VehicleParams, berline

DT_S = 1e-3
"""Plant and controller step, s."""
REF_DT_S = 0.01
"""Spacing of the dense reference built from each plan, s."""
CHECK_EVERY_STEPS = 10
"""Track-limit and collision checks every 10 ms."""


@dataclasses.dataclass(frozen=True)
class DriveResult:
    """Outcome of :func:`drive`: ``metrics`` (JSON-able dict) and ``replay`` (JSON-able dict)."""

    metrics: dict
    replay: dict




def _wrap_angle(a):
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def plan_reference(track, plan: Plan, ref_dt_s: float = REF_DT_S) -> tuple[Reference, np.ndarray, np.ndarray]:
    """Dense Cartesian reference of a Frenet plan; also returns the plan nodes' (X, Y)."""
    from scipy.interpolate import CubicHermiteSpline

    t = np.asarray(plan.t_s, float)
    s, n, xi = np.asarray(plan.s_m, float), np.asarray(plan.n_m, float), np.asarray(plan.xi_rad, float)
    vx, vy = np.asarray(plan.vx_mps, float), np.asarray(plan.vy_mps, float)
    kappa = np.asarray(track.curvature(s), float)
    s_dot = (vx * np.cos(xi) - vy * np.sin(xi)) / np.maximum(1.0 - n * kappa, 0.05)
    n_dot = vx * np.sin(xi) + vy * np.cos(xi)
    n_ref = int(round(t[-1] / ref_dt_s)) + 1
    tau = np.linspace(0.0, t[-1], n_ref)
    s_d = CubicHermiteSpline(t, s, s_dot)(tau)
    n_d = CubicHermiteSpline(t, n, n_dot)(tau)
    x_d, y_d = track.from_frenet(s_d, n_d)
    x_d, y_d = np.asarray(x_d, float), np.asarray(y_d, float)
    speed_nodes = np.hypot(vx, vy)
    v_d = np.interp(tau, t, speed_nodes)
    ax = np.asarray(plan.ax_mps2, float)
    idx = np.minimum(np.searchsorted(t, tau, side="right") - 1, len(ax) - 1)
    ax_d = ax[np.maximum(idx, 0)]
    # Heading and curvature from the spline's analytic-quality samples (central differences).
    dx, dy = np.gradient(x_d, ref_dt_s, edge_order=2), np.gradient(y_d, ref_dt_s, edge_order=2)
    ddx, ddy = np.gradient(dx, ref_dt_s, edge_order=2), np.gradient(dy, ref_dt_s, edge_order=2)
    sp = np.maximum(np.hypot(dx, dy), 0.5)
    heading = np.unwrap(np.arctan2(dy, dx))
    curv = (dx * ddy - dy * ddx) / sp**3
    xn, yn = track.from_frenet(s, n)
    return Reference(x_d, y_d, heading, curv, v_d, ax_d), np.asarray(xn, float), np.asarray(yn, float)


def footprint_corners(vehicle: VehicleParams, X, Y, psi) -> tuple[np.ndarray, np.ndarray]:
    """Ground (X, Y) of the footprint's 4 corners for each pose: arrays (k, 4), m."""
    hw = vehicle.half_track_m + vehicle.tire_half_width_m
    bx = np.array([vehicle.lf_m, vehicle.lf_m, -vehicle.lr_m, -vehicle.lr_m])
    by = np.array([hw, -hw, hw, -hw])
    c, s = np.cos(psi)[:, None], np.sin(psi)[:, None]
    return X[:, None] + c * bx - s * by, Y[:, None] + s * bx + c * by


def _runs(mask: np.ndarray) -> int:
    """Number of maximal runs of True in a boolean array."""
    if mask.size == 0:
        return 0
    m = mask.astype(np.int8)
    return int(m[0] + np.count_nonzero(np.diff(m) == 1))


def _collisions(vehicle: VehicleParams, X, Y, psi, obstacles_xy: Sequence[tuple[float, float, float]]) -> int:
    """Contact episodes between the footprint rectangle and each obstacle disc."""
    hw = vehicle.half_track_m + vehicle.tire_half_width_m
    count = 0
    for ox, oy, r in obstacles_xy:
        dx, dy = ox - X, oy - Y
        c, s = np.cos(psi), np.sin(psi)
        lx, ly = c * dx + s * dy, -s * dx + c * dy  # obstacle centre in the body frame
        qx = np.clip(lx, -vehicle.lr_m, vehicle.lf_m)
        qy = np.clip(ly, -hw, hw)
        hit = (lx - qx) ** 2 + (ly - qy) ** 2 < r * r
        count += _runs(hit)
    return count


def _initial_plant_state(vehicle: VehicleParams, track, s0: float, v0: float) -> np.ndarray:
    x0, y0 = track.from_frenet(s0, 0.0)
    st = np.zeros(STATE_SIZE)
    st[IX], st[IY], st[IPSI] = float(x0), float(y0), float(track.heading(s0))
    st[IVX] = v0
    st[10:14] = v0 / vehicle.wheel_radius_m
    return st


def _solver_stats(planner) -> dict:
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


def _stats_ms(values_s: Sequence[float]) -> dict:
    if not values_s:
        return {"median": 0.0, "p95": 0.0, "max": 0.0, "mean": 0.0}
    a = 1e3 * np.asarray(values_s, float)
    return {"median": float(np.median(a)), "p95": float(np.percentile(a, 95)), "max": float(a.max()), "mean": float(a.mean())}


def drive(
    track,
    planner: Any = "2di",
    vehicle: VehicleParams | None = None,
    laps: int = 1,
    obstacles: Sequence[Obstacle] = (),
    approximation=None,
    replan_hz: float = 10.0,
    max_time_s: float | None = None,
    progress: Callable[[float], None] | None = None,
    cancel: Callable[[], bool] | None = None,
    *,
    distance_m: float | None = None,
    start_s_m: float = 0.0,
    start_speed_mps: float = 10.0,
    mu: float = 1.0,
    gains: TrackingGains | None = None,
    planner_options: dict | None = None,
    wait_for_planner: bool = False,
    replay_hz: float = 20.0,
) -> DriveResult:
    """Drive ``laps`` laps (or ``distance_m`` metres from ``start_s_m``) of ``track`` in closed loop.

    ``planner``: "2di" | "kinematic" (built with :func:`nearlimits.core.planners.make_planner`,
    ``approximation`` and ``planner_options`` passed on) or any object with ``plan(state,
    obstacles) -> Plan`` and ``name``. ``progress(fraction)`` is called after each replanning period
    and ``cancel()`` checked before each: a True stops the run (``metrics['cancelled']``).
    Returns a :class:`DriveResult`; see the module docstring for the metrics' definitions.
    """
    from .track import Track

    if not isinstance(track, Track):
        raise ParameterError("track", f"must be a nearlimits.core.track.Track, got {type(track).__name__}")
    vehicle = berline() if vehicle is None else vehicle
    if not isinstance(vehicle, VehicleParams):
        raise ParameterError("vehicle", f"must be a VehicleParams, got {type(vehicle).__name__}")
    if isinstance(laps, bool) or not isinstance(laps, (int, np.integer)) or not 1 <= laps <= 50:
        raise ParameterError("laps", f"must be an integer in [1, 50], got {laps!r}")
    replan_hz = check_number("replan_hz", replan_hz, 1.0, 100.0, "Hz")
    n_steps = int(round(1.0 / (replan_hz * DT_S)))
    if abs(n_steps * DT_S * replan_hz - 1.0) > 1e-6:
        raise ParameterError("replan_hz", f"must divide 1000 Hz (the plant's 1 ms step) evenly, got {replan_hz:g}")
    period_s = n_steps * DT_S
    L = track.length_m
    if distance_m is None:
        goal_m = laps * L
    else:
        goal_m = check_number("distance_m", distance_m, 1.0, 50 * L, "m")
    start_s_m = check_number("start_s_m", start_s_m, -1e7, 1e7, "m") % L
    v0 = check_number("start_speed_mps", start_speed_mps, 1.0, 80.0, "m/s")
    mu = check_number("mu", mu, 0.05, 1.5)
    if max_time_s is None:
        max_time_s = 60.0 + goal_m / 8.0
    max_time_s = check_number("max_time_s", max_time_s, 0.1, 1e5, "s")
    replay_hz = check_number("replay_hz", replay_hz, 1.0, 1000.0, "Hz")
    replay_every = max(1, int(round(1.0 / (replay_hz * DT_S))))
    obstacles = tuple(obstacles)
    for i, ob in enumerate(obstacles):
        if not isinstance(ob, Obstacle):
            raise ParameterError(f"obstacles[{i}]", f"must be an Obstacle, got {type(ob).__name__}")
        if not (math.isfinite(ob.s_m) and math.isfinite(ob.n_m) and math.isfinite(ob.radius_m) and 0.0 < ob.radius_m <= 20.0):
            raise ParameterError(f"obstacles[{i}]", f"needs finite s_m, n_m and radius_m in (0, 20] m, got {ob}")
    gains = gains or TrackingGains()

    if isinstance(planner, str):
        from .planners import make_planner

        options = dict(planner_options or {})
        if wait_for_planner:
            # the simulation waits for each plan: no real-time budget inside the planner either,
            # so that physical outcomes do not depend on the load of the CPU
            options.setdefault("max_solve_time_s", 30.0)
        planner_obj = make_planner(planner, track, vehicle, approximation=approximation, **options)
    elif hasattr(planner, "plan"):
        planner_obj = planner
    else:
        raise ParameterError("planner", f"must be '2di', 'kinematic' or a Planner, got {planner!r}")
    planner_name = getattr(planner_obj, "name", type(planner_obj).__name__)
    if hasattr(planner_obj, "prepare"):
        # build the NLP variants these obstacles need before the clock runs (0.2-0.5 s each: built
        # on first need inside the loop, it was a missed deadline when the first obstacle came near)
        planner_obj.prepare(tuple(obstacles))

    import jax.numpy as jnp

    k_us = float(understeer_gradient(vehicle))
    brake_cap = round(float(braking_capability(vehicle, mu)), 3)
    state = _initial_plant_state(vehicle, track, start_s_m, v0)
    integral = jnp.asarray(0.0, jnp.float64)
    mu_j = jnp.asarray(mu, jnp.float64)

    s_unwrapped = start_s_m  # arc length of the CoM, laps accumulated
    s_prev_wrapped = start_s_m
    finish_t = None
    lap_marks = []  # times the CoM completed each lap
    active_ref = None
    pending = None  # (Reference stacked, ready period index, plan record)
    busy_until = 0
    solve_times: list[float] = []
    replan_log = {"t_s": [], "compute_ms": [], "success": [], "missed": []}
    n_fail = n_err = n_missed = 0
    first_error = ""
    plans_out = []
    sq_err = 0.0
    n_err_samples = 0
    max_err = 0.0
    max_ay = 0.0
    ay_samples: list[np.ndarray] = []
    rec_states, rec_controls, chk_states, rec_t, chk_s = [], [], [], [], []
    cancelled = False
    end_reason = "max_time"
    wall0 = time.perf_counter()
    k = 0
    t_now = 0.0
    ref_len = None

    def to_planner_state(st, s_guess):
        s_w, n = track.to_frenet(st[IX], st[IY], s_guess_m=s_guess)
        s_w, n = float(s_w), float(n)
        xi = float(_wrap_angle(st[IPSI] - float(track.heading(s_w))))
        return s_w, n, xi

    while True:
        if cancel is not None and cancel():
            cancelled, end_reason = True, "cancelled"
            break
        if t_now >= max_time_s - 1e-9:
            end_reason = "max_time"
            break
        s_w, n_now, xi = to_planner_state(state, s_prev_wrapped)
        ds = (s_w - s_prev_wrapped + 0.5 * L) % L - 0.5 * L
        s_unwrapped += ds
        s_prev_wrapped = s_w
        if abs(n_now) > max(float(track.width_left(s_w)), float(track.width_right(s_w))) + 15.0:
            end_reason = "left_track"
            break

        if pending is not None and pending[1] == k:
            active_ref = pending[0]
            pending = None
        if k >= busy_until:
            ps = PlannerState(s_m=s_unwrapped, n_m=n_now, xi_rad=xi, vx_mps=float(state[IVX]),
                              vy_mps=float(state[IVY]), yaw_rate_radps=float(state[IYAW]))
            t0 = time.perf_counter()
            plan = None
            try:
                plan = planner_obj.plan(ps, obstacles)
            except Exception as exc:  # a planner bug must not kill the run: counted and reported
                n_err += 1
                if not first_error:
                    first_error = f"{type(exc).__name__}: {exc}"
            compute = time.perf_counter() - t0
            solve_times.append(compute)
            missed = compute > period_s
            n_missed += int(missed)
            ok = plan is not None and bool(plan.success)
            n_fail += int(not ok)
            replan_log["t_s"].append(t_now)
            replan_log["compute_ms"].append(1e3 * compute)
            replan_log["success"].append(ok)
            replan_log["missed"].append(bool(missed))
            if plan is not None and np.all(np.isfinite(plan.s_m)) and np.all(np.isfinite(plan.n_m)):
                ref, xn, yn = plan_reference(track, plan)
                stacked = ref.stacked()
                if ref_len is None:
                    ref_len = stacked.shape[1]
                if stacked.shape[1] != ref_len:  # keep one compiled shape for the run
                    idx = np.linspace(0, stacked.shape[1] - 1, ref_len)
                    stacked = np.stack([np.interp(idx, np.arange(stacked.shape[1]), row) for row in stacked])
                periods = max(1, math.ceil(compute / period_s - 1e-9))
                start_k = k if (periods == 1 or wait_for_planner or active_ref is None) else k + periods
                plans_out.append({"t0_s": round(t_now, 6), "active_from_s": round(start_k * period_s, 6),
                                  "X": xn.tolist(), "Y": yn.tolist(), "vx": np.asarray(plan.vx_mps, float).tolist(),
                                  "success": ok})
                if start_k == k:
                    active_ref = stacked
                else:
                    pending = (stacked, start_k)
                    busy_until = start_k
        if active_ref is None:
            end_reason = "no_plan"
            break

        s_end, integral, states, controls, logs = run_period(
            vehicle, gains, k_us, jnp.asarray(state, jnp.float64), integral, jnp.asarray(active_ref), mu_j, n_steps, DT_S,
            REF_DT_S, brake_cap)
        states = np.asarray(states)
        controls = np.asarray(controls)
        logs = np.asarray(logs)
        if not (np.all(np.isfinite(states)) and np.all(np.isfinite(logs))):
            end_reason = "non_finite_state"
            break
        e = logs[:, LOG_FIELDS.index("lateral_error_m")]
        ay = logs[:, LOG_FIELDS.index("ay_mps2")]
        sq_err += float(np.sum(e * e))
        n_err_samples += e.size
        max_err = max(max_err, float(np.max(np.abs(e))))
        max_ay = max(max_ay, float(np.max(np.abs(ay))))
        ay_samples.append(ay[::10].copy())
        prev_states = np.vstack([state[None], states[:-1]])  # state at the start of each step
        rec_states.append(prev_states[::replay_every])
        rec_controls.append(controls[::replay_every])
        rec_t.append(t_now + DT_S * np.arange(0, n_steps, replay_every))
        chk_states.append(states[CHECK_EVERY_STEPS - 1::CHECK_EVERY_STEPS])
        state = states[-1].copy()
        t_now = (k + 1) * period_s
        k += 1

        # distance reached? locate the crossing inside the period at 1 ms
        s_w_end, _ = track.to_frenet(state[IX], state[IY], s_guess_m=s_prev_wrapped)
        d_end = s_unwrapped + ((float(s_w_end) - s_prev_wrapped + 0.5 * L) % L - 0.5 * L) - start_s_m
        chk_s.append(d_end)
        lap_targets = [(j + 1) * L for j in range(len(lap_marks), laps) if (j + 1) * L <= goal_m + 1e-9]
        reached = [x for x in lap_targets if d_end >= x - 1e-9]
        if reached or d_end >= goal_m - 1e-9:
            s_all, _ = track.to_frenet(states[:, IX], states[:, IY], s_guess_m=np.full(n_steps, s_prev_wrapped))
            d_all = s_unwrapped + ((np.asarray(s_all) - s_prev_wrapped + 0.5 * L) % L - 0.5 * L) - start_s_m
            t_all = t_now - period_s + DT_S * np.arange(1, n_steps + 1)

            def crossing(target):
                i = int(np.argmax(d_all >= target - 1e-9))
                if i > 0 and d_all[i] > d_all[i - 1]:
                    return float(t_all[i - 1] + DT_S * (target - d_all[i - 1]) / (d_all[i] - d_all[i - 1]))
                return float(t_all[i])

            lap_marks.extend(crossing(x) for x in reached)
            if d_end >= goal_m - 1e-9:
                finish_t = crossing(goal_m)
        if progress is not None:
            progress(min(1.0, max(0.0, d_end / goal_m)))
        if finish_t is not None:
            end_reason = "completed"
            break
        if state[IVX] < max(1.0, 2 * V_STOP_MPS):
            end_reason = "stalled"
            break

    wall = time.perf_counter() - wall0
    # ---- post-processing --------------------------------------------------------------------
    S = np.concatenate(rec_states) if rec_states else np.zeros((0, STATE_SIZE))
    U = np.concatenate(rec_controls) if rec_controls else np.zeros((0, 3))
    T = np.concatenate(rec_t) if rec_t else np.zeros(0)
    C = np.concatenate(chk_states) if chk_states else np.zeros((0, STATE_SIZE))
    violations, max_violation = 0, 0.0
    violation_list: list[dict] = []
    collisions = 0
    if len(C):
        cx, cy = footprint_corners(vehicle, C[:, IX], C[:, IY], C[:, IPSI])
        s_c, _ = track.to_frenet(C[:, IX], C[:, IY])
        sc, nc = track.to_frenet(cx, cy, s_guess_m=np.repeat(np.asarray(s_c)[:, None], 4, axis=1))
        over = np.maximum(nc - track.width_left(sc), -track.width_right(sc) - nc)
        worst = over.max(axis=1)
        violations = _runs(worst > 0.0)
        max_violation = float(max(0.0, worst.max()))
        bad = worst > 0.0
        starts = np.flatnonzero(bad & ~np.concatenate([[False], bad[:-1]]))
        for i0 in starts:
            i1 = i0 + int(np.argmax(~bad[i0:])) if not bad[i0:].all() else len(bad)
            violation_list.append({"t_s": float((CHECK_EVERY_STEPS * (i0 + 1)) * DT_S), "s_m": float(np.asarray(s_c)[i0]),
                                   "depth_m": float(worst[i0:i1].max()), "duration_s": float((i1 - i0) * CHECK_EVERY_STEPS * DT_S)})
        obs_xy = []
        for ob in obstacles:
            ox, oy = track.from_frenet(ob.s_m, ob.n_m)
            obs_xy.append((float(ox), float(oy), ob.radius_m))
        collisions = _collisions(vehicle, C[:, IX], C[:, IY], C[:, IPSI], obs_xy)

    # at the finish time the CoM has covered exactly the goal distance
    distance = float(goal_m) if finish_t is not None else (float(chk_s[-1]) if chk_s else 0.0)
    sim_time = float(finish_t if finish_t is not None else t_now)
    completed = finish_t is not None
    speed = np.hypot(S[:, IVX], S[:, IVY]) if len(S) else np.zeros(0)
    if len(S):
        s_rec, _ = track.to_frenet(S[:, IX], S[:, IY])
        s_rec = np.asarray(s_rec)
        # unwrap along the run
        s_rel = np.unwrap((s_rec - start_s_m) * (2 * np.pi / L)) * (L / (2 * np.pi))
    else:
        s_rel = np.zeros(0)
    kappa_grid = np.abs(np.asarray(track.kappa_1pm, float))
    v1g = np.minimum(np.sqrt(GRAVITY_MPS2 / np.maximum(kappa_grid, 1e-9)), 100.0)
    ay_all = np.concatenate(ay_samples) if ay_samples else np.zeros(1)
    lap_time = lap_marks[0] if lap_marks else None
    metrics = {
        "planner": planner_name,
        "track": track.name,
        "laps": int(laps) if distance_m is None else None,
        "goal_distance_m": float(goal_m),
        "start_s_m": float(start_s_m),
        "distance_m": distance,
        "completed": bool(completed),
        "cancelled": bool(cancelled),
        "end_reason": end_reason,
        "lap_time_s": lap_time,
        "lap_times_s": [float(b - a) for a, b in zip([0.0] + lap_marks[:-1], lap_marks)],
        "sim_time_s": sim_time,
        "wall_time_s": float(wall),
        "sim_speed_ratio": float(sim_time / wall) if wall > 0 else 0.0,
        "average_speed_mps": float(distance / sim_time) if sim_time > 0 else 0.0,
        "max_speed_mps": float(speed.max()) if speed.size else 0.0,
        "track_violations": int(violations),
        "max_track_violation_m": max_violation,
        "violation_events": violation_list[:100],
        "collisions": int(collisions),
        "obstacles": len(obstacles),
        "replans": len(solve_times),
        "solver_failures": int(n_fail),
        "solver_stats": _solver_stats(planner_obj),
        "planner_errors": int(n_err),
        "first_planner_error": first_error,
        "missed_deadlines": int(n_missed),
        "deadline_ms": 1e3 * period_s,
        "solve_time_ms": _stats_ms(solve_times),
        "rms_lateral_error_m": float(math.sqrt(sq_err / n_err_samples)) if n_err_samples else 0.0,
        "max_lateral_error_m": float(max_err),
        "max_lateral_accel_mps2": float(max_ay),
        "max_lateral_accel_g": float(max_ay / GRAVITY_MPS2),
        "p99_lateral_accel_mps2": float(np.percentile(np.abs(ay_all), 99)),
        "replan_hz": replan_hz,
        "wait_for_planner": bool(wait_for_planner),
        "speed_profile": {"s_m": s_rel.tolist(), "v_mps": speed.tolist(),
                          "track_s_m": np.asarray(track.s_m, float).tolist(), "v_1g_mps": v1g.tolist()},
        "compute_time": replan_log,
    }
    replay = {
        "track": track.name,
        "planner": planner_name,
        "dt_s": DT_S * replay_every,
        "t_s": T.tolist(),
        "X": S[:, IX].tolist(), "Y": S[:, IY].tolist(), "psi": S[:, IPSI].tolist(),
        "vx": S[:, IVX].tolist(), "vy": S[:, IVY].tolist(), "yaw_rate": S[:, IYAW].tolist(),
        "roll": S[:, IROLL].tolist(),
        "steer_rad": U[:, 2].tolist(), "torque_front_nm": U[:, 0].tolist(), "torque_rear_nm": U[:, 1].tolist(),
        "plans": plans_out,
        "obstacles": [dict(dataclasses.asdict(ob), **dict(zip(("X", "Y"), map(float, track.from_frenet(ob.s_m, ob.n_m)))))
                      for ob in obstacles],
        "units": {"t_s": "s", "X": "m", "Y": "m", "psi": "rad", "vx": "m/s", "vy": "m/s", "yaw_rate": "rad/s",
                  "roll": "rad", "steer_rad": "rad", "torque_front_nm": "N m per front wheel",
                  "torque_rear_nm": "N m per rear wheel"},
    }
    return DriveResult(metrics=metrics, replay=replay)


__all__ = ["drive", "DriveResult", "plan_reference", "footprint_corners", "DT_S"]
