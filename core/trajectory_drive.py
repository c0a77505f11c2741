"""Drive a trajectory: the 9-DoF plant follows it with the tracking controller, no planner
(the run itself: :mod:`core.trajectory_follow`).

Recorded every 10 ms and then read at each trajectory point (where the CoM passes its arc
length): achieved speed against planned, lateral error (signed distance CoM to the path, left
positive), heading error (yaw minus path heading), side-slip atan(v_y / v_x), each axle's slip
angle and slip ratio against the tire's peak at the wheel's load (worst wheel of the axle; the
pure-slip peaks of ``core.tire.magic_formula_forces``), and the usage of the approximation the car
actually reached (its physical body-frame a_x, a_y and yaw acceleration, same gauge as the fast
check). The car **could not follow** at a point where |lateral error| > ``lateral_limit_m`` (1 m)
or its speed is off the plan, either way, by more than ``speed_tolerance`` (10 %) of the planned speed
or of SPEED_FLOOR_MPS, whichever is larger (so at least 1 m/s: at a hairpin's 7 m/s apex a car
0.8 m/s late through a V-shaped speed minimum is following). The tracking controller lowers
planned speeds the plant cannot hold in a steady turn (``TrackingGains.lateral_capability_mps2``)
and brakes at the plant's own capability: a plan that asks too much shows as a speed deficit.
With a track, the footprint (the rectangle through the tires' outer edges) is checked against the
edges every 10 ms, as the closed loop does.
"""

from __future__ import annotations

import dataclasses
import functools
import time

import numpy as np

from ._compiled_eval import pure_slip_forces, wheel_forces_of
from ._errors import ParameterError, check_mu, check_number
from .approximation import ConvexApproximation
from .model import IPSI, IVX, IVY, IX, IY, IYAW
from .tracking import TrackingGains, braking_capability
from .tracking_period import LOG_FIELDS
from .trajectory_check import usage_matrix
from .trajectory_follow import (
    DT_S,
    FOLLOW_GAINS,
    LOST_M,
    PERIOD_STEPS,
    RECORD_EVERY,
    REF_DT_S,
    SPEED_FLOOR_MPS,
    WINDOW_AHEAD_S,
    WINDOW_BEHIND_S,
    simulate,
    time_reference,
    wrap_angle,
)
from .trajectory_path import Trajectory, run_indices, runs_over
from .vehicle import VehicleParams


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
    # Every load's two curves in one evaluation: rows of (kappa, alpha, load), lateral then longitudinal.
    loads = np.repeat(fz, alpha.size + kap.size)
    kappa_all = np.tile(np.r_[np.zeros_like(alpha), kap], fz.size)
    alpha_all = np.tile(np.r_[alpha, np.zeros_like(kap)], fz.size)
    fx, fy = pure_slip_forces(vehicle.tire, kappa_all, alpha_all, loads, mu)
    fy = np.abs(fy).reshape(fz.size, -1)[:, : alpha.size]
    fx = np.abs(fx).reshape(fz.size, -1)[:, alpha.size :]
    return fz, alpha[np.argmax(fy, axis=1)], kap[np.argmax(fx, axis=1)]


def _axle_ratios(vehicle: VehicleParams, mu: float, states, controls):
    """(n, 2) slip angle and (n, 2) slip ratio of the worst wheel of each axle over its peak."""
    w = wheel_forces_of(vehicle, states, controls, mu)
    fz_grid, a_peak, k_peak = peak_slips(vehicle, float(mu))
    fz = w["fz"]
    ra = np.abs(w["alpha"]) / np.interp(fz, fz_grid, a_peak)
    rk = np.abs(w["kappa"]) / np.interp(fz, fz_grid, k_peak)
    return (
        np.column_stack([ra[:, :2].max(axis=1), ra[:, 2:].max(axis=1)]),
        np.column_stack([rk[:, :2].max(axis=1), rk[:, 2:].max(axis=1)]),
    )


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
        events.append(
            {
                "s_m": float(rec["s"][first]),
                "t_s": float(rec["t"][first]),
                "depth_m": float(worst[first : last + 1].max()),
                "duration_s": float((last - first + 1) * RECORD_EVERY * DT_S),
            }
        )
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
        out.append(
            {
                "start_s_m": float(traj.s_m[first]),
                "end_s_m": float(traj.s_m[last]),
                "length_m": length,
                "share": length / traj.length_m,
                "reached": reached,
                "max_lateral_error_m": float(np.nanmax(np.abs(e[idx]))) if np.isfinite(e[idx]).any() else None,
                "max_speed_error": float(np.nanmax(np.abs(speed_err[idx])))
                if np.isfinite(speed_err[idx]).any()
                else None,
            }
        )
    return out


