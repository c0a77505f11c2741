"""Race lines: the minimum-curvature line of a track, and the :class:`RaceLine` every method returns.

Minimum curvature (Braghin et al. 2008; the problem of TUM's ``opt_min_curv``): the line is the
centreline shifted by a lateral offset n_i along the centreline's normal at each of the track's
samples (about 1 m apart), P_i = C_i + n_i N_i, and it minimises sum kappa_i^2 under the box
bounds

    -w_right_i + h <= n_i <= w_left_i - h,   h = half_track_m + tire_half_width_m + margin_m

(the bounds hold at every sample of the line that is returned, no interpolation). kappa_i =
(x'_i y''_i - y'_i x''_i) / |r'_i|^3 with periodic central differences in the sample index. It is
linearised in n around the current line (its full Jacobian, first derivatives and |r'| included)
and the resulting convex QP solved; ``iterations`` (8) such Gauss-Newton steps. They converge
slowly near the end: on Spielberg the QSS lap is 117.84, 116.00, 115.79 and 115.73 s after 1, 3,
8 and 12 steps (sum of kappa^2 0.2621, 0.2495, 0.2491, 0.2487 1/m). TUM's linearisation freezes x', y' and |r'| at the
reference line instead: that keeps only the x'', y'' terms, whose derivative has the opposite
sign on a ring (moving inwards shrinks |r''| faster than |r'|^3 is allowed to), so it drives the
line to the INNER edge of a ring, where the true minimum is the outer one (our first version did
exactly that; tests/test_raceline.py checks the ring). The margin (``MARGIN_M``, 0.15 m) is the
planners' track margin. The QP is badly conditioned (H = J^T J ~ D2^T D2 grows with k^4): OSQP
stopped at 'solved inaccurate' on Spielberg at eps 1e-7, so it is solved by an interior point with
a direct sparse factorisation (IPOPT + MUMPS), about 0.2 s a step on a 4-6 km circuit.

A :class:`RaceLine` holds one sample per centreline sample of the track (``track_s_m``, the
offset ``n_m`` there), the line's own arc length, position, heading (ENU: 0 = +x east, counter-
clockwise positive) and curvature from a periodic cubic spline through its points, and the QSS
speed profile on it (:mod:`core.speed_profile`).
"""

from __future__ import annotations

import dataclasses
import math
import time

import casadi as ca
import numpy as np
import scipy.sparse as sp
from scipy.interpolate import CubicSpline

from ._errors import NearLimitsError, ParameterError, check_number
from .speed_profile import GripLimits, SpeedProfile, qss_speed_profile
from .track import Track
from .vehicle import VehicleParams

MARGIN_M = 0.15
"""Kept between the car's tire edges and each track edge, m (the planners' TRACK_MARGIN_M)."""
IPOPT_QP_OPTIONS = {"print_time": False,
                    "ipopt": {"print_level": 0, "sb": "yes", "tol": 1e-12, "hessian_constant": "yes",
                              "jac_c_constant": "yes", "jac_d_constant": "yes"}}
"""IPOPT on the minimum-curvature QP (see the module doc for why not OSQP)."""
METHODS = ("mincurv", "mintime", "centreline")


def line_half_width(vehicle: VehicleParams, margin_m: float = MARGIN_M) -> float:
    """Half width h the line keeps from each edge: half track + tire half width + margin, m."""
    check_number("margin_m", margin_m, 0.0, 5.0, "m")
    return vehicle.half_track_m + vehicle.tire_half_width_m + margin_m


@dataclasses.dataclass(frozen=True, eq=False)
class RaceLine:
    """A closed line on a track with its QSS speed profile (arrays, one entry per centreline
    sample of the track; the last sample joins the first)."""

    track_s_m: np.ndarray
    """Centreline arc length of each sample, m (the track's s)."""
    n_m: np.ndarray
    """Offset of the line from the centreline at track_s_m, m (positive to the left)."""
    s_m: np.ndarray
    """Arc length along the line itself, m (0 at the first sample)."""
    x_m: np.ndarray
    """East position, m."""
    y_m: np.ndarray
    """North position, m."""
    psi_rad: np.ndarray
    """Heading of the line, rad (ENU: 0 = +x, counter-clockwise positive, in (-pi, pi])."""
    kappa_1pm: np.ndarray
    """Curvature of the line, 1/m (positive = turning left)."""
    v_mps: np.ndarray
    """QSS speed, m/s."""
    ax_mps2: np.ndarray
    """QSS tangential acceleration, m/s^2 (constant to the next sample)."""
    ay_mps2: np.ndarray
    """QSS lateral acceleration v^2 kappa, m/s^2."""
    length_m: float
    """Length of the line, m."""
    lap_time_s: float
    """QSS lap time on this line, s."""
    method: str
    """'mincurv', 'mintime' or 'centreline'."""
    mu: float
    """Road friction the speed profile was computed for."""
    info: dict = dataclasses.field(default_factory=dict)
    """Solver facts: solve_time_s, iterations, the OCP's own lap time (mintime), margin_m..."""

    def summary(self) -> dict:
        """JSON-ready summary: lap time, method, mu, solver facts and the QSS profile."""
        return {
            "lap_time_s": self.lap_time_s,
            "method": self.method,
            "mu": self.mu,
            "length_m": self.length_m,
            "info": dict(self.info),
            "profile": {
                "s_m": self.s_m.tolist(),
                "track_s_m": self.track_s_m.tolist(),
                "n_m": self.n_m.tolist(),
                "v_mps": self.v_mps.tolist(),
                "ax_mps2": self.ax_mps2.tolist(),
                "ay_mps2": self.ay_mps2.tolist(),
            },
        }


