"""``nearlimits raceline``: the minimum-curvature or minimum-time race line of a circuit with its
QSS speed profile, written as TUM's ``traj_race_cl.csv`` plus a JSON summary beside it."""

from __future__ import annotations

from pathlib import Path

import typer

from .options import TIRE_HELP, VEHICLE_HELP

METHODS = ("mincurv", "mintime")


def compute_raceline(track, vehicle, approximation, method: str = "mincurv", mu: float | None = None,
                     margin_m: float = 0.15, step_m: float = 4.0, drive_curve: bool = True):
    """The race line of ``track`` for ``vehicle`` (``method`` 'mincurv' or 'mintime') on a road of
    friction ``mu`` (None: the approximation's own), with the centreline's QSS lap for comparison:
    ``services.racelines.compute_line``, the API job's computation (``drive_curve``: see
    ``RaceLineInputs``)."""
    from nearlimits.services.racelines import RaceLineInputs, compute_line

    return compute_line(RaceLineInputs(track, vehicle, approximation, method, mu, margin_m, step_m,
                                       drive_curve=drive_curve))


def write_outputs(out: Path, line, base, track_name: str, vehicle_name: str) -> Path:
    """Write the TUM CSV at ``out`` and the JSON summary beside it (same name, .json); returns the JSON path."""
    from nearlimits.core import ParameterError
    from nearlimits.services.racelines import csv_text
    from nearlimits.storage import write_json, write_text

    out = Path(out)
    if out.suffix.lower() != ".csv":
        raise ParameterError("out", f"must be a .csv file (the JSON summary goes beside it), got {str(out)!r}")
    write_text(out, csv_text(line, track_name, vehicle_name))  # the API job's CSV, byte for byte
    summary = line.summary()
    summary.update(track=track_name, vehicle=vehicle_name, centreline_lap_time_s=base.lap_time_s,
                   trajectory_csv=out.name, heading_convention="psi_rad in the CSV: 0 = north (+y), counter-clockwise")
    json_path = out.with_suffix(".json")
    write_json(json_path, summary)
    return json_path


def register(app: typer.Typer) -> None:
    @app.command()
    def raceline(
        track: str | None = typer.Option(
            None, help="Circuit: a shipped name (e.g. Monza) or a TUM CSV file (default: Spielberg)."),
        vehicle: str | None = typer.Option(None, help=VEHICLE_HELP),
        tire: Path | None = typer.Option(None, help=TIRE_HELP),
        approximation: Path | None = typer.Option(
            None, help="Convex approximation JSON (default: the paper's constants)."),
        method: str = typer.Option(
            "mincurv", help="mincurv (minimum-curvature QP) or mintime (minimum-time OCP on the 2DI)."),
        mu: float | None = typer.Option(
            None, help="Road friction coefficient, 0.05 to 1.5 (default: the approximation's, 1)."),
        margin: float = typer.Option(0.15, help="Kept between the tires and each track edge, m (0 to 5)."),
        step: float = typer.Option(4.0, help="Grid step of the minimum-time OCP, m (1 to 20)."),
        drive_curve: bool = typer.Option(
            True, help="Cap a_X^max by the car's straight-line drive at speed (torque less drag); "
                       "--no-drive-curve: the approximation alone, as in the paper."),
        out: Path = typer.Option(..., help="Output TUM traj_race_cl.csv (s_m; x_m; y_m; psi_rad; kappa_radpm; "
                                           "vx_mps; ax_mps2); the JSON summary goes beside it (.json)."),
    ) -> None:
        """Race line and QSS speed profile of a circuit (TUM trajectory CSV + JSON summary)."""
        from nearlimits.core import ParameterError
        from nearlimits.core.approximation import paper_approximation
        from nearlimits.storage import load_approximation, load_track, load_vehicle

        if Path(out).suffix.lower() != ".csv":
            raise ParameterError("out", f"must be a .csv file (the JSON summary goes beside it), got {str(out)!r}")
        car = load_vehicle(vehicle, tire)
        trk = load_track(track)
        approx = load_approximation(approximation) if approximation is not None else paper_approximation()
        line, base = compute_raceline(trk, car, approx, method, mu, margin, step, drive_curve)
        json_path = write_outputs(out, line, base, trk.name, car.name)
        extra = ""
        if method == "mintime":
            extra = (f", OCP lap {line.info['ocp_lap_time_s']:.2f} s in {line.info['solve_time_s']:.1f} s "
                     f"({line.info['iterations']} iterations)")
        typer.echo(f"wrote {out} and {json_path}: {method} line on {trk.name}, QSS lap {line.lap_time_s:.2f} s "
                   f"(centreline {base.lap_time_s:.2f} s){extra}, mu {line.mu:g}")
