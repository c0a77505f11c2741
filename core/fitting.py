"""Fitting the paper's convex approximation (Section IV) to sampled envelopes, and judging any
approximation against samples.

The constraint family is the paper's (see :mod:`nearlimits.core.approximation`):
ellipse (a_X/alpha)^2 + (a_Y/beta)^2 <= 1, a_X^min(v) <= a_X <= a_X^max(v), A a <= b.

Fitting criteria (stated because alpha and b depend on them):
- Ellipse: origin-centred, axis-aligned; (1/alpha^2, 1/beta^2) by linear least squares on the
  boundary of the convex hull of the complete set at 20 m/s (union over the v_y0 sweep), taken on
  360 rays from the origin at equal angle steps (equal weight per direction, unlike hull vertices,
  which crowd where the boundary is curved). The whole boundary is used, as the paper's Fig. 6
  red curve: the flat braking edge and the engine-limited front pull alpha in, the corners push
  it out; fitting only the braking half gives alpha ~ 10.1 instead of ~ 9.3 on our berline.
- a_X^min(v), a_X^max(v): least-squares polynomials (degree 2 and 1, as the paper) through the
  smallest and largest sampled a_X at each v_x0 of the sweep (v_y0 = 0).
- Polytope: the paper's row directions; each b_i is the smallest value such that, at every fitted
  condition (v_x0 sweep and v_y0 sweep), at least ``row_coverage`` (default 99.5 %) of the samples
  satisfy row i; the +/- rows of a pair then share the larger of their two values (the paper's
  symmetric b).

Quality (:func:`approximation_quality`), per condition:
- coverage: fraction of the sampled accelerations that satisfy every constraint (safe to plan
  with: what the approximation lets a planner use that the car can do);
- false_feasible: Monte-Carlo estimate of the fraction of the approximation's volume (in
  (a_X, a_Y, a_psi)) that lies outside the convex hull of the samples (Delaunay find_simplex):
  accelerations a planner may ask for that the car cannot deliver from that state.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
from scipy.optimize import linprog

from ._errors import ParameterError
from .approximation import ConvexApproximation, paper_approximation
from .envelope import EnvelopeSamples
from .geometry import boundary_2d, convex_hull_3d, hull_contains
from .tracking_calibration import straight_line_drive
from .vehicle import VehicleParams

PAPER_ROWS = (
    (2.6, 1.0, 0.0),
    (2.6, -1.0, 0.0),
    (0.0, 1.1, 1.0),
    (0.0, -1.1, -1.0),
    (0.0, -0.57, 1.0),
    (0.0, 0.57, -1.0),
)
"""The paper's polytope row directions over (a_X, a_Y, a_psi); rows 2k and 2k+1 are a +/- pair."""
ROW_COVERAGE = 0.995
"""Default fraction of samples each polytope row must keep, at every fitted condition."""
ELLIPSE_VX_MPS = 20.0
"""v_x0 of the complete set the ellipse is fitted to (the paper's Fig. 6 red curve), m/s."""


