"""Drive a trajectory: the 9-DoF plant follows it with the tracking controller, no planner.

The whole trajectory is the reference; nothing is replanned. It is resampled uniformly in its own
time every REF_DT_S (positions by cubic Hermite interpolation in arc length with the path's
heading as the slope; heading, curvature, speed and acceleration linearly), and each period of
PERIOD_STEPS x 1 ms the controller (``core.tracking.run_period``, one jitted ``lax.scan``: Python
runs once per period) sees a fixed-length window of it from WINDOW_BEHIND_S behind the car to
WINDOW_AHEAD_S ahead. The window keeps one compiled shape whatever the trajectory's length, lets a
closed trajectory wrap round (it is laid out twice) and keeps the projection local where a circuit
crosses itself. An open trajectory is extended straight at its last speed so the controller has a
reference to its end. The car starts on the first point, on the path's heading, at the planned
speed (at least 2 m/s), wheels rolling; the run ends when its CoM passes the last point (one lap
when closed), leaves the path by more than LOST_M, stalls, or runs out of time.

Recorded every 10 ms and then read at each trajectory point (where the CoM passes its arc
length): achieved speed against planned, lateral error (signed distance CoM to the path, left
positive), heading error (yaw minus path heading), side-slip atan(v_y / v_x), each axle's slip
angle and slip ratio against the tire's peak at the wheel's load (worst wheel of the axle; the
pure-slip peaks of ``core.tire.magic_formula_forces``), and the usage of the approximation the car
actually reached (its physical body-frame a_x, a_y and yaw acceleration, same gauge as the fast
check). The car **could not follow** at a point where |lateral error| > ``lateral_limit_m`` (1 m)
or its speed is off the plan by more than ``speed_tolerance`` (10 %) of the planned speed, either way. The tracking controller lowers
planned speeds the plant cannot hold in a steady turn (``TrackingGains.lateral_capability_mps2``)
and brakes at the plant's own capability: a plan that asks too much shows as a speed deficit.
With a track, the footprint (the rectangle through the tires' outer edges) is checked against the
edges every 10 ms, as the closed loop does.
"""

from __future__ import annotations

import dataclasses
import functools
import time

import jax.numpy as jnp
import numpy as np
from scipy.interpolate import CubicHermiteSpline

from ._errors import ParameterError, check_number
from .approximation import ConvexApproximation
from .model import IPSI, IVX, IVY, IX, IY, IYAW, STATE_SIZE, wheel_forces
from .tire import magic_formula_forces
from .trajectory_check import Trajectory, run_indices, runs_over, usage_matrix
from .tracking import LOG_FIELDS, Reference, TrackingGains, braking_capability, run_period, understeer_gradient
from .vehicle import VehicleParams

DT_S = 1e-3
"""Plant and controller step, s."""
PERIOD_STEPS = 100
"""Steps per jitted period (0.1 s)."""
REF_DT_S = 0.01
"""Time spacing of the resampled reference, s."""
RECORD_EVERY = 10
"""Steps between recorded samples (10 ms)."""
WINDOW_BEHIND_S = 1.0
"""Reference kept behind the car, s of plan time."""
WINDOW_AHEAD_S = 8.0
"""Reference shown ahead of the car, s of plan time (the controller's braking look-ahead)."""
LOST_M = 15.0
"""Lateral error at which the run stops: the car has left the path, m."""
START_SPEED_MIN_MPS = 2.0
"""Lowest start speed, m/s (the 9-DoF model needs a rolling car)."""
FOLLOW_GAINS = TrackingGains(omega_n_radps=2.4)
"""The tracking controller's gains here: its lateral loop stiffer than the closed loop's 1.6 rad/s,
which relies on a new plan from the measured state every 0.1 s. Following one fixed reference,
nothing resets the error: on Spielberg's QSS centreline (0.85 of the approximation) 1.6 rad/s left
1.89 m (RMS 0.32 m) under braking at 56 m/s, 2.4 rad/s 0.87 m (RMS 0.17 m); docs/checking.md.
2.4 rad/s stays well below the yaw and tire modes (2-3 Hz at speed)."""


