"""Circuits: the shipped TUM tracks and uploads of TUM-format CSV files (bounded in bytes, points
and length; deletable). Track details (10^4 points per array) are encoded off the event loop."""

from __future__ import annotations

import json
import re

from fastapi import APIRouter, File, Form, Path, UploadFile
from fastapi.concurrency import run_in_threadpool
from fastapi.responses import Response

from .. import schemas
from ..deps import RuntimeDep
from ..errors import ApiError
from ..uploads import read_upload, store_upload

router = APIRouter(prefix="/api/tracks", tags=["tracks"])

_PRINTABLE = re.compile(r"[^\w .()+-]")


def _detail(track_id: str, name: str, source: str, track) -> bytes:
    """The TrackDetail JSON of a track, encoded once (run it in a worker thread)."""
    pinch, pinch_s = track.frenet_pinch()
    body = dict(
        id=track_id,
        name=name,
        source=source,
        length_m=float(track.length_m),
        n_points=int(len(track.x_m)),
        s_m=track.s_m.tolist(),
        x_m=track.x_m.tolist(),
        y_m=track.y_m.tolist(),
        w_left_m=track.w_left_m.tolist(),
        w_right_m=track.w_right_m.tolist(),
        left_edge=track.left_edge.tolist(),
        right_edge=track.right_edge.tolist(),
        frenet_pinch=round(pinch, 4),
        frenet_pinch_s_m=round(pinch_s, 1),
    )
    return json.dumps(body, allow_nan=False, separators=(",", ":")).encode()


def _json(data: bytes, status: int = 200) -> Response:
    return Response(data, status_code=status, media_type="application/json")


@router.get("", response_model=list[schemas.TrackSummary], summary="Shipped and uploaded circuits")
async def list_tracks(runtime: RuntimeDep) -> list[schemas.TrackSummary]:
    """From the store's index: no upload is parsed, an unreadable one is listed with no length."""
    rows = await run_in_threadpool(runtime.tracks.summaries)
    return [schemas.TrackSummary(id=i, name=n, source=src, length_m=length) for i, n, src, length in rows]


@router.get(
    "/{track_id}",
    response_model=schemas.TrackDetail,
    summary="Centreline, widths and edges of one circuit",
    responses={404: {"model": schemas.ErrorResponse}},
)
async def get_track(
    runtime: RuntimeDep, track_id: str = Path(..., pattern=schemas.TRACK_ID_PATTERN)
) -> schemas.TrackDetail:
    name, source, _ = await run_in_threadpool(runtime.tracks.find, track_id)
    track = await run_in_threadpool(runtime.tracks.load, track_id)
    return _json(await run_in_threadpool(_detail, track_id, name, source, track))


@router.post(
    "",
    response_model=schemas.TrackDetail,
    status_code=201,
    summary="Upload a TUM racetrack-database CSV (x_m,y_m,w_tr_right_m,w_tr_left_m)",
    responses={
        413: {"model": schemas.ErrorResponse},
        403: {"model": schemas.ErrorResponse},
        507: {"model": schemas.ErrorResponse},
    },
)
async def upload_track(
    runtime: RuntimeDep,
    file: UploadFile = File(..., description="CSV text, UTF-8; the server picks the stored file name"),
    name: str | None = Form(None, max_length=64, description="Display name (default: the uploaded file's stem)"),
) -> schemas.TrackDetail:
    data = await read_upload(file, runtime.limits.max_upload_bytes)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise ApiError(422, "file", "must be UTF-8 text (a TUM CSV: x_m,y_m,w_tr_right_m,w_tr_left_m)") from None
    stem = (file.filename or "track").replace("\\", "/").rsplit("/", 1)[-1].rsplit(".", 1)[0]
    display = _PRINTABLE.sub("", (name or stem)).strip()[:64] or "uploaded track"
    track_id, track = await store_upload(runtime.tracks.add, text, display)
    return _json(await run_in_threadpool(_detail, track_id, display, "uploaded", track), 201)


@router.delete(
    "/{track_id}",
    status_code=204,
    summary="Delete an uploaded circuit (shipped ones stay)",
    responses={404: {"model": schemas.ErrorResponse}, 422: {"model": schemas.ErrorResponse}},
)
async def delete_track(runtime: RuntimeDep, track_id: str = Path(..., pattern=schemas.TRACK_ID_PATTERN)) -> Response:
    await run_in_threadpool(runtime.tracks.delete, track_id)
    return Response(status_code=204)
