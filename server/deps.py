"""FastAPI dependencies: the process's :class:`~nearlimits.services.Runtime` and the settings.

``create_app`` stores both on ``app.state``; routes declare ``runtime: RuntimeDep`` (and
``settings: SettingsDep``) instead of importing the app, so no router imports ``app.py``.
"""

from __future__ import annotations

from typing import Annotated, Any

from fastapi import Depends, Request

from nearlimits.services import Runtime

from .settings import Settings


def get_runtime(request: Request) -> Runtime:
    return request.app.state.runtime


def get_settings(request: Request) -> Settings:
    return request.app.state.settings


def get_viewer(request: Request) -> Any:
    """The viewer's handle (server.viewer.ViewerHandle), or None when the viewer is off."""
    return getattr(request.app.state, "viewer", None)


RuntimeDep = Annotated[Runtime, Depends(get_runtime)]
SettingsDep = Annotated[Settings, Depends(get_settings)]
ViewerDep = Annotated[Any, Depends(get_viewer)]