@dataclasses.dataclass(frozen=True, eq=False)
class DriveCheck:
    """The plant's run along a trajectory; per-point arrays have one entry per trajectory point
    (NaN beyond the point the car reached)."""

    summary: dict
    """JSON-ready facts: end_reason, completed, driven and planned time, time lost, maxima, wall time."""
    v_achieved_mps: np.ndarray
    lateral_error_m: np.ndarray
    heading_error_rad: np.ndarray
    side_slip_rad: np.ndarray
    slip_angle_ratio: np.ndarray
    """(n, 2) front, rear: |slip angle| / peak slip angle of the worst wheel of the axle."""
    slip_ratio_ratio: np.ndarray
    """(n, 2) front, rear: |slip ratio| / peak slip ratio of the worst wheel of the axle."""
    usage_reached: np.ndarray
    """Worst usage of the approximation by the accelerations the car reached."""
    t_achieved_s: np.ndarray
    """Time the CoM passed each point, s."""
    not_followed: np.ndarray
    """Boolean: the car could not follow here (see the module doc)."""
    segments: list
    """Pieces not followed: start/end s (m), length, share of the lap, worst lateral and speed errors."""
    track_events: list
    """Footprint beyond a track edge: s (m along the trajectory), depth (m), duration (s)."""


@functools.lru_cache(maxsize=8)
def peak_slips(vehicle: VehicleParams, mu: float):
    """(load grid N, peak slip angle rad, peak slip ratio) of the tire's pure-slip force curves."""
    fz = np.linspace(200.0, 3.0 * max(vehicle.static_wheel_loads_n), 24)
    alpha = np.radians(np.linspace(0.05, 25.0, 500))
    kap = np.linspace(0.002, 0.6, 300)
    a_peak, k_peak = [], []
    for load in fz:
        _, fy = magic_formula_forces(jnp.zeros_like(alpha), jnp.asarray(alpha), jnp.full_like(alpha, load), mu,
                                     vehicle.tire)
        fx, _ = magic_formula_forces(jnp.asarray(kap), jnp.zeros_like(kap), jnp.full_like(kap, load), mu, vehicle.tire)
        a_peak.append(alpha[int(np.argmax(np.abs(np.asarray(fy))))])
        k_peak.append(kap[int(np.argmax(np.abs(np.asarray(fx))))])
    return fz, np.asarray(a_peak), np.asarray(k_peak)


def time_reference(traj: Trajectory) -> dict:
    """The trajectory resampled every REF_DT_S of its own time (laid out twice when closed, extended
    straight when open), as arrays: t, s, x, y, heading (unwrapped), kappa, v, ax."""
    s, t, psi = traj.s_m, traj.t_s, np.unwrap(traj.psi_rad)
    cols = [traj.x_m, traj.y_m, psi, traj.kappa_1pm, traj.v_mps, traj.ax_mps2]
    if traj.closed:
        L, T = traj.length_m, traj.duration_s
        total_turn = psi[-1] - psi[0] + float(_wrap(psi[0] - psi[-1]))  # one lap's heading change, ~ +-2 pi
        s = np.concatenate([s, s + L, [2 * L]])
        t = np.concatenate([t, t + T, [2 * T]])
        x = np.concatenate([cols[0], cols[0], cols[0][:1]])
        y = np.concatenate([cols[1], cols[1], cols[1][:1]])
        h = np.concatenate([psi, psi + total_turn, psi[:1] + 2 * total_turn])
        rest = [np.concatenate([c, c, c[:1]]) for c in cols[3:]]
        t_end = 2 * T
    else:
        tail = WINDOW_AHEAD_S + 2.0
        extra = max(traj.v_mps[-1], START_SPEED_MIN_MPS) * tail
        s = np.append(s, s[-1] + extra)
        t = np.append(t, t[-1] + tail)
        x = np.append(cols[0], cols[0][-1] + extra * np.cos(psi[-1]))
        y = np.append(cols[1], cols[1][-1] + extra * np.sin(psi[-1]))
        h = np.append(psi, psi[-1])
        rest = [np.append(cols[3], 0.0), np.append(cols[4], max(cols[4][-1], START_SPEED_MIN_MPS)), np.append(cols[5], 0.0)]
        t_end = t[-1]
    tau = np.arange(0.0, t_end, REF_DT_S)
    s_tau = np.interp(tau, t, s)
    fx = CubicHermiteSpline(s, x, np.cos(h))
    fy = CubicHermiteSpline(s, y, np.sin(h))
    out = {"t": tau, "s": s_tau, "x": fx(s_tau), "y": fy(s_tau), "heading": np.interp(s_tau, s, h)}
    for name, c in zip(("kappa", "v", "ax"), rest):
        out[name] = np.interp(s_tau, s, c)
    return out


