"""The paper's convex approximation, fitting one (a job) and measuring how well one covers samples."""

from __future__ import annotations

import numpy as np
from fastapi import APIRouter, Request
from fastapi.responses import Response

from nearlimits.core.approximation import paper_approximation
from nearlimits.services import EnvelopeQuery, fits, request_key
from nearlimits.services.inputs import resolve_approximation, resolve_vehicle

from .. import schemas
from ..deps import ClientDep, RuntimeDep

router = APIRouter(prefix="/api/approximation", tags=["approximation"])


@router.get("/paper", response_model=schemas.Approximation, summary="The paper's constants (Section IV)")
async def paper() -> schemas.Approximation:
    return schemas.Approximation(**paper_approximation().to_dict())


@router.post(
    "/fit",
    response_model=schemas.JobCreated,
    status_code=202,
    summary="Fit an approximation over a speed sweep (a job: poll GET /api/jobs/{id})",
    responses={429: {"model": schemas.ErrorResponse}},
)
async def fit(req: schemas.FitRequest, runtime: RuntimeDep, client: ClientDep) -> schemas.JobCreated:
    runtime.limits.check_envelope(req.samples)
    vehicle = resolve_vehicle(req.vehicle, runtime.vehicles)
    speeds = tuple(float(v) for v in np.linspace(req.v_min, req.v_max, req.speeds))
    job = runtime.jobs.submit(
        "fit",
        lambda ctx: fits.fit(vehicle, req.samples, req.seed, req.mu, speeds, ctx, runtime.fitter),
        client,
        expires_idle=True,
    )
    return schemas.JobCreated(id=job.id, kind=job.kind, status=job.status, url=f"/api/jobs/{job.id}")


@router.post(
    "/quality",
    response_model=schemas.QualityResponse,
    summary="Share of sampled accelerations an approximation contains (and core.fitting's figures)",
)
async def quality(req: schemas.QualityRequest, request: Request, runtime: RuntimeDep, client: ClientDep):
    runtime.limits.check_envelope(req.samples)
    vehicle = resolve_vehicle(req.vehicle, runtime.vehicles)
    approx = resolve_approximation(req.approximation.model_dump() if req.approximation is not None else None)
    # The vehicle's name is a label, not a parameter: it stays out of the key (as it must stay out
    # of the compile key), and the answer names the vehicle as this request did.
    params = {k: v for k, v in vehicle.to_dict().items() if k != "name"}
    key = request_key(
        "quality",
        {**req.model_dump(exclude={"vehicle", "approximation"}), "vehicle": params, "approximation": approx.to_dict()},
    )
    query = EnvelopeQuery(vehicle, req.vx, req.vy, req.mu, req.samples, req.seed)
    if runtime.cache.peek(key) is None:
        limits = runtime.limits
        limits.check_cost(limits.sampling_cost_s(vehicle, req.vx, req.samples, query.horizon_s), "this quality check")
    outcome = await runtime.cached_request(
        key, lambda ctx: fits.quality(query, approx, ctx, runtime.sampler), request.is_disconnected, client
    )
    if outcome is None:
        return Response(status_code=499)
    result, cached = outcome
    return schemas.QualityResponse(**{**result, "vehicle": vehicle.name}, cached=cached)
