"""Follow a trajectory: the 9-DoF plant and the tracking controller on the whole trajectory, no planner.

The whole trajectory is the reference; nothing is replanned. It is resampled uniformly in its own
time every REF_DT_S (positions by cubic Hermite interpolation in arc length with the path's
heading as the slope; heading, curvature, speed and acceleration linearly), and each period of
PERIOD_STEPS x 1 ms the controller (``core.tracking_period.run_period``, one jitted ``lax.scan``: Python
runs once per period) sees a fixed-length window of it from WINDOW_BEHIND_S behind the car to
WINDOW_AHEAD_S ahead. The window keeps one compiled shape whatever the trajectory's length, lets a
closed trajectory wrap round (it is laid out twice) and keeps the projection local where a circuit
crosses itself. An open trajectory is extended straight at its last speed so the controller has a
reference to its end. The car starts on the first point, on the path's heading, at the planned
speed (at least 2 m/s), wheels rolling; the run ends when its CoM passes the last point (one lap
when closed), leaves the path by more than LOST_M, stalls, or runs out of time.

What is measured on the run, and the verdict on following: :mod:`core.trajectory_drive`.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
from scipy.interpolate import CubicHermiteSpline

from .model import IPSI, IVX, IX, IY, IYAW, STATE_SIZE
from .tracking import Reference, TrackingGains, road_capabilities, understeer_gradient
from .tracking_period import run_period
from .trajectory_path import Trajectory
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
SPEED_FLOOR_MPS = 10.0
"""Speed errors are relative to the planned speed or this, whichever is larger, m/s."""
SPEED_CORRECTION_MPS = 2.0
"""Largest speed deficit the controller is asked to make up at once, m/s. Its longitudinal demand is
the planned a_x plus 2 (m/s^2)/(m/s) times the speed error, and its axle force caps take the load
transfer of that demand: a car 12 m/s behind a plan asked ~26 m/s^2, the estimated front load fell
to nothing and the front-driven berline got no drive at all (it cruised at 33 m/s for 200 m of a
straight, Spielberg race line at 0.85 of the limits, s = 3200 m). In the closed loop every plan
starts from the measured speed, so the error stays small; here the plan ahead is lowered by the
deficit beyond this (the achieved speed is still compared with the original plan)."""
FOLLOW_GAINS = TrackingGains(omega_n_radps=2.4)
"""The tracking controller's gains here: its lateral loop stiffer than the closed loop's 1.6 rad/s,
which relies on a new plan from the measured state every 0.1 s. Following one fixed reference,
nothing resets the error: on Spielberg's QSS centreline (0.85 of the approximation) 1.6 rad/s left
1.89 m (RMS 0.32 m) under braking at 56 m/s, 2.4 rad/s 0.87 m (RMS 0.17 m); docs/checking.md.
2.4 rad/s stays well below the yaw and tire modes (2-3 Hz at speed)."""


def time_reference(traj: Trajectory) -> dict:
    """The trajectory resampled every REF_DT_S of its own time (laid out twice when closed, extended
    straight when open), as arrays: t, s, x, y, heading (unwrapped), kappa, v, ax."""
    s, t, psi = traj.s_m, traj.t_s, np.unwrap(traj.psi_rad)
    cols = [traj.x_m, traj.y_m, psi, traj.kappa_1pm, traj.v_mps, traj.ax_mps2]
    if traj.closed:
        L, T = traj.length_m, traj.duration_s
        total_turn = psi[-1] - psi[0] + float(wrap_angle(psi[0] - psi[-1]))  # one lap's heading change, ~ +-2 pi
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
        rest = [
            np.append(cols[3], 0.0),
            np.append(cols[4], max(cols[4][-1], START_SPEED_MIN_MPS)),
            np.append(cols[5], 0.0),
        ]
        t_end = t[-1]
    tau = np.arange(0.0, t_end, REF_DT_S)
    s_tau = np.interp(tau, t, s)
    fx = CubicHermiteSpline(s, x, np.cos(h))
    fy = CubicHermiteSpline(s, y, np.sin(h))
    out = {"t": tau, "s": s_tau, "x": fx(s_tau), "y": fy(s_tau), "heading": np.interp(s_tau, s, h)}
    for name, c in zip(("kappa", "v", "ax"), rest, strict=True):
        out[name] = np.interp(s_tau, s, c)
    return out


def project_on_reference(ref: dict, lo: int, hi: int, X, Y):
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


def wrap_angle(a):
    """Angle(s) wrapped to [-pi, pi), rad."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def start_state(vehicle: VehicleParams, traj: Trajectory) -> np.ndarray:
    """The plant at the first point: on the path heading, at the planned speed, wheels rolling."""
    st = np.zeros(STATE_SIZE)
    v0 = max(float(traj.v_mps[0]), START_SPEED_MIN_MPS)
    st[IX], st[IY], st[IPSI], st[IVX] = traj.x_m[0], traj.y_m[0], traj.psi_rad[0], v0
    st[IYAW] = v0 * traj.kappa_1pm[0]
    st[10:14] = v0 / vehicle.wheel_radius_m
    return st