def _project(ref: dict, lo: int, hi: int, X, Y):
    """Foot of each point (X, Y) on the reference polyline between indices lo and hi: (index k,
    fraction lam, signed lateral offset e (left positive), path heading there)."""
    rx, ry = ref["x"][lo:hi], ref["y"][lo:hi]
    d2 = (rx[None, :] - X[:, None]) ** 2 + (ry[None, :] - Y[:, None]) ** 2
    i = np.argmin(d2, axis=1)
    nxt = np.minimum(i + 1, rx.size - 1)
    ahead = (X - rx[i]) * (rx[nxt] - rx[i]) + (Y - ry[i]) * (ry[nxt] - ry[i])
    k = np.clip(np.where(ahead >= 0.0, i, i - 1), 0, rx.size - 2)
    sx, sy = rx[k + 1] - rx[k], ry[k + 1] - ry[k]
    lam = np.clip(((X - rx[k]) * sx + (Y - ry[k]) * sy) / np.maximum(sx * sx + sy * sy, 1e-12), 0.0, 1.0)
    px, py = rx[k] + lam * sx, ry[k] + lam * sy
    hd = np.arctan2(sy, sx)
    e = -(X - px) * np.sin(hd) + (Y - py) * np.cos(hd)
    return k + lo, lam, e, hd


def _wrap(a):
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def _start_state(vehicle: VehicleParams, traj: Trajectory) -> np.ndarray:
    st = np.zeros(STATE_SIZE)
    v0 = max(float(traj.v_mps[0]), START_SPEED_MIN_MPS)
    st[IX], st[IY], st[IPSI], st[IVX] = traj.x_m[0], traj.y_m[0], traj.psi_rad[0], v0
    st[IYAW] = v0 * traj.kappa_1pm[0]
    st[10:14] = v0 / vehicle.wheel_radius_m
    return st


