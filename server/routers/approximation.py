"""The paper's convex approximation, fitting one (a job) and measuring how well one covers samples."""

from __future__ import annotations

from fastapi import APIRouter, Request
from fastapi.responses import Response

from nearlimits.core.approximation import paper_approximation

from .. import compute, schemas
from ..app import state
from ..cache import request_key
from .envelope import cached_request, check_limits

router = APIRouter(prefix="/api/approximation", tags=["approximation"])


@router.get("/paper", response_model=schemas.Approximation, summary="The paper's constants (Section IV)")
async def paper() -> schemas.Approximation:
    return schemas.Approximation(**paper_approximation().to_dict())


@router.post("/fit", response_model=schemas.JobCreated, status_code=202,
             summary="Fit an approximation over a speed sweep (a job: poll GET /api/jobs/{id})",
             responses={429: {"model": schemas.ErrorResponse}, 501: {"model": schemas.ErrorResponse}})
async def fit(req: schemas.FitRequest, request: Request) -> schemas.JobCreated:
    st = state(request)
    check_limits(st.settings, req.samples)
    compute.resolve_vehicle(req.vehicle)
    compute.core_module("fitting")
    job = st.jobs.submit("fit", lambda ctx: compute.fit(req, ctx))
    return schemas.JobCreated(id=job.id, kind=job.kind, status=job.status, url=f"/api/jobs/{job.id}")


@router.post("/quality", response_model=schemas.QualityResponse,
             summary="Share of sampled accelerations an approximation contains (and core.fitting's figures)",
             responses={501: {"model": schemas.ErrorResponse}})
async def quality(req: schemas.QualityRequest, request: Request):
    st = state(request)
    check_limits(st.settings, req.samples)
    vehicle = compute.resolve_vehicle(req.vehicle)
    approx = compute.resolve_approximation(req.approximation)
    key = request_key("quality", {**req.model_dump(exclude={"vehicle", "approximation"}), "vehicle": vehicle.to_dict(),
                                  "approximation": approx.to_dict()})
    outcome = await cached_request(st, key, lambda ctx: compute.quality(req, ctx), request)
    if outcome is None:
        return Response(status_code=499)
    result, cached = outcome
    return schemas.QualityResponse(**result, cached=cached)
