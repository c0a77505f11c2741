"""``nearlimits check``: judge anyone's trajectory against the 9-DoF car (docs/checking.md)."""

from __future__ import annotations

import sys
from pathlib import Path

import typer

from .options import TIRE_HELP, VEHICLE_HELP
from .progress import progress_bar

CLI_MAX_BYTES = 200_000_000
"""Largest trajectory file the command line reads, bytes (a local file: far above the server's bound)."""


def run_check(
    traj_path: Path,
    out: Path,
    track: str | None = None,
    vehicle: str | None = None,
    mu: float = 1.0,
    simulate: bool = True,
    approximation: Path | None = None,
    hull: bool = False,
    qss_share: float = 1.0,
    closed: bool | None = None,
    progress=None,
    lateral_limit_m: float = 1.0,
    speed_tolerance: float = 0.10,
    tire: Path | None = None,
) -> dict:
    """Read the trajectory (and track), check it, write ``out`` (JSON) and the Markdown beside it.

    A race line without speeds gets the QSS profile of ``qss_share`` of the approximation at mu;
    ``tire``: a .tir file whose tire replaces the vehicle's.
    Returns the report's dict without the per-point arrays, plus the paths written.
    """
    from nearlimits.core.approximation import paper_approximation
    from nearlimits.services.checks import CheckInputs, check
    from nearlimits.services.work import WorkContext
    from nearlimits.storage import load_approximation, load_track, load_vehicle, read_text, write_json, write_text

    inputs = CheckInputs(
        text=read_text(traj_path, "trajectory"),
        vehicle=load_vehicle(vehicle, tire),
        approximation=load_approximation(approximation) if approximation is not None else paper_approximation(),
        name=str(traj_path),
        mu=mu,
        track=load_track(track) if track is not None else None,
        simulate=simulate,
        hull=hull,
        qss_share=qss_share,
        closed=closed,
        max_bytes=CLI_MAX_BYTES,
        lateral_limit_m=lateral_limit_m,
        speed_tolerance=speed_tolerance,
    )
    # The API job's work, run here: the same parsing, QSS rule for files without speeds and report.
    result = check(inputs, WorkContext(on_progress=progress))
    markdown = result.pop("markdown")
    out = Path(out)
    md_path = out.with_suffix(".md")
    write_json(out, result)
    write_text(md_path, markdown)
    summary = {k: v for k, v in result.items() if k != "points"}
    summary.update(json_path=str(out), markdown_path=str(md_path))
    return summary


def register(app: typer.Typer) -> None:
    @app.command()
    def check(
        traj: Path = typer.Argument(
            ...,
            help="Trajectory file: TUM traj_race CSV, x_m,y_m race line, time series "
            "CSV/JSON (t_s, x_m, y_m[, psi_rad, vx_mps]) or a drive's replay JSON.",
        ),
        out: Path = typer.Option(..., help="Report JSON to write (the Markdown summary goes beside it, .md)."),
        track: str | None = typer.Option(
            None, help="TUM racetrack CSV or shipped circuit name: also check the footprint against its edges."
        ),
        vehicle: str | None = typer.Option(None, help=VEHICLE_HELP),
        tire: Path | None = typer.Option(None, help=TIRE_HELP),
        mu: float = typer.Option(1.0, help="Road friction coefficient (0.05 to 1.5)."),
        simulate: bool = typer.Option(True, "--simulate/--no-simulate", help="Also drive it on the 9-DoF car."),
        approximation: Path | None = typer.Option(None, help="Convex approximation JSON (default: the paper's)."),
        hull: bool = typer.Option(
            False,
            "--hull/--no-hull",
            help="Also compare with sampled envelopes' hulls (one sampling per 5 m/s speed bin).",
        ),
        qss_share: float = typer.Option(
            1.0, help="Race lines without speeds: QSS profile at this share of the limits."
        ),
        closed: bool | None = typer.Option(
            None, "--closed/--open", help="Loop or open segment (default: from the format, or the points' ends)."
        ),
        lateral_limit: float = typer.Option(1.0, help="Driven: lateral error beyond which it is not followed, m."),
        speed_tolerance: float = typer.Option(
            0.10,
            help="Driven: speed error (share of the planned speed, at least of 10 m/s) beyond which not followed.",
        ),
    ) -> None:
        """Check a trajectory: the accelerations it asks against the car's limits, and a drive on the 9-DoF car."""
        with progress_bar(f"driving {traj.name}", simulate and sys.stderr.isatty()) as progress:
            s = run_check(
                traj,
                out,
                track,
                vehicle,
                mu,
                simulate,
                approximation,
                hull,
                qss_share,
                closed,
                progress,
                lateral_limit,
                speed_tolerance,
                tire,
            )
        w = s["worst_point"]
        drive = s["drive"]
        lost = "" if drive is None or drive["time_lost_s"] is None else f", time lost {drive['time_lost_s']:+.2f} s"
        typer.echo(
            f"{'FEASIBLE' if s['feasible'] else 'NOT FEASIBLE'}: worst {100 * w['usage']:.0f} % of "
            f"{w['constraint']} at s = {w['s_m']:.1f} m, {len(s['segments'])} segment(s) over 100 % "
            f"({100 * s['over_limit_share']:.1f} % of the lap){lost}; wrote {s['json_path']}, {s['markdown_path']}"
        )
        for reason in s["reasons"][:5]:
            typer.echo(f"  - {reason}")
