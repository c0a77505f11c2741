"""What the closed loop hands the controller and the plant: a plan as a dense Cartesian reference,
and the plant's state at the start.

The plan is Frenet nodes every step_s; the tracking controller needs a path with heading and
curvature every 10 ms. s(t), n(t) come from cubic Hermite interpolation with the plan's own
s_dot, n_dot at the nodes (so the reference has the plan's velocities, not a chord's), then
``track.from_frenet``; speed is linear between nodes and the longitudinal acceleration constant
per interval, as planned.
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from .model import IPSI, IVX, IX, IY, STATE_SIZE
from .planners.base import Plan
from .tracking import Reference
from .vehicle import VehicleParams

REF_DT_S = 0.01
"""Spacing of the dense reference built from each plan, s."""


def wrap_angle(a):
    """Angle(s) in [-pi, pi), rad."""
    return (np.asarray(a) + np.pi) % (2.0 * np.pi) - np.pi


def plan_reference(track, plan: Plan, ref_dt_s: float = REF_DT_S) -> tuple[Reference, np.ndarray, np.ndarray]:
    """Dense Cartesian reference of a Frenet plan; also returns the plan nodes' (X, Y)."""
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


def initial_plant_state(vehicle: VehicleParams, track, s0_m: float, v0_mps: float) -> np.ndarray:
    """Plant state on the centreline at arc length s0_m, heading along it, rolling at v0_mps."""
    x0, y0 = track.from_frenet(s0_m, 0.0)
    st = np.zeros(STATE_SIZE)
    st[IX], st[IY], st[IPSI] = float(x0), float(y0), float(track.heading(s0_m))
    st[IVX] = v0_mps
    st[10:14] = v0_mps / vehicle.wheel_radius_m
    return st
