"""The work behind the routes, as plain functions run in worker threads (no FastAPI here).

Each takes already validated request models plus a :class:`~nearlimits.server.jobs.WorkContext`
and returns JSON-ready data or an immutable result. Core features still being written are looked
up when first needed; a missing one is reported as :class:`MissingFeature` (HTTP 501).
"""

from __future__ import annotations

import dataclasses
import importlib
import math
import time
from typing import Any

import numpy as np

from nearlimits.core import NearLimitsError, ParameterError, VehicleParams, preset
from nearlimits.core.approximation import ConvexApproximation, paper_approximation

from . import schemas
from .jobs import WorkContext


class MissingFeature(Exception):
    """A core module this route needs is not installed in this build."""

    def __init__(self, feature: str, module: str):
        self.feature, self.module = feature, module
        super().__init__(f"{feature} is not available: {module} is not installed in this build")


CAPABILITIES = {
    "envelope": "nearlimits.core.envelope",
    "tracks": "nearlimits.core.track",
    "drive": "nearlimits.core.closed_loop",
    "fitting": "nearlimits.core.fitting",
}


def core_module(feature: str):
    """Import the core module behind a feature, or raise MissingFeature."""
    name = CAPABILITIES[feature]
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name and name.startswith(exc.name):
            raise MissingFeature(feature, name) from None
        raise


def capabilities() -> dict[str, bool]:
    out = {}
    for feature in CAPABILITIES:
        try:
            core_module(feature)
            out[feature] = True
        except MissingFeature:
            out[feature] = False
    return out


# ---------------------------------------------------------------- JSON helpers
def jsonable(obj: Any) -> Any:
    """numpy -> lists and floats; non-finite floats -> None (JSON has no NaN)."""
    if isinstance(obj, dict):
        return {str(k): jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer, int)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return jsonable(dataclasses.asdict(obj))
    if obj is None or isinstance(obj, str):
        return obj
    return str(obj)


# ---------------------------------------------------------------- vehicles, approximations
def resolve_vehicle(spec: schemas.VehicleSpec) -> VehicleParams:
    """A preset name or an inline object -> validated VehicleParams (errors name 'vehicle.<field>')."""
    if isinstance(spec, str):
        return preset(spec)
    try:
        return VehicleParams.from_dict(spec)
    except ParameterError as exc:
        field = exc.field if exc.field.startswith("vehicle") else f"vehicle.{exc.field}"
        raise ParameterError(field, exc.reason) from None
    except (TypeError, ValueError) as exc:
        if isinstance(exc, NearLimitsError):
            raise
        raise ParameterError("vehicle", f"malformed vehicle object: {exc}") from None


def resolve_approximation(model: schemas.Approximation | None) -> ConvexApproximation:
    if model is None:
        return paper_approximation()
    try:
        return ConvexApproximation.from_dict(model.model_dump())
    except ParameterError as exc:
        raise ParameterError(f"approximation.{exc.field}", exc.reason) from None


# ---------------------------------------------------------------- envelope
@dataclasses.dataclass(frozen=True)
class EnvelopeResult:
    vehicle: str
    accel: np.ndarray
    controls: np.ndarray
    hull_vertices: np.ndarray
    hull_faces: np.ndarray
    summary: dict[str, Any]