def line_geometry(x_m, y_m):
    """Arc length, heading and curvature of the closed polyline through (x, y) via a periodic cubic
    spline in its chord length (two passes: the second re-parametrises by the first's arc length)."""
    x = np.asarray(x_m, dtype=float)
    y = np.asarray(y_m, dtype=float)
    chord = np.hypot(np.diff(x, append=x[0]), np.diff(y, append=y[0]))
    if np.any(chord <= 1e-9):
        raise NearLimitsError("line has two coincident consecutive points")
    u = np.concatenate([[0.0], np.cumsum(chord)])
    for _ in range(2):
        sx = CubicSpline(u, np.append(x, x[0]), bc_type="periodic")
        sy = CubicSpline(u, np.append(y, y[0]), bc_type="periodic")
        fine = np.linspace(0.0, u[-1], 16 * len(x) + 1)
        seg = np.hypot(np.diff(sx(fine)), np.diff(sy(fine)))
        arc = np.concatenate([[0.0], np.cumsum(seg)])
        u = np.interp(u, fine, arc)
    d1x, d1y, d2x, d2y = sx(u[:-1], 1), sy(u[:-1], 1), sx(u[:-1], 2), sy(u[:-1], 2)
    psi = np.arctan2(d1y, d1x)
    kappa = (d1x * d2y - d1y * d2x) / np.hypot(d1x, d1y) ** 3
    return u[:-1], psi, kappa, float(u[-1])


def limits_summary(limits: GripLimits) -> dict:
    """The car's limits a profile was computed under, JSON-ready (the approximation is the line's own
    summary's ``mu`` and the caller's file): braking (m/s^2), the straight-line drive at speed
    ``[a_0 m/s^2, k 1/m]`` or None, the drive-while-cornering limit (m/s^2) or None, the top speed (m/s)."""
    return {"braking_mps2": limits.braking_mps2,
            "drive_curve": None if limits.drive_curve is None else list(limits.drive_curve),
            "drive_lateral_mps2": None if math.isinf(limits.drive_lateral_mps2) else limits.drive_lateral_mps2,
            "v_max_mps": limits.v_max_mps}


def offset_line(track: Track, n_m, limits: GripLimits, method: str, info: dict | None = None) -> RaceLine:
    """The :class:`RaceLine` of offsets ``n_m`` (m, at each centreline sample) with its QSS profile."""
    n = np.asarray(n_m, dtype=float)
    x, y = track.from_frenet(track.s_m, n)
    s, psi, kappa, length = line_geometry(x, y)
    prof: SpeedProfile = qss_speed_profile(s, kappa, length, limits)
    info = dict(info or {})
    info["limits"] = limits_summary(limits)
    return RaceLine(track_s_m=np.asarray(track.s_m, dtype=float), n_m=n, s_m=s, x_m=np.asarray(x), y_m=np.asarray(y),
                    psi_rad=psi, kappa_1pm=kappa, v_mps=prof.v_mps, ax_mps2=prof.ax_mps2, ay_mps2=prof.ay_mps2,
                    length_m=length, lap_time_s=prof.lap_time_s, method=method, mu=limits.approximation.mu,
                    info=info)


def centreline(track: Track, limits: GripLimits) -> RaceLine:
    """The centreline as a line (n = 0) with its QSS profile: the baseline a race line must beat."""
    return offset_line(track, np.zeros(len(track.s_m)), limits, "centreline")