def _simulate(traj: Trajectory, vehicle: VehicleParams, mu: float, gains: TrackingGains, max_time_s: float,
              cancel=None, progress=None) -> dict:
    """Run the plant along the trajectory; returns the 10 ms record (states, controls, logs, s, e, heading)."""
    ref = time_reference(traj)
    n_ref = ref["t"].size
    behind, width = int(WINDOW_BEHIND_S / REF_DT_S), int((WINDOW_BEHIND_S + WINDOW_AHEAD_S) / REF_DT_S)
    width = min(width, n_ref)
    goal = traj.length_m if traj.closed else float(traj.s_m[-1])
    k_us = float(understeer_gradient(vehicle))
    brake_cap = round(float(braking_capability(vehicle, mu)), 3)
    state = _start_state(vehicle, traj)
    integral = jnp.asarray(0.0, jnp.float64)
    mu_j = jnp.asarray(mu, jnp.float64)
    k_car, t_now = 0, 0.0
    rec = {"states": [], "controls": [], "logs": [], "s": [], "e": [], "heading": [], "t": []}
    end_reason = "max_time"
    while True:
        if cancel is not None and cancel():
            end_reason = "cancelled"
            break
        if t_now >= max_time_s:
            break
        lo = int(np.clip(k_car - behind, 0, n_ref - width))
        window = Reference(*(ref[f][lo:lo + width] for f in ("x", "y", "heading", "kappa", "v", "ax"))).stacked()
        _, integral, states, controls, logs = run_period(
            vehicle, gains, k_us, jnp.asarray(state, jnp.float64), integral, jnp.asarray(window), mu_j, PERIOD_STEPS,
            DT_S, REF_DT_S, brake_cap)
        states, controls, logs = np.asarray(states), np.asarray(controls), np.asarray(logs)
        if not (np.all(np.isfinite(states)) and np.all(np.isfinite(logs))):
            end_reason = "non_finite_state"
            break
        pick = slice(RECORD_EVERY - 1, None, RECORD_EVERY)
        S = states[pick]
        k, lam, e, hd = _project(ref, lo, lo + width, S[:, IX], S[:, IY])
        s_now = ref["s"][k] + lam * (ref["s"][np.minimum(k + 1, n_ref - 1)] - ref["s"][k])
        for key, val in (("states", S), ("controls", controls[pick]), ("logs", logs[pick]), ("s", s_now), ("e", e),
                         ("heading", hd), ("t", t_now + DT_S * np.arange(RECORD_EVERY, PERIOD_STEPS + 1, RECORD_EVERY))):
            rec[key].append(val)
        state = states[-1].copy()
        t_now += PERIOD_STEPS * DT_S
        k_car = int(k[-1])
        if progress is not None:
            progress(float(np.clip(s_now[-1] / goal, 0.0, 1.0)))
        if s_now[-1] >= goal:
            end_reason = "completed"
            break
        if np.max(np.abs(e)) > LOST_M:
            end_reason = "lost"
            break
        if state[IVX] < 1.0:
            end_reason = "stalled"
            break
    out = {key: np.concatenate(val) if val else np.zeros((0,)) for key, val in rec.items()}
    out.update(end_reason=end_reason, goal_m=goal)
    return out


def _axle_ratios(vehicle: VehicleParams, mu: float, states, controls):
    """(n, 2) slip angle and (n, 2) slip ratio of the worst wheel of each axle over its peak."""
    w = wheel_forces(vehicle, jnp.asarray(states), jnp.asarray(controls), mu)
    fz_grid, a_peak, k_peak = peak_slips(vehicle, float(mu))
    fz = np.asarray(w["fz"])
    ra = np.abs(np.asarray(w["alpha"])) / np.interp(fz, fz_grid, a_peak)
    rk = np.abs(np.asarray(w["kappa"])) / np.interp(fz, fz_grid, k_peak)
    return (np.column_stack([ra[:, :2].max(axis=1), ra[:, 2:].max(axis=1)]),
            np.column_stack([rk[:, :2].max(axis=1), rk[:, 2:].max(axis=1)]))


def _footprint_events(vehicle: VehicleParams, track, rec: dict) -> list[dict]:
    """Excursions of the footprint beyond the track's edges (maximal runs of 10 ms samples)."""
    S = rec["states"]
    if track is None or len(S) == 0:
        return []
    hw = vehicle.half_track_m + vehicle.tire_half_width_m
    bx = np.array([vehicle.lf_m, vehicle.lf_m, -vehicle.lr_m, -vehicle.lr_m])
    by = np.array([hw, -hw, hw, -hw])
    c, s = np.cos(S[:, IPSI])[:, None], np.sin(S[:, IPSI])[:, None]
    cx, cy = S[:, IX][:, None] + c * bx - s * by, S[:, IY][:, None] + s * bx + c * by
    s_c, _ = track.to_frenet(S[:, IX], S[:, IY])
    sc, nc = track.to_frenet(cx, cy, s_guess_m=np.repeat(np.asarray(s_c)[:, None], 4, axis=1))
    worst = np.max(np.maximum(nc - track.width_left(sc), -track.width_right(sc) - nc), axis=1)
    events = []
    for first, last in runs_over(worst > 0.0, False):
        events.append({"s_m": float(rec["s"][first]), "t_s": float(rec["t"][first]),
                       "depth_m": float(worst[first:last + 1].max()),
                       "duration_s": float((last - first + 1) * RECORD_EVERY * DT_S)})
    return events


