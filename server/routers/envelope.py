"""POST /api/envelope: the feasible accelerations from one initial condition (Algorithm 1)."""

from __future__ import annotations

import io
import json
from typing import Literal

import numpy as np
from fastapi import APIRouter, Query, Request
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response

from nearlimits.services import EnvelopeQuery, EnvelopeResult
from nearlimits.services.inputs import resolve_vehicle

from .. import schemas
from ..deps import ClientDep, RuntimeDep
from ..errors import ApiError

router = APIRouter(prefix="/api", tags=["envelope"])

UNITS = {
    "accelerations": "a_X m/s^2, a_Y m/s^2, a_psi rad/s^2 (ground frame, psi_0 = 0)",
    "vx": "m/s",
    "vy": "m/s",
    "horizon_s": "s",
}


def npz_bytes(result: EnvelopeResult, req: schemas.EnvelopeRequest, cached: bool, vehicle: str) -> bytes:
    dtype = np.float32 if req.precision == "float32" else np.float64
    meta = {
        "vehicle": vehicle,
        **req.model_dump(exclude={"vehicle", "include_points"}),
        "summary": {**result.summary(), "cached": cached},
        "units": UNITS,
    }
    buf = io.BytesIO()
    np.savez(
        buf,
        accel=result.accel.astype(dtype),
        controls=result.controls.astype(dtype),
        hull_vertices=result.hull_vertices,
        hull_faces=result.hull_faces.astype(np.int32),
        meta_json=np.array(json.dumps(meta)),
    )
    return buf.getvalue()


@router.post(
    "/envelope",
    response_model=schemas.EnvelopeResponse,
    summary="Sample the feasible (a_X, a_Y, a_psi) set from one initial condition",
    responses={
        200: {
            "content": {"application/octet-stream": {}},
            "description": "JSON, or with format=npz (or Accept: application/octet-stream) an .npz with "
            "accel, controls, hull_vertices, hull_faces, meta_json",
        }
    },
)
async def envelope(
    req: schemas.EnvelopeRequest,
    request: Request,
    runtime: RuntimeDep,
    client: ClientDep,
    format: Literal["json", "npz"] = Query("json", description="npz: binary NumPy archive (for large samples)"),
):
    want_npz = format == "npz" or "application/octet-stream" in request.headers.get("accept", "")
    query = checked_query(runtime, req, want_npz)
    outcome = await runtime.cached_request(
        query, lambda ctx: runtime.envelopes.compute(query, ctx.progress), request.is_disconnected, client
    )
    if outcome is None:
        return Response(status_code=499)
    result, cached = outcome
    # Large answers (10^4..10^5 points) are encoded in a worker thread: the event loop keeps serving.
    if want_npz:
        return Response(
            await run_in_threadpool(npz_bytes, result, req, cached, query.vehicle.name),
            media_type="application/octet-stream",
            headers={"Content-Disposition": 'attachment; filename="envelope.npz"'},
        )
    content = await run_in_threadpool(envelope_content, result, req, cached, query.vehicle.name)
    text = await run_in_threadpool(json.dumps, content, allow_nan=False, separators=(",", ":"))
    return Response(text, media_type="application/json")


def checked_query(runtime, req: schemas.EnvelopeRequest, want_npz: bool, as_job: bool = False) -> EnvelopeQuery:
    """The query of a request within this server's bounds: samples, horizon, JSON size, and (for a
    request, not a job) its estimated cost against the per-request wall-time cap (TooCostly, 413)."""
    limits = runtime.limits
    limits.check_envelope(req.samples, req.horizon_s)
    if not want_npz and req.include_points and req.samples > limits.json_max_samples:
        raise ApiError(
            422,
            "samples",
            f"JSON responses hold at most {limits.json_max_samples} points; "
            f"ask for format=npz or set include_points=false (got {req.samples})",
        )
    query = EnvelopeQuery(
        resolve_vehicle(req.vehicle, runtime.vehicles),
        req.vx,
        req.vy,
        req.mu,
        req.samples,
        req.seed,
        req.horizon_s,
        req.precision,
    )
    if not as_job and runtime.cache.peek(query) is None:
        cost = limits.sampling_cost_s(query.vehicle, req.vx, req.samples, req.horizon_s, req.precision)
        limits.check_cost(cost)
    return query


def envelope_content(result: EnvelopeResult, req: schemas.EnvelopeRequest, cached: bool, vehicle: str) -> dict:
    """The JSON answer, as a plain dict encoded once: validating 10^4 x 3 floats through the response
    model costs more than the cached lookup itself (the schema still documents this shape). The
    vehicle is named as this request named it (a cached cloud may come from an equal vehicle)."""
    return {
        "vehicle": vehicle,
        "vx": req.vx,
        "vy": req.vy,
        "mu": req.mu,
        "samples": req.samples,
        "seed": req.seed,
        "horizon_s": req.horizon_s,
        "summary": {**result.summary(), "cached": cached},
        "hull": {"vertices": result.hull_vertices.tolist(), "faces": result.hull_faces.tolist()},
        "accelerations": result.accel.tolist() if req.include_points else None,
        "units": UNITS,
    }