def convex_hull(points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (k, 3), faces (m, 3)); empty arrays when the points span no volume."""
    try:
        from nearlimits.core.geometry import convex_hull_3d
    except ModuleNotFoundError:
        convex_hull_3d = None
    try:
        if convex_hull_3d is not None:
            v, f = convex_hull_3d(points)
            return np.asarray(v, dtype=float), np.asarray(f, dtype=int)
        from scipy.spatial import ConvexHull

        hull = ConvexHull(points)
        index = {int(old): new for new, old in enumerate(hull.vertices)}
        faces = np.vectorize(index.__getitem__)(hull.simplices)
        return points[hull.vertices], faces.astype(int)
    except NearLimitsError:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=int)
    except Exception as exc:  # qhull on degenerate (flat) clouds
        if type(exc).__name__ in ("QhullError", "ValueError"):
            return np.zeros((0, 3)), np.zeros((0, 3), dtype=int)
        raise


def sample(req: schemas.EnvelopeRequest | schemas.QualityRequest, ctx: WorkContext, horizon_s: float = 0.1,
           precision: str = "float32"):
    envelope = core_module("envelope")
    vehicle = resolve_vehicle(req.vehicle)
    return envelope.sample_envelope(vehicle, req.vx, req.vy, req.mu, n_samples=req.samples, seed=req.seed,
                                    horizon_s=horizon_s, dtype=precision, progress=ctx.progress)


def envelope(req: schemas.EnvelopeRequest, ctx: WorkContext) -> EnvelopeResult:
    t0 = time.perf_counter()
    samples = sample(req, ctx, req.horizon_s, req.precision)
    elapsed = time.perf_counter() - t0
    accel = np.asarray(samples.accel, dtype=np.float64)
    ctx.progress(1.0)
    vertices, faces = convex_hull(accel)
    rng = lambda col: [float(accel[:, col].min()), float(accel[:, col].max())]  # noqa: E731
    summary = {
        "n": int(accel.shape[0]),
        "ax_range_mps2": rng(0),
        "ay_range_mps2": rng(1),
        "apsi_range_radps2": rng(2),
        "max_abs_ay_mps2": float(np.abs(accel[:, 1]).max()),
        "elapsed_s": elapsed,
    }
    return EnvelopeResult(vehicle=samples.vehicle_name, accel=accel, controls=np.asarray(samples.controls),
                          hull_vertices=vertices, hull_faces=faces, summary=summary)


# ---------------------------------------------------------------- approximation quality and fit
def quality(req: schemas.QualityRequest, ctx: WorkContext) -> dict[str, Any]:
    approx = resolve_approximation(req.approximation)
    t0 = time.perf_counter()
    samples = sample(req, ctx)
    inside = approx.contains(samples.accel, req.vx)
    figures: dict[str, Any] = {}
    try:
        fitting = core_module("fitting")
    except MissingFeature:
        fitting = None
    if fitting is not None and hasattr(fitting, "approximation_quality"):
        figures = jsonable(fitting.approximation_quality(approx, [samples], seed=req.seed)[0])
    return {
        "vehicle": samples.vehicle_name, "vx": req.vx, "vy": req.vy, "mu": req.mu, "samples": req.samples,
        "seed": req.seed, "coverage": float(np.mean(inside)), "figures": figures,
        "elapsed_s": time.perf_counter() - t0,
    }


def fit(req: schemas.FitRequest, ctx: WorkContext) -> dict[str, Any]:
    fitting = core_module("fitting")
    vehicle = resolve_vehicle(req.vehicle)
    speeds = tuple(float(v) for v in np.linspace(req.v_min, req.v_max, req.speeds))
    # workers=1: the job pool already bounds concurrency; one job must not fan out further.
    result = fitting.fit_approximation(vehicle, n_samples=req.samples, seed=req.seed, mu=req.mu, vx_sweep_mps=speeds,
                                       workers=1, progress=ctx.progress)
    return {"approximation": result.approximation.to_dict(), "fit": jsonable(result.to_dict())}


# ---------------------------------------------------------------- drive and compare
def _drive_one(req: schemas.CompareRequest, planner: str, track, ctx: WorkContext, lo: float, hi: float) -> dict[str, Any]:
    closed_loop = core_module("drive")
    from nearlimits.core.planners.base import Obstacle

    obstacles = tuple(Obstacle(s_m=o.s_m, n_m=o.n_m, radius_m=o.radius_m) for o in req.obstacles)
    result = closed_loop.drive(
        track, planner=planner, vehicle=resolve_vehicle(req.vehicle), laps=req.laps, obstacles=obstacles,
        approximation=resolve_approximation(req.approximation) if req.approximation is not None else None,
        replan_hz=req.replan_hz, max_time_s=req.max_time_s, distance_m=req.distance_m, mu=req.mu,
        progress=lambda f: ctx.progress(lo + (hi - lo) * float(f)), cancel=ctx.cancelled,
    )
    return {"planner": planner, "metrics": jsonable(result.metrics), "replay": jsonable(result.replay)}


def drive(req: schemas.DriveRequest, track, ctx: WorkContext) -> dict[str, Any]:
    return _drive_one(req, req.planner, track, ctx, 0.0, 1.0)


def compare(req: schemas.CompareRequest, track, ctx: WorkContext) -> dict[str, Any]:
    runs = {"2di": _drive_one(req, "2di", track, ctx, 0.0, 0.5)}
    runs["kinematic"] = _drive_one(req, "kinematic", track, ctx, 0.5, 1.0)
    return {"runs": runs, "metrics": {k: v["metrics"] for k, v in runs.items()}}