def simulate(
    traj: Trajectory,
    vehicle: VehicleParams,
    mu: float,
    gains: TrackingGains,
    max_time_s: float,
    cancel=None,
    progress=None,
) -> dict:
    """Run the plant along the trajectory; returns the 10 ms record (states, controls, logs, s, e, heading)."""
    ref = time_reference(traj)
    n_ref = ref["t"].size
    behind, width = int(WINDOW_BEHIND_S / REF_DT_S), int((WINDOW_BEHIND_S + WINDOW_AHEAD_S) / REF_DT_S)
    width = min(width, n_ref)
    goal = traj.length_m if traj.closed else float(traj.s_m[-1])
    k_us = float(understeer_gradient(vehicle))
    brake_cap, drive_cap = road_capabilities(vehicle, mu, gains.friction_estimate)
    state = start_state(vehicle, traj)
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
        window = Reference(*(ref[f][lo : lo + width] for f in ("x", "y", "heading", "kappa", "v", "ax"))).stacked()
        # A car behind the plan's speed sees the plan lowered to within SPEED_CORRECTION_MPS of its
        # own speed, as a planner replanning from the measured state would hand it (see the constant).
        deficit = ref["v"][k_car] - state[IVX] - SPEED_CORRECTION_MPS
        if deficit > 0.0:
            window[4] = np.maximum(window[4] - deficit, START_SPEED_MIN_MPS)
        _, integral, states, controls, logs = run_period(
            vehicle,
            gains,
            k_us,
            jnp.asarray(state, jnp.float64),
            integral,
            jnp.asarray(window),
            mu_j,
            PERIOD_STEPS,
            DT_S,
            REF_DT_S,
            brake_cap,
            drive_cap,
        )
        states, controls, logs = np.asarray(states), np.asarray(controls), np.asarray(logs)
        if not (np.all(np.isfinite(states)) and np.all(np.isfinite(logs))):
            end_reason = "non_finite_state"
            break
        pick = slice(RECORD_EVERY - 1, None, RECORD_EVERY)
        S = states[pick]
        k, lam, e, hd = project_on_reference(ref, lo, lo + width, S[:, IX], S[:, IY])
        s_now = ref["s"][k] + lam * (ref["s"][np.minimum(k + 1, n_ref - 1)] - ref["s"][k])
        for key, val in (
            ("states", S),
            ("controls", controls[pick]),
            ("logs", logs[pick]),
            ("s", s_now),
            ("e", e),
            ("heading", hd),
            ("t", t_now + DT_S * np.arange(RECORD_EVERY, PERIOD_STEPS + 1, RECORD_EVERY)),
        ):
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


__all__ = [
    "simulate",
    "time_reference",
    "project_on_reference",
    "start_state",
    "wrap_angle",
    "DT_S",
    "PERIOD_STEPS",
    "REF_DT_S",
    "RECORD_EVERY",
    "WINDOW_AHEAD_S",
    "WINDOW_BEHIND_S",
    "LOST_M",
    "START_SPEED_MIN_MPS",
    "SPEED_FLOOR_MPS",
    "SPEED_CORRECTION_MPS",
    "FOLLOW_GAINS",
]
