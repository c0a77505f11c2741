"""``nearlimits export``: the fitted convex approximation for other planners (CasADi, C, JSON, TUM CSV)."""

from __future__ import annotations

from pathlib import Path

import typer

from .options import VEHICLE_HELP

FORMAT_HELP = (
    "casadi: serialized CasADi Function h(v_x, a_x, a_y, a_psi) (casadi.Function.load); "
    "c: generated C source NAME.c plus header NAME.h; json: ellipse/halfspace data (schema in "
    "nearlimits/data/schemas); ggv: TUM ggv.csv; ax-max: TUM ax_max_machines.csv."
)


def register(app: typer.Typer) -> None:
    @app.command()
    def export(
        approximation: str = typer.Option(
            ..., help="Approximation JSON (from `nearlimits fit`), or 'paper' for the paper's published constants."
        ),
        fmt: str = typer.Option(..., "--format", help=FORMAT_HELP),
        out: Path = typer.Option(..., help="Output file (for c: NAME.c, its NAME.h beside it)."),
        vehicle: str | None = typer.Option(
            None, help="ax-max only: write the car's machine limit without air drag (what TUM's velocity profile "
                       "expects; it subtracts the drag itself) instead of a_X^max(v). " + VEHICLE_HELP),
    ) -> None:
        """Export the convex approximation as a constraint h <= 0 for another planner."""
        from nearlimits.core import ParameterError, paper_approximation
        from nearlimits.core.approximation_export import row_names
        from nearlimits.storage import load_approximation, load_vehicle
        from nearlimits.storage.exports import FORMATS
        from nearlimits.storage.exports import export as write

        if fmt not in FORMATS:
            raise ParameterError("format", f"must be one of {', '.join(FORMATS)}, got {fmt!r}")
        approx = paper_approximation() if approximation == "paper" else load_approximation(approximation)
        car = load_vehicle(vehicle, None) if vehicle is not None else None
        paths = write(approx, fmt, out, car)
        rows = len(row_names(approx))
        typer.echo(
            f"wrote {', '.join(str(p) for p in paths)}: {fmt}, {rows} constraint rows "
            f"(alpha {approx.alpha_mps2:.2f}, beta {approx.beta_mps2:.2f} m/s^2)"
        )