def _at_points(traj: Trajectory, rec: dict, values: np.ndarray) -> np.ndarray:
    """Recorded values (m, ...) read where the CoM passed each trajectory point (NaN beyond the reach)."""
    s = np.maximum.accumulate(rec["s"])
    v = np.asarray(values, dtype=float)
    flat = v.reshape(len(s), -1)
    out = np.column_stack([np.interp(traj.s_m, s, col, right=np.nan) for col in flat.T])
    out[traj.s_m > s[-1]] = np.nan
    return out.reshape((len(traj),) + v.shape[1:])


def _not_followed_segments(traj: Trajectory, bad, e, speed_err) -> list[dict]:
    w = traj.point_length_m
    out = []
    for first, last in runs_over(bad, False):
        idx = run_indices(first, last, len(traj))
        length = float(np.sum(w[idx]))
        reached = bool(np.all(np.isfinite(e[idx])))
        out.append({"start_s_m": float(traj.s_m[first]), "end_s_m": float(traj.s_m[last]), "length_m": length,
                    "share": length / traj.length_m, "reached": reached,
                    "max_lateral_error_m": float(np.nanmax(np.abs(e[idx]))) if np.isfinite(e[idx]).any() else None,
                    "max_speed_error": float(np.nanmax(np.abs(speed_err[idx]))) if np.isfinite(speed_err[idx]).any()
                    else None})
    return out


def _summary(traj: Trajectory, rec: dict, wall: float, record: dict, share_bad: float, events, track) -> dict:
    completed = rec["end_reason"] == "completed"
    driven = float(np.interp(rec["goal_m"], np.maximum.accumulate(rec["s"]), rec["t"])) if completed else None
    return {
        "end_reason": rec["end_reason"], "completed": completed,
        "distance_m": float(min(np.max(rec["s"]), rec["goal_m"])), "goal_m": float(rec["goal_m"]),
        "planned_time_s": float(traj.duration_s), "driven_time_s": driven,
        "time_lost_s": None if driven is None else driven - float(traj.duration_s),
        "sim_time_s": float(rec["t"][-1]), "wall_time_s": float(wall),
        "real_time_factor": float(rec["t"][-1] / wall) if wall > 0 else None,
        "max_lateral_error_m": float(np.max(np.abs(rec["e"]))),
        "rms_lateral_error_m": float(np.sqrt(np.mean(rec["e"] ** 2))),
        "max_heading_error_rad": float(np.max(np.abs(record["heading_error"]))),
        "max_side_slip_rad": float(np.max(np.abs(record["side_slip"]))),
        "max_slip_angle_ratio": [float(x) for x in record["slip_angle"].max(axis=0)],
        "max_slip_ratio_ratio": [float(x) for x in record["slip_ratio"].max(axis=0)],
        "max_usage_reached": float(np.max(record["usage"])),
        "not_followed_share": share_bad,
        "left_track": bool(events) if track is not None else None,
        "max_track_violation_m": max((ev["depth_m"] for ev in events), default=0.0) if track is not None else None,
    }


