"""The ``nearlimits`` command line: one module per subcommand group in ``server/commands``.

Every user mistake exits with status 2 and a one-line reason on stderr, never a traceback. The
command modules import core, storage and services inside each command, so ``nearlimits --help``
answers without loading JAX.
"""

from __future__ import annotations

import sys

import typer

from .commands import check, drive, envelope, export, raceline, serve, simulate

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


# Each module defines ``register(app)``.
COMMAND_MODULES = (simulate, envelope, drive, raceline, check, export, serve)

for _module in COMMAND_MODULES:
    _module.register(app)


def main() -> None:
    """Console-script entry point: user errors become one line on stderr and exit status 2."""
    try:
        app(standalone_mode=False)
    except ValueError as exc:
        # NearLimitsError (a ValueError) is looked up only once a command has loaded the core, so
        # that --help does not import JAX; before that, no NearLimitsError can have been raised.
        errors = sys.modules.get("nearlimits.core._errors")
        if errors is None or not isinstance(exc, errors.NearLimitsError):
            raise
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
