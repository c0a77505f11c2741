"""FastAPI dependencies: the process's :class:`~nearlimits.services.Runtime` and the settings.

``create_app`` stores both on ``app.state``; routes declare ``runtime: RuntimeDep`` (and
``settings: SettingsDep``) instead of importing the app, so no router imports ``app.py``.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import Depends, Request

from nearlimits.services import Runtime

from .clients import client_id
from .settings import Settings


def get_runtime(request: Request) -> Runtime:
    return request.app.state.runtime


def get_settings(request: Request) -> Settings:
    return request.app.state.settings


def get_viewer(request: Request) -> Any:
    """The viewer's handle (server.viewer.ViewerHandle), or None when the viewer is off."""
    return getattr(request.app.state, "viewer", None)


def get_client(request: Request) -> str:
    """Who sent the request, for the per-client bounds (remote address, or the trusted proxy's
    X-Forwarded-For entry with NEARLIMITS_TRUST_FORWARDED_FOR)."""
    return client_id(request.scope, request.app.state.settings.trust_forwarded_for)


RuntimeDep = Annotated[Runtime, Depends(get_runtime)]
SettingsDep = Annotated[Settings, Depends(get_settings)]
ViewerDep = Annotated[Any, Depends(get_viewer)]
ClientDep = Annotated[str, Depends(get_client)]