def _summary(traj: Trajectory, rec: dict, wall: float, record: dict, share_bad: float, events, track) -> dict:
    completed = rec["end_reason"] == "completed"
    driven = float(np.interp(rec["goal_m"], np.maximum.accumulate(rec["s"]), rec["t"])) if completed else None
    return {
        "end_reason": rec["end_reason"],
        "completed": completed,
        "distance_m": float(min(np.max(rec["s"]), rec["goal_m"])),
        "goal_m": float(rec["goal_m"]),
        "planned_time_s": float(traj.duration_s),
        "driven_time_s": driven,
        "time_lost_s": None if driven is None else driven - float(traj.duration_s),
        "sim_time_s": float(rec["t"][-1]),
        "wall_time_s": float(wall),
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


def _records(vehicle: VehicleParams, mu: float, approx: ConvexApproximation, rec: dict) -> dict:
    """What is measured at each 10 ms sample of the run: speed, errors, side-slip, axle slips, usage."""
    S, U, logs = rec["states"], rec["controls"], rec["logs"]
    yaw_acc = np.gradient(S[:, IYAW], RECORD_EVERY * DT_S)
    acc = np.column_stack([logs[:, LOG_FIELDS.index("ax_mps2")], logs[:, LOG_FIELDS.index("ay_mps2")], yaw_acc])
    slip_a, slip_k = _axle_ratios(vehicle, mu, S, U)
    return {
        "speed": np.hypot(S[:, IVX], S[:, IVY]),
        "e": rec["e"],
        "t": rec["t"],
        "heading_error": wrap_angle(S[:, IPSI] - rec["heading"]),
        "side_slip": np.arctan2(S[:, IVY], np.maximum(S[:, IVX], 0.1)),
        "slip_angle": slip_a,
        "slip_ratio": slip_k,
        "usage": usage_matrix(acc, S[:, IVX], approx, float(braking_capability(vehicle, mu)), vehicle).max(axis=1),
    }


def drive_trajectory(
    traj: Trajectory,
    vehicle: VehicleParams,
    approximation: ConvexApproximation,
    mu: float = 1.0,
    track=None,
    gains: TrackingGains | None = None,
    lateral_limit_m: float = 1.0,
    speed_tolerance: float = 0.10,
    max_time_s: float | None = None,
    cancel=None,
    progress=None,
) -> DriveCheck:
    """Drive ``traj`` with the 9-DoF plant and the tracking controller (``FOLLOW_GAINS`` unless
    ``gains``); see the module doc. ``track``: a ``core.track.Track`` for the footprint check."""
    if not isinstance(traj, Trajectory):
        raise ParameterError("trajectory", f"must be a Trajectory, got {type(traj).__name__}")
    if not isinstance(vehicle, VehicleParams):
        raise ParameterError("vehicle", f"must be a VehicleParams, got {type(vehicle).__name__}")
    mu = check_mu(mu)
    lateral_limit_m = check_number("lateral_limit_m", lateral_limit_m, 0.01, 10.0, "m")
    speed_tolerance = check_number("speed_tolerance", speed_tolerance, 0.0, 1.0)
    max_time_s = check_number(
        "max_time_s", 2.0 * traj.duration_s + 20.0 if max_time_s is None else max_time_s, 0.1, 1e5, "s"
    )
    approx = approximation.at_friction(mu)
    wall0 = time.perf_counter()
    rec = simulate(traj, vehicle, mu, gains or FOLLOW_GAINS, max_time_s, cancel, progress)
    wall = time.perf_counter() - wall0
    if len(rec["states"]) == 0:
        raise ParameterError("trajectory", f"the car could not start ({rec['end_reason']})")
    record = _records(vehicle, mu, approx, rec)
    cols = ("speed", "e", "heading_error", "side_slip", "slip_angle", "slip_ratio", "usage", "t")
    per = _at_points(traj, rec, np.column_stack([record[c] for c in cols]))
    v_a, e = per[:, 0], per[:, 1]
    speed_err = (v_a - traj.v_mps) / np.maximum(traj.v_mps, SPEED_FLOOR_MPS)
    with np.errstate(invalid="ignore"):
        bad = (np.abs(e) > lateral_limit_m) | (np.abs(speed_err) > speed_tolerance) | np.isnan(e)
    events = _footprint_events(vehicle, track, rec)
    summary = _summary(traj, rec, wall, record, float(np.sum(traj.point_length_m[bad]) / traj.length_m), events, track)
    summary.update(
        lateral_limit_m=lateral_limit_m,
        speed_tolerance=speed_tolerance,
        max_speed_error=float(np.nanmax(np.abs(speed_err))) if np.isfinite(speed_err).any() else None,
    )
    return DriveCheck(
        summary=summary,
        v_achieved_mps=v_a,
        lateral_error_m=e,
        heading_error_rad=per[:, 2],
        side_slip_rad=per[:, 3],
        slip_angle_ratio=per[:, 4:6],
        slip_ratio_ratio=per[:, 6:8],
        usage_reached=per[:, 8],
        t_achieved_s=per[:, 9],
        not_followed=bad,
        segments=_not_followed_segments(traj, bad, e, speed_err),
        track_events=events,
    )


__all__ = [
    "DriveCheck",
    "drive_trajectory",
    "time_reference",
    "peak_slips",
    "DT_S",
    "PERIOD_STEPS",
    "REF_DT_S",
    "WINDOW_AHEAD_S",
    "WINDOW_BEHIND_S",
    "LOST_M",
    "FOLLOW_GAINS",
    "SPEED_FLOOR_MPS",
]
