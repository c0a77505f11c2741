"""Minimum-time race line: an optimal-control problem over the whole lap on the paper's model.

Dynamics: the paper's constrained double integrator (2DI, see ``core.planners.double_integrator``)
in Frenet coordinates of the track centreline, with the arc length s as the independent variable
(no time grid: the lap is a fixed interval of s, periodic). States (n, xi, v_x, v_y, r): left
offset (m), heading relative to the track (rad), body-frame velocities (m/s), yaw rate (rad/s);
controls (a_x, a_y, a_psi), the PHYSICAL CoM accelerations in the body frame and the yaw
acceleration (as the planner, so that the centripetal term r v_x is constrained):

    s_dot = (v_x cos xi - v_y sin xi) / (1 - n kappa(s)),   dt/ds = 1 / s_dot
    dn/ds  = (v_x sin xi + v_y cos xi) dt/ds      dxi/ds = r dt/ds - kappa(s)
    dv_x/ds = (a_x + r v_y) dt/ds                 dv_y/ds = (a_y - r v_x) dt/ds
    dr/ds   = a_psi dt/ds

Discretisation: N intervals of about ``step_m`` (4 m by default), controls constant on each, ``SUBSTEPS``
RK4 steps per interval (the track's curvature at each step's start, middle and end), the lap time the RK4
quadrature of dt/ds; node N is node 0 (periodic). Constraints on each interval, at its start
state (the paper's v_x0 convention), the same set as the QSS profile (``core.speed_profile``):
the ellipse, a_X^min(v_x) <= a_x <= a_X^max(v_x), the polytope A [a_x a_y a_psi] <= b, the
car's straight-line braking combined with cornering, (max(0, -a_x) / B)^2 + (a_y / beta)^2 <= 1
(C^1, the QSS rule), |v_y| <= 0.2 v_x (beyond it the paper finds no gain), and at the nodes the
track limits -w_right + h <= n <= w_left - h with the minimum-curvature line's half width h.

Objective: the lap time plus a small regularisation of the control steps (``RATE_WEIGHT`` s per
(m/s^2)^2; without it a_psi chatters from interval to interval and IPOPT needs several times the
iterations). Warm start: the minimum-curvature line and its QSS profile (v_y = 0, r = v kappa),
which is a feasible point up to discretisation: the optimum can only be faster. IPOPT (MUMPS).

Side slip: by default v_y = 0 at the nodes (the point follows its heading, a_y = r v_x, the same
kinematics as the QSS profile). With v_y free the OCP drifts at |v_y| = 0.2 v_x wherever it can:
the body-frame a_y then has a component along the path (a_y sin(beta)), so the lateral grip
pushes the car forward beyond the engine's a_X^max. That is the 2DI's own optimum (the MPC could
do the same) but not a line a car can follow: on Spielberg it gave 108.7 s against 116.0 s for
the minimum-curvature QSS profile, and a slower QSS profile on its own line (docs/racelines.md).
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np
from scipy.interpolate import CubicSpline

from ._errors import NearLimitsError, ParameterError, check_number
from .raceline import MARGIN_M, RaceLine, line_half_width, min_curvature_line, offset_line
from .speed_profile import GripLimits
from .track import Track
from .vehicle import VehicleParams

VY_RATIO_MAX = 0.2
"""|v_y| <= this times v_x (the paper: beyond it no extra acceleration, controllability drops)."""
RATE_WEIGHT = 1e-4
"""Weight of the squared control steps in the objective, s per (m/s^2)^2 (rad/s^2 for a_psi)."""
SUBSTEPS = 4
"""RK4 steps per interval (controls held): with one, at 4 m intervals in Spielberg's hairpins
(centreline radius 7.7 m, 0.5 rad of turn per interval) the OCP's integration error let it carry
5-8 m/s more through the apex than the QSS profile of the same line allows."""
IPOPT_OPTIONS = {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes", "max_iter": 3000, "tol": 1e-7,
                                                "mu_strategy": "adaptive"}}


def _interval_function(substeps: int) -> ca.Function:
    """``substeps`` RK4 steps over one interval of length h, controls held: (x, u, kappa at the
    2 substeps + 1 half-substep points, h) -> (x_next, dt, n at the start of each substep)."""
    x = ca.SX.sym("x", 5)
    u = ca.SX.sym("u", 3)
    kap = ca.SX.sym("kappa", 2 * substeps + 1)
    h = ca.SX.sym("h")

    def f(xx, kk):
        n, xi, vx, vy, r = (xx[i] for i in range(5))
        dtds = (1.0 - n * kk) / (vx * ca.cos(xi) - vy * ca.sin(xi))
        return ca.vertcat((vx * ca.sin(xi) + vy * ca.cos(xi)) * dtds, r * dtds - kk, (u[0] + r * vy) * dtds,
                          (u[1] - r * vx) * dtds, u[2] * dtds, dtds)

    z = ca.vertcat(x, 0.0)
    hs = h / substeps
    offsets = [x[0]]
    for j in range(substeps):
        k0, km, k1 = kap[2 * j], kap[2 * j + 1], kap[2 * j + 2]
        a1 = f(z, k0)
        a2 = f(z + 0.5 * hs * a1, km)
        a3 = f(z + 0.5 * hs * a2, km)
        a4 = f(z + hs * a3, k1)
        z = z + hs / 6.0 * (a1 + 2 * a2 + 2 * a3 + a4)
        offsets.append(z[0])
    return ca.Function("interval", [x, u, kap, h], [z[:5], z[5], ca.vertcat(*offsets[:-1])])


def _path_constraints(limits: GripLimits) -> tuple[ca.Function, list[float], list[float]]:
    """g(x, u) with its bounds: the approximation, the braking ellipse, the car's straight-line drive
    at speed (``limits.drive_curve``, where given) and the side-slip limit."""
    a = limits.approximation
    x = ca.SX.sym("x", 5)
    u = ca.SX.sym("u", 3)
    vx, vy = x[2], x[3]
    ax, ay, apsi = u[0], u[1], u[2]
    g = [(ax / a.alpha_mps2) ** 2 + (ay / a.beta_mps2) ** 2,
         (ca.fmax(0.0, -ax) / limits.braking_mps2) ** 2 + (ay / a.beta_mps2) ** 2,
         ax - a.ax_min(vx), ax - limits.ax_max(vx, sqrt=ca.sqrt), vy - VY_RATIO_MAX * vx, -vy - VY_RATIO_MAX * vx]
    lo = [-ca.inf, -ca.inf, 0.0, -ca.inf, -ca.inf, -ca.inf]
    hi = [1.0, 1.0, ca.inf, 0.0, 0.0, 0.0]
    for row, bi in zip(a.A, a.b, strict=True):
        g.append(row[0] * ax + row[1] * ay + row[2] * apsi)
        lo.append(-ca.inf)
        hi.append(bi)
    return ca.Function("path", [x, u], [ca.vertcat(*g)]), lo, hi


def _warm_start(track: Track, line: RaceLine, s_nodes: np.ndarray):
    """(5, N) states and (3, N) controls on the nodes from a line and its QSS profile."""
    ts = np.append(line.track_s_m, track.length_m)

    def at(values):
        return np.interp(s_nodes, ts, np.append(values, values[0]))

    n = at(line.n_m)
    psi = np.unwrap(line.psi_rad)
    psi_nodes = np.interp(s_nodes, ts, np.append(psi, psi[-1] + np.angle(np.exp(1j * (psi[0] - psi[-1])))))
    xi = np.angle(np.exp(1j * (psi_nodes - track.heading(s_nodes))))
    v = at(line.v_mps)
    kap = at(line.kappa_1pm)
    ax = at(line.ax_mps2)
    r = v * kap
    dt = np.diff(np.append(s_nodes, track.length_m)) / np.maximum(v, 1.0)
    apsi = (np.roll(r, -1) - r) / dt
    return np.vstack([n, xi, v, np.zeros_like(v), r]), np.vstack([ax, v * v * kap, apsi])


def min_time_line(track: Track, vehicle: VehicleParams, limits: GripLimits, *, margin_m: float = MARGIN_M,
                  step_m: float = 4.0, warm: RaceLine | None = None, side_slip: bool = False) -> RaceLine:
    """The minimum-time line of ``track`` for ``vehicle`` under ``limits`` (see the module doc).

    Returns a :class:`RaceLine` (method 'mintime') whose speed profile is the QSS profile of the
    optimal line, with the OCP's own lap time, solve time, iterations and status in ``info``
    (``ocp_lap_time_s``; the warm start's, ``warm_lap_time_s``). ``warm``: the minimum-curvature
    line to start from (computed when None). ``side_slip``: False (default) holds v_y = 0 at the
    nodes, so a_y = r v_x (the point follows its heading, as in the QSS profile); True frees v_y
    within |v_y| <= 0.2 v_x, the paper's full 2DI (see the module doc for why that is not the default)."""
    if not isinstance(track, Track):
        raise ParameterError("track", f"must be a Track, got {type(track).__name__}")
    check_number("step_m", step_m, 1.0, 20.0, "m")
    half = line_half_width(vehicle, margin_m)
    if warm is None:
        warm = min_curvature_line(track, vehicle, limits, margin_m=margin_m)
    N = max(20, int(round(track.length_m / step_m)))
    h = track.length_m / N
    s_nodes = np.arange(N) * h
    kap = np.vstack([track.curvature(s_nodes + j * h / (2 * SUBSTEPS)) for j in range(2 * SUBSTEPS + 1)])
    X0, U0 = _warm_start(track, warm, s_nodes)

    X = ca.MX.sym("X", 5, N)
    U = ca.MX.sym("U", 3, N)
    step = _interval_function(SUBSTEPS).map(N)
    Xn, dt, _ = step(X, U, ca.DM(kap), h)
    shift = ca.horzcat(X[:, 1:], X[:, :1])
    path, plo, phi = _path_constraints(limits)
    G = path.map(N)(X, U)
    dU = ca.horzcat(U[:, 1:], U[:, :1]) - U
    lap = ca.sum2(dt)
    f = lap + RATE_WEIGHT * ca.sumsqr(dU)
    g = ca.vertcat(ca.vec(Xn - shift), ca.vec(G))
    lbg = np.concatenate([np.zeros(5 * N), np.tile(plo, N)])
    ubg = np.concatenate([np.zeros(5 * N), np.tile(phi, N)])
    vy_cap = ca.inf if side_slip else 0.0
    xlo = np.vstack([-track.width_right(s_nodes) + half, np.full(N, -1.2), np.full(N, 1.0), np.full(N, -vy_cap),
                     np.full(N, -5.0)])
    xhi = np.vstack([track.width_left(s_nodes) - half, np.full(N, 1.2), np.full(N, limits.v_max_mps),
                     np.full(N, vy_cap), np.full(N, 5.0)])
    big = 3.0 * max(limits.approximation.alpha_mps2, limits.approximation.beta_mps2)
    ulo, uhi = np.tile([[-big], [-big], [-60.0]], N), np.tile([[big], [big], [60.0]], N)
    solver = ca.nlpsol("mintime", "ipopt", {"x": ca.vertcat(ca.vec(X), ca.vec(U)), "f": f, "g": g}, IPOPT_OPTIONS)
    x0 = np.concatenate([X0.ravel(order="F"), U0.ravel(order="F")])
    x0 = np.clip(x0, np.concatenate([xlo.ravel(order="F"), ulo.ravel(order="F")]),
                 np.concatenate([xhi.ravel(order="F"), uhi.ravel(order="F")]))
    lap_fn = ca.Function("lap", [X, U], [lap])
    warm_lap = float(lap_fn(X0, U0))
    t0 = time.perf_counter()
    sol = solver(x0=x0, lbx=np.concatenate([xlo.ravel(order="F"), ulo.ravel(order="F")]),
                 ubx=np.concatenate([xhi.ravel(order="F"), uhi.ravel(order="F")]), lbg=lbg, ubg=ubg)
    solve_s = time.perf_counter() - t0
    stats = solver.stats()
    if not stats["success"]:
        raise NearLimitsError(f"minimum-time OCP failed on {track.name!r}: {stats['return_status']} "
                              f"after {stats['iter_count']} iterations ({solve_s:.1f} s)")
    z = np.asarray(sol["x"]).ravel()
    Xs = z[:5 * N].reshape((5, N), order="F")
    Us = z[5 * N:].reshape((3, N), order="F")
    # the line between the nodes is the OCP's own integrated path (n at every RK4 substep): a spline
    # through the nodes' n alone misses the offset's bends where the centreline's curvature varies
    # within an interval (it put a 0.077 1/m spike where the OCP's path had 0.046 in Spielberg T3)
    n_dense = np.asarray(step(Xs, Us, ca.DM(kap), h)[2]).ravel(order="F")
    s_dense = np.arange(N * SUBSTEPS) * (h / SUBSTEPS)
    n_track = CubicSpline(np.append(s_dense, track.length_m), np.append(n_dense, n_dense[0]),
                          bc_type="periodic")(track.s_m)
    info = {"ocp_lap_time_s": float(lap_fn(Xs, Us)), "warm_lap_time_s": warm_lap, "solve_time_s": solve_s,
            "iterations": int(stats["iter_count"]), "status": stats["return_status"], "grid_step_m": h,
            "margin_m": margin_m, "half_width_m": half, "mincurv_qss_lap_time_s": warm.lap_time_s,
            "side_slip": bool(side_slip), "max_vy_ratio": float(np.max(np.abs(Xs[3]) / Xs[2])),
            "ocp_s_m": s_nodes.tolist(), "ocp_v_mps": Xs[2].tolist(), "ocp_vy_mps": Xs[3].tolist(),
            "ocp_ax_mps2": Us[0].tolist(), "ocp_ay_mps2": Us[1].tolist()}
    return offset_line(track, n_track, limits, "mintime", info)
