"""The ``nearlimits`` command line: one module per subcommand group in ``server/commands``.

Every user mistake exits with status 2 and a one-line reason on stderr, never a traceback.
"""

from __future__ import annotations

import importlib
import sys

import typer

app = typer.Typer(
    name="nearlimits",
    help="Near-limits trajectory planning: 9-DoF model, acceleration envelopes, MPC planners, dashboard.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)

@app.callback()
def _root() -> None:
    """Near-limits trajectory planning (Altche, Polack & de La Fortelle, IEEE IV 2017)."""


# Each module defines ``register(app)``. A group still being written is simply absent.
COMMAND_MODULES = ("simulate", "envelope", "drive", "serve")

for _name in COMMAND_MODULES:
    try:
        _module = importlib.import_module(f"nearlimits.server.commands.{_name}")
    except ModuleNotFoundError as exc:  # only skip a module that does not exist yet
        if exc.name != f"nearlimits.server.commands.{_name}":
            raise
        continue
    _module.register(app)


def main() -> None:
    """Console-script entry point: user errors become one line on stderr and exit status 2."""
    from nearlimits.core import NearLimitsError

    try:
        app(standalone_mode=False)
    except NearLimitsError as exc:
        print(f"nearlimits: error: {exc}", file=sys.stderr)
        raise SystemExit(2) from None
    except typer.Abort:
        print("nearlimits: aborted", file=sys.stderr)
        raise SystemExit(130) from None
    except Exception as exc:
        # Usage errors (typer vendors click): they carry their own message and exit code.
        if hasattr(exc, "exit_code") and hasattr(exc, "format_message"):
            print(f"nearlimits: error: {exc.format_message()}", file=sys.stderr)
            raise SystemExit(exc.exit_code) from None
        if type(exc).__name__ == "Exit" and hasattr(exc, "exit_code"):
            raise SystemExit(exc.exit_code) from None
        raise


if __name__ == "__main__":
    main()
