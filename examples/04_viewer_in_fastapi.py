"""Viewer inside FastAPI: one port for an API and the 3D views (what ``nearlimits serve`` does).

attach_viewer starts viser in this process, serves its page at /viewer/ and relays the page's
websocket to viser, so http://127.0.0.1:8000/viewer/ works through the API's port alone (handy
behind Docker's single EXPOSE or a reverse proxy).

    .venv/bin/python examples/04_viewer_in_fastapi.py
"""

from __future__ import annotations

import uvicorn
from fastapi import FastAPI

from nearlimits.server.viewer import attach_viewer
from nearlimits.services import Runtime


class Settings:
    viewer_port = 8080  # asked of viser; the handle reports where it really went


def main() -> None:
    app = FastAPI(title="my envelope service")

    @app.get("/hello")
    def hello() -> dict:
        return {"viewer": "/viewer/"}

    handle = attach_viewer(app, Runtime.create(), Settings())  # the viewer's jobs, cache and tracks
    print(handle.describe())
    try:
        uvicorn.run(app, host="127.0.0.1", port=8000, workers=1)  # one worker: viser lives here
    finally:
        handle.stop()


if __name__ == "__main__":
    main()
