"""POST /api/envelope: the feasible accelerations from one initial condition (Algorithm 1)."""

from __future__ import annotations

import io
import json
from typing import Literal

import numpy as np
from fastapi import APIRouter, Query, Request
from fastapi.responses import Response

from .. import compute, schemas
from ..app import ApiError, state
from ..cache import request_key
from ..jobs import ClientGone

router = APIRouter(prefix="/api", tags=["envelope"])

UNITS = {"accelerations": "a_X m/s^2, a_Y m/s^2, a_psi rad/s^2 (ground frame, psi_0 = 0)",
         "vx": "m/s", "vy": "m/s", "horizon_s": "s"}


async def cached_request(st, key: str, work, request: Request):
    """(result, cached) for a request-scoped computation: from the cache, else ``work(ctx)`` run in
    the request pool and cached; None when the client disconnected (the work was cancelled)."""
    result = st.cache.get(key)
    if result is not None:
        return result, True
    try:
        result = await st.requests.run(work, request.is_disconnected)
    except ClientGone:
        return None
    st.cache.put(key, result)
    return result, False


def check_limits(settings, samples: int, horizon_s: float | None = None) -> None:
    """The settings may tighten the schema's hard bounds: same 422 shape, naming the bound."""
    if samples > settings.max_samples:
        raise ApiError(422, "samples", f"must be <= {settings.max_samples} on this server (NEARLIMITS_MAX_SAMPLES), got {samples}")
    if horizon_s is not None and horizon_s > settings.max_horizon_s:
        raise ApiError(422, "horizon_s", f"must be <= {settings.max_horizon_s:g} s on this server, got {horizon_s:g}")


def npz_bytes(result: compute.EnvelopeResult, req: schemas.EnvelopeRequest, cached: bool) -> bytes:
    dtype = np.float32 if req.precision == "float32" else np.float64
    meta = {"vehicle": result.vehicle, **req.model_dump(exclude={"vehicle", "include_points"}),
            "summary": {**result.summary, "cached": cached}, "units": UNITS}
    buf = io.BytesIO()
    np.savez(buf, accel=result.accel.astype(dtype), controls=result.controls.astype(dtype),
             hull_vertices=result.hull_vertices, hull_faces=result.hull_faces.astype(np.int32),
             meta_json=np.array(json.dumps(meta)))
    return buf.getvalue()


@router.post(
    "/envelope", response_model=schemas.EnvelopeResponse,
    summary="Sample the feasible (a_X, a_Y, a_psi) set from one initial condition",
    responses={200: {"content": {"application/octet-stream": {}},
                     "description": "JSON, or with format=npz (or Accept: application/octet-stream) an .npz with "
                                    "accel, controls, hull_vertices, hull_faces, meta_json"},
               501: {"model": schemas.ErrorResponse}},
)
async def envelope(
    req: schemas.EnvelopeRequest, request: Request,
    format: Literal["json", "npz"] = Query("json", description="npz: binary NumPy archive (for large samples)"),
):
    st = state(request)
    check_limits(st.settings, req.samples, req.horizon_s)
    want_npz = format == "npz" or "application/octet-stream" in request.headers.get("accept", "")
    if not want_npz and req.include_points and req.samples > st.settings.json_max_samples:
        raise ApiError(422, "samples", f"JSON responses hold at most {st.settings.json_max_samples} points; "
                       f"ask for format=npz or set include_points=false (got {req.samples})")
    vehicle = compute.resolve_vehicle(req.vehicle)
    key = request_key("envelope", {**req.model_dump(exclude={"vehicle", "include_points"}), "vehicle": vehicle.to_dict()})
    outcome = await cached_request(st, key, lambda ctx: compute.envelope(req, ctx), request)
    if outcome is None:
        return Response(status_code=499)
    result, cached = outcome
    if want_npz:
        return Response(npz_bytes(result, req, cached), media_type="application/octet-stream",
                        headers={"Content-Disposition": 'attachment; filename="envelope.npz"'})
    # Built as a plain dict and encoded once: validating 10^4 x 3 floats through the response
    # model costs more than the cached lookup itself (the schema still documents this shape).
    content = {
        "vehicle": result.vehicle, "vx": req.vx, "vy": req.vy, "mu": req.mu, "samples": req.samples, "seed": req.seed,
        "horizon_s": req.horizon_s, "summary": {**result.summary, "cached": cached},
        "hull": {"vertices": result.hull_vertices.tolist(), "faces": result.hull_faces.tolist()},
        "accelerations": result.accel.tolist() if req.include_points else None, "units": UNITS,
    }
    return Response(json.dumps(content, allow_nan=False, separators=(",", ":")), media_type="application/json")
