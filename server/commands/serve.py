"""``nearlimits serve``: the API, landing page and viser 3D views in one process (uvicorn, one worker)."""

from __future__ import annotations

import errno
import socket
from pathlib import Path

import typer


def _check_port_free(host: str, port: int) -> None:
    from nearlimits.core import ParameterError

    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    with socket.socket(family, socket.SOCK_STREAM) as sock:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        try:
            sock.bind((host, port))
        except OSError as exc:
            if exc.errno == errno.EADDRINUSE:
                raise ParameterError(
                    "port", f"{port} is already in use on {host}; choose another with --port"
                ) from None
            raise ParameterError("host", f"cannot listen on {host}:{port}: {exc.strerror}") from None


def _settings(**overrides):
    from pydantic import ValidationError

    from nearlimits.core import ParameterError
    from nearlimits.server.settings import Settings

    try:
        return Settings(**{k: v for k, v in overrides.items() if v is not None})
    except ValidationError as exc:
        err = exc.errors()[0]
        raise ParameterError(".".join(str(p) for p in err["loc"]) or "settings", err["msg"]) from None


def viewer_lines(settings, handle, public_host: str, port: int) -> list[str]:
    """What to print about the 3D views, including viser silently moving off a taken port."""
    if handle is None:
        return ["3D views: not available (disabled with --no-viewer or NEARLIMITS_ENABLE_VIEWER=false)"]
    path = getattr(handle, "url_path", "/viewer/")
    lines = [f"3D views:     http://{public_host}:{port}{path}  (viser itself on port {handle.port})"]
    if handle.port != settings.viewer_port:
        lines.append(
            f"note: viser's port {settings.viewer_port} was taken, so it moved to {handle.port} "
            f"(set NEARLIMITS_VIEWER_PORT or --viewer-port to choose)"
        )
    return lines


def register(app: typer.Typer) -> None:
    @app.command()
    def serve(
        host: str | None = typer.Option(
            None, help="Interface to bind (default 127.0.0.1; 0.0.0.0 to expose, e.g. in Docker)."
        ),
        port: int | None = typer.Option(None, help="HTTP port for the API, landing page and /viewer/ (default 8000)."),
        viewer_port: int | None = typer.Option(
            None, help="Port asked of viser (default 8080; it moves up when taken)."
        ),
        data_dir: Path | None = typer.Option(None, help="Folder for uploaded tracks and job results."),
        no_viewer: bool = typer.Option(False, "--no-viewer", help="Serve the API only."),
        log_level: str = typer.Option("info", help="uvicorn log level (critical, error, warning, info, debug)."),
    ) -> None:
        """Start the dashboard: REST API (/docs), landing page (/) and 3D views (/viewer/). Ctrl-C stops it."""
        import uvicorn

        from nearlimits.server.app import create_app

        settings = _settings(
            host=host, port=port, viewer_port=viewer_port, data_dir=data_dir, enable_viewer=False if no_viewer else None
        )
        _check_port_free(settings.host, settings.port)
        application = create_app(settings)
        handle = application.state.viewer
        shown = "127.0.0.1" if settings.host in ("0.0.0.0", "::", "") else settings.host
        typer.echo(f"nearlimits serving on http://{shown}:{settings.port}/  (bound to {settings.host})")
        typer.echo(f"API docs:     http://{shown}:{settings.port}/docs")
        for line in viewer_lines(settings, handle, shown, settings.port):
            typer.echo(line)
        typer.echo("Press Ctrl-C to stop.")
        config = uvicorn.Config(
            application, host=settings.host, port=settings.port, workers=1, log_level=log_level.lower(), lifespan="on"
        )
        server = uvicorn.Server(config)
        try:
            server.run()
        except KeyboardInterrupt:  # uvicorn re-raises the captured Ctrl-C after a clean shutdown
            pass
        finally:
            if handle is not None:
                try:
                    handle.stop()
                except Exception:  # already stopped by the lifespan
                    pass
        typer.echo("nearlimits: stopped")