def _periodic_diff_matrices(k: int, h: float):
    """Sparse periodic central first- and second-difference matrices (k x k) of step h."""
    i = np.arange(k)
    d1 = sp.csr_matrix((np.r_[np.full(k, -0.5 / h), np.full(k, 0.5 / h)],
                        (np.r_[i, i], np.r_[(i - 1) % k, (i + 1) % k])), shape=(k, k))
    d2 = sp.csr_matrix((np.r_[np.full(k, 1 / h**2), np.full(k, -2 / h**2), np.full(k, 1 / h**2)],
                        (np.r_[i, i, i], np.r_[(i - 1) % k, i, (i + 1) % k])), shape=(k, k))
    return d1, d2


def _csc_to_casadi(m: sp.spmatrix) -> ca.DM:
    m = sp.csc_matrix(m)
    m.sort_indices()
    pattern = ca.Sparsity(m.shape[0], m.shape[1], m.indptr.tolist(), m.indices.tolist())
    return ca.DM(pattern, m.data.tolist())


def min_curvature_offsets(track: Track, half_width_m: float, iterations: int = 8):
    """Offsets n (m, at the track's samples) of the minimum-curvature line, and the solve time (s);
    see the module doc. NearLimitsError where the track is narrower than 2 half_width_m or the QP
    fails."""
    k = len(track.s_m)
    h = track.step_m
    theta = np.asarray(track.theta_rad)
    cx, cy = np.asarray(track.x_m), np.asarray(track.y_m)
    nx, ny = -np.sin(theta), np.cos(theta)
    lb = -np.asarray(track.w_right_m) + half_width_m
    ub = np.asarray(track.w_left_m) - half_width_m
    if np.any(lb > ub):
        i = int(np.argmax(lb - ub))
        raise NearLimitsError(f"track {track.name!r} is narrower than the car plus margins "
                              f"({2 * half_width_m:.2f} m) at s = {track.s_m[i]:.1f} m")
    d1, d2 = _periodic_diff_matrices(k, h)
    d1x, d1y, d2x, d2y = d1 @ sp.diags(nx), d1 @ sp.diags(ny), d2 @ sp.diags(nx), d2 @ sp.diags(ny)
    n = np.clip(np.zeros(k), lb, ub)
    qp = None
    t0 = time.perf_counter()
    for _ in range(iterations):
        x, y = cx + nx * n, cy + ny * n
        xp, yp, xpp, ypp = d1 @ x, d1 @ y, d2 @ x, d2 @ y
        r2 = xp * xp + yp * yp
        q = r2**1.5
        kap = (xp * ypp - yp * xpp) / q
        # Jacobian of kappa(n): d kappa = dN / q - 3 kappa (x' dx' + y' dy') / |r'|^2, N = x' y'' - y' x''
        J = (sp.diags(ypp / q - 3.0 * kap * xp / r2) @ d1x + sp.diags(-xpp / q - 3.0 * kap * yp / r2) @ d1y
             + sp.diags(xp / q) @ d2y - sp.diags(yp / q) @ d2x)
        H = (J.T @ J).tocsc()
        g = J.T @ (kap - J @ n)  # minimise |kap + J (m - n)|^2 over the new offsets m
        Hd = _csc_to_casadi(H)
        if qp is None:
            xs, gs = ca.SX.sym("n", k), ca.SX.sym("g", k)
            hs = ca.SX.sym("H", Hd.sparsity())
            qp = ca.nlpsol("mincurv", "ipopt", {"x": xs, "p": ca.vertcat(*hs.nonzeros(), gs),
                                               "f": 0.5 * ca.bilin(hs, xs, xs) + ca.dot(gs, xs)}, IPOPT_QP_OPTIONS)
        sol = qp(x0=ca.DM(n), lbx=ca.DM(lb), ubx=ca.DM(ub), p=ca.vertcat(ca.DM(Hd.nonzeros()), ca.DM(g)))
        if not qp.stats()["success"]:
            raise NearLimitsError(f"minimum-curvature QP failed on {track.name!r}: {qp.stats()['return_status']}")
        n = np.clip(np.asarray(sol["x"]).ravel(), lb, ub)
    return n, time.perf_counter() - t0


def min_curvature_line(track: Track, vehicle: VehicleParams, limits: GripLimits, *, margin_m: float = MARGIN_M,
                       iterations: int = 8) -> RaceLine:
    """The minimum-curvature line of ``track`` for ``vehicle`` with its QSS profile under ``limits``."""
    if not isinstance(track, Track):
        raise ParameterError("track", f"must be a Track, got {type(track).__name__}")
    iterations = int(check_number("iterations", iterations, 1, 20))
    half = line_half_width(vehicle, margin_m)
    n, solve_s = min_curvature_offsets(track, half, iterations)
    info = {"solve_time_s": solve_s, "iterations": iterations, "grid_step_m": track.step_m, "margin_m": margin_m,
            "half_width_m": half}
    return offset_line(track, n, limits, "mincurv", info)