def _ray_radii(polygon: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """Distance from the origin to a closed convex polygon (containing it) along each angle."""
    a = polygon[:-1]
    b = polygon[1:]
    d = np.stack([np.cos(angles), np.sin(angles)], axis=1)  # (r, 2)
    e = b - a  # (m, 2)
    # Solve t d = a + s e for each (ray, edge): t = cross(a, e) / cross(d, e).
    cross_de = d[:, None, 0] * e[None, :, 1] - d[:, None, 1] * e[None, :, 0]
    cross_ae = a[None, :, 0] * e[None, :, 1] - a[None, :, 1] * e[None, :, 0]
    cross_ad = a[None, :, 0] * d[:, None, 1] - a[None, :, 1] * d[:, None, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t = cross_ae / cross_de
        s = cross_ad / cross_de
    ok = (np.abs(cross_de) > 1e-12) & (s >= -1e-9) & (s <= 1 + 1e-9) & (t > 0)
    return np.where(ok, t, np.inf).min(axis=1)


def fit_ellipse(accel, n_rays: int = 360) -> tuple[float, float]:
    """(alpha, beta) m/s^2 fitted to an (n, 3) or (n, 2) cloud by the rule in the module docstring."""
    p = np.asarray(accel, dtype=float)[:, :2]
    hull = boundary_2d(p, "convex")
    angles = np.arange(n_rays) * (2.0 * np.pi / n_rays)
    r = _ray_radii(hull, angles)
    keep = np.isfinite(r)
    if keep.sum() < 3:
        raise ParameterError("accel", "the (a_X, a_Y) hull does not surround the origin; cannot fit an ellipse")
    x, y = r[keep] * np.cos(angles[keep]), r[keep] * np.sin(angles[keep])
    design = np.stack([x * x, y * y], axis=1)
    (p_inv, q_inv), *_ = np.linalg.lstsq(design, np.ones_like(x), rcond=None)
    if p_inv <= 0 or q_inv <= 0:
        raise ParameterError("accel", "least-squares ellipse is degenerate for this cloud")
    return float(1.0 / math.sqrt(p_inv)), float(1.0 / math.sqrt(q_inv))


def fit_ax_bounds(vx_samples: Sequence[EnvelopeSamples]) -> dict[str, Any]:
    """a_X^min (quadratic) and a_X^max (linear) polynomials over a v_x0 sweep, lowest order first."""
    v = np.array([s.vx_mps for s in vx_samples])
    if np.unique(v).size < 3:
        raise ParameterError("vx_samples", "need at least 3 distinct v_x0 for the a_X^min quadratic")
    lo = np.array([s.accel[:, 0].min() for s in vx_samples])
    hi = np.array([s.accel[:, 0].max() for s in vx_samples])
    cmin = np.polynomial.polynomial.polyfit(v, lo, 2)
    cmax = np.polynomial.polynomial.polyfit(v, hi, 1)
    return {
        "v_mps": v.tolist(),
        "ax_min_sampled": lo.tolist(),
        "ax_max_sampled": hi.tolist(),
        "ax_min_coeffs": tuple(float(c) for c in cmin),
        "ax_max_coeffs": tuple(float(c) for c in cmax),
    }


def fit_polytope_b(
    samples: Sequence[EnvelopeSamples], rows=PAPER_ROWS, row_coverage: float = ROW_COVERAGE
) -> tuple[float, ...]:
    """b for the given rows: the ``row_coverage`` quantile of each row at every condition, the
    largest over conditions, then the larger of each +/- pair."""
    if not 0.5 < row_coverage <= 1.0:
        raise ParameterError("row_coverage", f"must be in (0.5, 1], got {row_coverage}")
    A = np.asarray(rows, dtype=float)
    per_condition = np.array([np.quantile(s.accel @ A.T, row_coverage, axis=0, method="higher") for s in samples])
    b = per_condition.max(axis=0)
    for k in range(0, A.shape[0] - 1, 2):
        # Pairs are mirror images (a_Y -> -a_Y, or a -> -a): they share one b, as in the paper.
        b[k] = b[k + 1] = max(b[k], b[k + 1])
    return tuple(float(x) for x in b)


def _box_bounds(approx: ConvexApproximation, box_xy: np.ndarray) -> list[tuple[float, float] | None]:
    """Range of each of (a_X, a_Y, a_psi) over {A a <= b} with (a_X, a_Y) in the box (small LPs);
    None for an axis the rows leave unbounded."""
    A, b = np.asarray(approx.A), np.asarray(approx.b)
    bounds = [tuple(box_xy[0]), tuple(box_xy[1]), (None, None)]
    out: list[tuple[float, float] | None] = []
    for axis in range(3):
        ends = []
        for sign in (1.0, -1.0):
            c = np.zeros(3)
            c[axis] = sign
            res = linprog(c, A_ub=A, b_ub=b, bounds=bounds, method="highs")
            ends.append(res.x[axis] if res.status == 0 else None)
        out.append(None if None in ends else (float(ends[0]), float(ends[1])))
    return out


def cloud_quality(
    approx: ConvexApproximation, accel, v_mps: float, n_mc: int = 20_000, seed: int = 0
) -> dict[str, float]:
    """Coverage and false feasibility of ``approx`` against one (n, 3) cloud sampled at v_x0 = v_mps."""
    a = np.asarray(accel, dtype=float)
    coverage = float(approx.contains(a, v_mps).mean())
    lo_x = max(approx.ax_min(v_mps), -approx.alpha_mps2)
    hi_x = min(approx.ax_max(v_mps), approx.alpha_mps2)
    if hi_x <= lo_x:
        return {"coverage": coverage, "false_feasible": 0.0, "approx_volume": 0.0, "hull_volume": _hull_volume(a)}
    box_xy = np.array([[lo_x, hi_x], [-approx.beta_mps2, approx.beta_mps2]])
    ranges = _box_bounds(approx, box_xy)
    if ranges[2] is None:  # rows do not bound a_psi: use a box well beyond the samples
        span = np.abs(a[:, 2]).max() * 2.0 + 1.0
        ranges[2] = (-span, span)
    ranges = [r if r is not None else tuple(box_xy[i]) for i, r in enumerate(ranges)]
    rng = np.random.default_rng(seed)
    lows = np.array([r[0] for r in ranges])
    highs = np.array([r[1] for r in ranges])
    if np.any(highs <= lows):
        return {"coverage": coverage, "false_feasible": 0.0, "approx_volume": 0.0, "hull_volume": _hull_volume(a)}
    mc = lows + rng.random((n_mc, 3)) * (highs - lows)
    inside = approx.contains(mc, v_mps)
    n_inside = int(inside.sum())
    box_volume = float(np.prod(highs - lows))
    vertices, _ = convex_hull_3d(a)
    if n_inside == 0:
        false = 0.0
    else:
        false = float(1.0 - hull_contains(vertices, mc[inside]).mean())
    return {
        "coverage": coverage,
        "false_feasible": false,
        "approx_volume": box_volume * n_inside / n_mc,
        "hull_volume": _hull_volume(a),
    }


def _hull_volume(a: np.ndarray) -> float:
    from scipy.spatial import ConvexHull

    return float(ConvexHull(a).volume)


def approximation_quality(
    approx: ConvexApproximation, samples: Sequence[EnvelopeSamples], n_mc: int = 20_000, seed: int = 0
) -> list[dict[str, Any]]:
    """Per condition: {vx_mps, vy_mps, mu, n, coverage, false_feasible, approx_volume, hull_volume}.

    Volumes are in (m/s^2)^2 rad/s^2. ``approx`` is evaluated at v = v_x0 of each condition.
    """
    if not samples:
        raise ParameterError("samples", "need at least one set of samples")
    out = []
    for s in samples:
        q = cloud_quality(approx, s.accel, s.vx_mps, n_mc, seed)
        out.append({"vx_mps": s.vx_mps, "vy_mps": s.vy_mps, "mu": s.mu, "n": s.n, **q})
    return out


@dataclasses.dataclass(frozen=True)
class FitResult:
    """A fitted approximation with what it was fitted from and how good it is."""

    approximation: ConvexApproximation
    quality: tuple[dict[str, Any], ...]
    """Per condition (v_x0 sweep, v_y0 sweep, then the complete set as vy_mps = 'complete')."""
    paper_quality: tuple[dict[str, Any], ...]
    """The same figures for :func:`paper_approximation` on the same samples."""
    ax_bounds: dict[str, Any]
    """Sampled a_X extremes per speed, and the polynomial coefficients."""
    settings: dict[str, Any]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: the paper's field names (alpha, beta, A, b, ax_min, ax_max) at top level,
        plus ``quality``, ``paper_quality``, ``ax_bounds`` and ``fit`` (settings and criteria)."""
        return {
            **self.approximation.to_dict(),
            "quality": list(self.quality),
            "paper_quality": list(self.paper_quality),
            "ax_bounds": self.ax_bounds,
            "fit": self.settings,
        }


CRITERIA = {
    "ellipse": "least squares of (1/alpha^2, 1/beta^2) on the convex hull boundary of the complete set at 20 m/s, "
    "360 rays from the origin at equal angles",
    "ax_bounds": "least-squares polynomials (degree 2 for a_X^min, 1 for a_X^max) through the sampled extremes "
    "per v_x0",
    "polytope": "paper's row directions; b = smallest value keeping row_coverage of the samples at every fitted "
    "condition, "
    "shared by each +/- pair",
    "coverage": "fraction of sampled accelerations satisfying every constraint",
    "false_feasible": "Monte-Carlo fraction of the approximation's volume outside the convex hull of the samples",
}


def fit_from_samples(
    vx_samples: Sequence[EnvelopeSamples],
    vy_samples: Sequence[EnvelopeSamples],
    row_coverage: float = ROW_COVERAGE,
    n_mc: int = 20_000,
    seed: int = 0,
    source: str | None = None,
) -> FitResult:
    """Fit the approximation from a v_x0 sweep (v_y0 = 0) and a v_y0 sweep at 20 m/s."""
    if not vx_samples or not vy_samples:
        raise ParameterError("samples", "need a v_x0 sweep and a v_y0 sweep")
    mus = {s.mu for s in list(vx_samples) + list(vy_samples)}
    if len(mus) != 1:
        raise ParameterError("mu", f"all samples must share one friction coefficient, got {sorted(mus)}")
    mu = mus.pop()
    complete = np.concatenate([s.accel for s in vy_samples])
    vx_complete = vy_samples[0].vx_mps
    alpha, beta = fit_ellipse(complete)
    bounds = fit_ax_bounds(vx_samples)
    b = fit_polytope_b(list(vx_samples) + list(vy_samples), PAPER_ROWS, row_coverage)
    speeds = [s.vx_mps for s in vx_samples]
    name = vx_samples[0].vehicle_name
    approx = ConvexApproximation(
        alpha_mps2=alpha,
        beta_mps2=beta,
        A=PAPER_ROWS,
        b=b,
        ax_min_coeffs=bounds["ax_min_coeffs"],
        ax_max_coeffs=bounds["ax_max_coeffs"],
        v_range_mps=(min(speeds), max(speeds)),
        mu=float(mu),
        source=source or f"fit: {name}, {vx_samples[0].n} samples per condition, seed {vx_samples[0].seed}",
    )

    def quality(ap):
        rows = approximation_quality(ap, list(vx_samples) + list(vy_samples), n_mc, seed)
        q = cloud_quality(ap, complete, vx_complete, n_mc, seed)
        rows.append({"vx_mps": vx_complete, "vy_mps": "complete", "mu": mu, "n": int(complete.shape[0]), **q})
        return tuple(rows)

    settings = {
        "vehicle": name,
        "n_samples": vx_samples[0].n,
        "seed": vx_samples[0].seed,
        "mu": mu,
        "horizon_s": vx_samples[0].horizon_s,
        "dt_s": vx_samples[0].dt_s,
        "dtype": vx_samples[0].dtype,
        "vx_sweep_mps": speeds,
        "vy_sweep_mps": [s.vy_mps for s in vy_samples],
        "vx_complete_mps": vx_complete,
        "row_coverage": row_coverage,
        "n_monte_carlo": n_mc,
        "criteria": CRITERIA,
    }
    return FitResult(approx, quality(approx), quality(paper_approximation()), bounds, settings)


def fit_approximation(
    vehicle: VehicleParams,
    n_samples: int = 100_000,
    seed: int = 0,
    mu: float = 1.0,
    vx_sweep_mps: Sequence[float] | None = None,
    vy_sweep_mps: Sequence[float] | None = None,
    vx_complete_mps: float = ELLIPSE_VX_MPS,
    row_coverage: float = ROW_COVERAGE,
    dtype: str = "float32",
    workers: int = 2,
    dask_address=None,
    progress: Callable[[float], None] | None = None,
) -> FitResult:
    """Sample the sweeps the fit needs (v_x0 sweep at v_y0 = 0; v_y0 sweep at ``vx_complete_mps``)
    for any vehicle and fit the paper's constraint family by the criteria of this module."""
    from .sweeps import COMPLETE_VY_MPS, FIT_VX_MPS, sweep, vx_conditions, vy_conditions

    vx_list = list(vx_sweep_mps if vx_sweep_mps is not None else FIT_VX_MPS)
    if vy_sweep_mps is None:
        # The paper's complete set: |v_y0| up to 0.2 v_x0, where it saw the gain end.
        vy_list = [v * vx_complete_mps / 20.0 for v in COMPLETE_VY_MPS]
    else:
        vy_list = list(vy_sweep_mps)
    conditions = vx_conditions(vx_list, 0.0, mu) + vy_conditions(vy_list, vx_complete_mps, mu)
    results = sweep(
        vehicle, conditions, n_samples, seed, dtype=dtype, workers=workers, dask_address=dask_address, progress=progress
    )
    return fit_from_samples(
        results[: len(vx_list)],
        results[len(vx_list) :],
        row_coverage,
        seed=seed,
        source=f"fit: {vehicle.name}, {n_samples} samples per condition, seed {seed}",
    )


def ggv_csv(approx: ConvexApproximation, speeds_mps: Sequence[float] | None = None) -> str:
    """The approximation as a g-g-v table in the TUM global_racetrajectory_optimization format.

    Rows ``v_mps, ax_max_mps2, ay_max_mps2`` under the header ``# v_mps, ax_max_mps2, ay_max_mps2``
    (as TUM's inputs/veh_dyn_info/ggv.csv). TUM applies ax_max to braking and accelerating alike and
    limits acceleration separately (ax_max_machines.csv, see :func:`ax_max_machines_csv`), so
    ax_max is the tire-limited braking bound min(alpha, -a_X^min(v)) and ay_max = beta. Outside the
    fitted speed range the polynomials are held at their end values (no extrapolation).
    Default speeds: 0 to 90 m/s (``TUM_TABLE_TOP_MPS``) in steps of 2.5 m/s.
    """
    speeds = _speeds(approx, speeds_mps)
    lines = ["# v_mps, ax_max_mps2, ay_max_mps2"]
    lo, hi = approx.v_range_mps
    for v in speeds:
        vc = min(max(v, lo), hi)
        ax = min(approx.alpha_mps2, -float(approx.ax_min(vc)))
        lines.append(f"{v:.2f}, {ax:.4f}, {approx.beta_mps2:.4f}")
    return "\n".join(lines) + "\n"


def ax_max_machines_csv(approx: ConvexApproximation, speeds_mps: Sequence[float] | None = None,
                        vehicle: VehicleParams | None = None) -> str:
    """TUM's ax_max_machines.csv companion: ``# v_mps, ax_max_machines_mps2``.

    TUM's velocity profile takes the lower of the tires' and the machines' acceleration and then
    subtracts the air drag itself (dragcoeff v^2 / m_veh). Without ``vehicle`` the rows are
    a_X^max(v), held inside the fitted range: the whole car's acceleration, whose drag over that
    range TUM then counts a second time. With ``vehicle`` they are what TUM asks for, the machine's
    own limit: a_0 of ``core.tracking_calibration.straight_line_drive`` at the approximation's mu
    (drive torque or traction, less rolling resistance). A second comment line then gives the
    ``mass`` and ``dragcoeff`` (kg/m) for TUM's veh_params that make TUM's full drive a_0 - k v^2,
    as nearlimits' (k = 0.5 rho C_d A over the mass plus the wheels' inertia).
    """
    speeds = _speeds(approx, speeds_mps)
    lo, hi = approx.v_range_mps
    lines = ["# v_mps, ax_max_machines_mps2"]
    if vehicle is None:
        rows = [float(approx.ax_max(min(max(v, lo), hi))) for v in speeds]
    else:
        a0, k = straight_line_drive(vehicle, approx.mu)
        lines.append(f"# {vehicle.name}: machine limit without air drag; TUM veh_params mass {vehicle.mass_kg:.1f} kg, "
                     f"dragcoeff {k * vehicle.mass_kg:.4f} kg/m")
        rows = [a0] * len(speeds)
    lines.extend(f"{v:.2f}, {a:.4f}" for v, a in zip(speeds, rows, strict=True))
    return "\n".join(lines) + "\n"


TUM_TABLE_TOP_MPS = 90.0
"""Default top speed of the TUM tables, m/s: TUM's tools refuse a table that stops below the car's
v_max, and 90 m/s is the top speed of nearlimits' own speed profiles (``GripLimits.v_max_mps``)."""


def _speeds(approx, speeds_mps):
    if speeds_mps is None:
        top = max(approx.v_range_mps[1], TUM_TABLE_TOP_MPS)
        return [float(v) for v in np.arange(0.0, top + 1e-9, 2.5)]
    speeds = [float(v) for v in speeds_mps]
    if not speeds or any(not math.isfinite(v) or v < 0 or v > 150 for v in speeds):
        raise ParameterError("speeds_mps", "must be a non-empty list of speeds in [0, 150] m/s")
    return speeds


__all__ = [
    "fit_approximation",
    "fit_from_samples",
    "approximation_quality",
    "cloud_quality",
    "fit_ellipse",
    "fit_ax_bounds",
    "fit_polytope_b",
    "ggv_csv",
    "ax_max_machines_csv",
    "FitResult",
    "PAPER_ROWS",
    "ROW_COVERAGE",
    "CRITERIA",
]
