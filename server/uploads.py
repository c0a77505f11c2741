"""What every upload route (tracks, vehicles, tires) does around its store: read at most the
bound (413 beyond it), take the client's bare file name, and store off the event loop, a full
store answering 507."""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from fastapi import UploadFile
from fastapi.concurrency import run_in_threadpool

from nearlimits.storage.vehicles import StoreFull

from .errors import ApiError


async def read_upload(file: UploadFile, limit: int) -> bytes:
    """The uploaded file's bytes, or a 413 naming the bound (never more than ``limit`` + 1 read)."""
    data = await file.read(limit + 1)
    if len(data) > limit:
        raise ApiError(413, "file", f"must be at most {limit} bytes (NEARLIMITS_MAX_UPLOAD_BYTES)")
    return data


def client_filename(file: UploadFile, default: str) -> str:
    """The client's file name without folders (used for its ending and in messages, never as a path)."""
    return (file.filename or default).replace("\\", "/").rsplit("/", 1)[-1][:128] or default


async def store_upload(add: Callable[..., Any], *args: Any) -> Any:
    """``add(*args)`` (a store's add) on a worker thread; a full store is the API's 507."""
    try:
        return await run_in_threadpool(add, *args)
    except StoreFull as exc:
        raise ApiError(507, "file", str(exc)) from None
