"""``nearlimits export``: the fitted convex approximation for other planners (CasADi, C, JSON, TUM CSV)."""

from __future__ import annotations

from pathlib import Path

import typer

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
    ) -> None:
        """Export the convex approximation as a constraint h <= 0 for another planner."""
        from nearlimits.core import ParameterError, paper_approximation
        from nearlimits.core.approximation_export import row_names
        from nearlimits.storage import load_approximation
        from nearlimits.storage.exports import FORMATS
        from nearlimits.storage.exports import export as write

        if fmt not in FORMATS:
            raise ParameterError("format", f"must be one of {', '.join(FORMATS)}, got {fmt!r}")
        approx = paper_approximation() if approximation == "paper" else load_approximation(approximation)
        paths = write(approx, fmt, out)
        rows = len(row_names(approx))
        typer.echo(
            f"wrote {', '.join(str(p) for p in paths)}: {fmt}, {rows} constraint rows "
            f"(alpha {approx.alpha_mps2:.2f}, beta {approx.beta_mps2:.2f} m/s^2)"
        )