def drive_trajectory(traj: Trajectory, vehicle: VehicleParams, approximation: ConvexApproximation, mu: float = 1.0,
                     track=None, gains: TrackingGains | None = None, lateral_limit_m: float = 1.0,
                     speed_tolerance: float = 0.10, max_time_s: float | None = None, cancel=None,
                     progress=None) -> DriveCheck:
    """Drive ``traj`` with the 9-DoF plant and the tracking controller (``FOLLOW_GAINS`` unless
    ``gains``); see the module doc. ``track``: a ``core.track.Track`` for the footprint check."""
    if not isinstance(traj, Trajectory):
        raise ParameterError("trajectory", f"must be a Trajectory, got {type(traj).__name__}")
    if not isinstance(vehicle, VehicleParams):
        raise ParameterError("vehicle", f"must be a VehicleParams, got {type(vehicle).__name__}")
    mu = check_number("mu", mu, 0.05, 1.5)
    lateral_limit_m = check_number("lateral_limit_m", lateral_limit_m, 0.01, 10.0, "m")
    speed_tolerance = check_number("speed_tolerance", speed_tolerance, 0.0, 1.0)
    max_time_s = check_number("max_time_s", 2.0 * traj.duration_s + 20.0 if max_time_s is None else max_time_s,
                              0.1, 1e5, "s")
    approx = approximation.at_friction(mu)
    wall0 = time.perf_counter()
    rec = _simulate(traj, vehicle, mu, gains or FOLLOW_GAINS, max_time_s, cancel, progress)
    wall = time.perf_counter() - wall0
    S, U, logs = rec["states"], rec["controls"], rec["logs"]
    if len(S) == 0:
        raise ParameterError("trajectory", f"the car could not start ({rec['end_reason']})")
    yaw_acc = np.gradient(S[:, IYAW], RECORD_EVERY * DT_S)
    acc = np.column_stack([logs[:, LOG_FIELDS.index("ax_mps2")], logs[:, LOG_FIELDS.index("ay_mps2")], yaw_acc])
    slip_a, slip_k = _axle_ratios(vehicle, mu, S, U)
    record = {"speed": np.hypot(S[:, IVX], S[:, IVY]), "heading_error": _wrap(S[:, IPSI] - rec["heading"]),
              "side_slip": np.arctan2(S[:, IVY], np.maximum(S[:, IVX], 0.1)), "slip_angle": slip_a,
              "slip_ratio": slip_k,
              "usage": usage_matrix(acc, S[:, IVX], approx, float(braking_capability(vehicle, mu)), vehicle).max(axis=1)}
    per = _at_points(traj, rec, np.column_stack([record["speed"], rec["e"], record["heading_error"],
                                                 record["side_slip"], slip_a, slip_k, record["usage"], rec["t"]]))
    v_a, e = per[:, 0], per[:, 1]
    speed_err = (v_a - traj.v_mps) / np.maximum(traj.v_mps, 1.0)
    with np.errstate(invalid="ignore"):
        bad = (np.abs(e) > lateral_limit_m) | (np.abs(speed_err) > speed_tolerance) | np.isnan(e)
    events = _footprint_events(vehicle, track, rec)
    summary = _summary(traj, rec, wall, record, float(np.sum(traj.point_length_m[bad]) / traj.length_m), events, track)
    summary.update(lateral_limit_m=lateral_limit_m, speed_tolerance=speed_tolerance,
                   max_speed_error=float(np.nanmax(np.abs(speed_err))) if np.isfinite(speed_err).any() else None)
    return DriveCheck(summary=summary, v_achieved_mps=v_a, lateral_error_m=e, heading_error_rad=per[:, 2],
                      side_slip_rad=per[:, 3], slip_angle_ratio=per[:, 4:6], slip_ratio_ratio=per[:, 6:8],
                      usage_reached=per[:, 8], t_achieved_s=per[:, 9], not_followed=bad,
                      segments=_not_followed_segments(traj, bad, e, speed_err), track_events=events)


__all__ = ["DriveCheck", "drive_trajectory", "time_reference", "peak_slips", "DT_S", "PERIOD_STEPS", "REF_DT_S",
           "WINDOW_AHEAD_S", "WINDOW_BEHIND_S", "LOST_M", "FOLLOW_GAINS"]
