"""``nearlimits drive`` (one closed-loop run) and ``nearlimits compare`` (the paper's Table I, Figs. 8-9)."""

from __future__ import annotations

import math
import sys
from pathlib import Path

import typer

from .options import MU_HELP, TIRE_HELP, VEHICLE_HELP, VIABILITY_HELP
from .progress import progress_bar

PAPER_TABLE_I = {
    "2di": {"avg_compute_ms": 59.8, "rms_lateral_error_m": 0.25, "max_lateral_error_m": 0.70},
    "kinematic": {"avg_compute_ms": 57.8, "rms_lateral_error_m": 0.16, "max_lateral_error_m": 0.95},
}
"""The paper's Table I (Spielberg, with obstacles), written beside ours."""


def _check_planner(planner: str) -> str:
    from nearlimits.core import ParameterError
    from nearlimits.core.planners import PLANNER_NAMES

    if planner not in PLANNER_NAMES:
        raise ParameterError("planner", f"must be one of {', '.join(PLANNER_NAMES)}, got {planner!r}")
    return planner


def _check_viability(viability: str) -> str:
    from nearlimits.core import ParameterError
    from nearlimits.core.planners.viability import VIABILITY_SOURCES

    if viability not in VIABILITY_SOURCES:
        raise ParameterError("viability", f"must be one of {', '.join(VIABILITY_SOURCES)}, got {viability!r}")
    return viability


def _check_laps(laps: int) -> int:
    from nearlimits.core import ParameterError

    if not 1 <= laps <= 50:
        raise ParameterError("laps", f"must be an integer in [1, 50], got {laps}")
    return laps


def run_compare(
    track,
    out_dir: Path,
    laps: int = 1,
    segment_m: float | None = None,
    obstacles=None,
    vehicle=None,
    approximation=None,
    progress_enabled: bool | None = None,
    mu: float = 1.0,
    viability: str = "centreline",
) -> dict:
    """Both planners, without and with obstacles (the compare service, as the API's compare job
    runs it) on a road of friction ``mu`` (plant and planners): Table I (table1.md, table1.json),
    Figs. 8 and 9, and the four replays."""
    from nearlimits.services import WorkContext
    from nearlimits.services.drives import DriveInputs, compare
    from nearlimits.storage import default_obstacles, write_json, write_text
    from nearlimits.web.drive_figures import compute_time_figure, gg_lap_figure, speed_figure, table1_markdown

    if obstacles is None:
        obstacles = default_obstacles(track)
    enabled = sys.stderr.isatty() if progress_enabled is None else progress_enabled
    rows = []
    for with_obstacles in (False, True):
        inputs = DriveInputs(
            track,
            vehicle=vehicle,
            laps=laps,
            obstacles=tuple(obstacles) if with_obstacles else (),
            approximation=approximation,
            distance_m=segment_m,
            mu=mu,
            viability=viability,
        )
        with progress_bar(f"both planners, {'obstacles' if with_obstacles else 'clear'}", enabled) as bar:
            result = compare(inputs, WorkContext(on_progress=bar))
        for planner, run in result["runs"].items():
            rows.append({"planner": planner, "obstacles": with_obstacles, "metrics": run["metrics"]})
            write_json(out_dir / f"replay-{planner}{'-obstacles' if with_obstacles else ''}.json", run["replay"])
            if planner == "2di" and not with_obstacles:
                gg_run = (run, inputs)  # fig_gg.png: the proposed planner's (flying) lap, no obstacles
    scope = f"{laps} lap(s)" if segment_m is None else f"{segment_m:.0f} m segment"
    first = rows[0]["metrics"]
    md = [
        "# Table I (measured)",
        "",
        f"Track {track.name}, {scope}, mu {mu:g}, replanning at {first['replan_hz']:g} Hz "
        f"(deadline {first['deadline_ms']:g} ms), horizon 3 s, step 0.2 s. "
        "Lateral error: plant CoM to the executed plan's path.",
        "",
        table1_markdown(rows),
    ]
    write_text(out_dir / "table1.md", "\n".join(md))
    summary = [
        {
            "planner": r["planner"],
            "obstacles": r["obstacles"],
            "metrics": {k: v for k, v in r["metrics"].items() if k not in ("speed_profile", "compute_time")},
        }
        for r in rows
    ]
    write_json(
        out_dir / "table1.json",
        {"track": track.name, "laps": laps, "segment_m": segment_m, "mu": mu, "rows": summary, "paper": PAPER_TABLE_I},
    )
    clear = {r["planner"]: r["metrics"] for r in rows if not r["obstacles"]}
    obst = {r["planner"]: r["metrics"] for r in rows if r["obstacles"]}
    speed_figure(
        clear, out_dir / "fig8_speed.png", title=f"Fig. 8: achieved speed on {track.name}, both planners (no obstacles)"
    )
    compute_time_figure(
        obst,
        out_dir / "fig9_compute_time.png",
        deadline_ms=first["deadline_ms"],
        title=f"Fig. 9: compute time per replan with {len(obstacles)} obstacles, {track.name}",
    )
    gg_lap_figure(*gg_run, out_dir / "fig_gg.png")
    return {"rows": summary, "dir": str(out_dir)}


# register() is long because each command declares its typer options inline (one per flag, with its
# help text); the work of each command is a few lines calling storage and services.
def register(app: typer.Typer) -> None:
    @app.command()
    def drive(
        planner: str = typer.Option(..., help="Planner: 2di (the paper's constrained double integrator) or kinematic."),
        out: Path = typer.Option(..., help="Metrics JSON file to write."),
        track: Path | None = typer.Option(None, help="TUM racetrack CSV (default: the shipped Spielberg)."),
        laps: int = typer.Option(1, help="Laps to drive (1 to 50)."),
        obstacles: Path | None = typer.Option(None, help='Obstacles JSON: {"obstacles": [{s_m, n_m, radius_m}]}.'),
        approximation: Path | None = typer.Option(
            None, help="Convex approximation JSON (default: the paper's constants)."
        ),
        replay: Path | None = typer.Option(None, help="Replay log JSON (default: next to --out, <out>.replay.json)."),
        vehicle: str | None = typer.Option(None, help=VEHICLE_HELP),
        tire: Path | None = typer.Option(None, help=TIRE_HELP),
        segment_m: float | None = typer.Option(None, help="Drive this distance (m) instead of whole laps."),
        replan_hz: float = typer.Option(10.0, help="Replanning rate, Hz (its period is the deadline)."),
        mu: float = typer.Option(1.0, help=MU_HELP),
        viability: str = typer.Option("centreline", help=VIABILITY_HELP),
        quiet: bool = typer.Option(False, help="No progress bar."),
    ) -> None:
        """Drive the 9-DoF car round a circuit with an MPC planner; write metrics and a replay log."""
        from nearlimits.services import WorkContext
        from nearlimits.services.drives import DriveInputs
        from nearlimits.services.drives import drive as run_drive
        from nearlimits.storage import load_approximation, load_obstacles, load_track, load_vehicle, write_json

        _check_planner(planner)
        _check_laps(laps)
        car = load_vehicle(vehicle, tire)
        trk = load_track(track)
        obs = load_obstacles(obstacles) if obstacles is not None else ()
        approx = load_approximation(approximation) if approximation is not None else None
        replay_path = replay if replay is not None else out.with_name(out.stem + ".replay.json")
        _check_viability(viability)
        inputs = DriveInputs(trk, planner, car, laps, obs, approx, replan_hz, distance_m=segment_m, mu=mu,
                             viability=viability)
        with progress_bar(f"{planner} on {trk.name}", not quiet and sys.stderr.isatty()) as bar:
            res = run_drive(inputs, WorkContext(on_progress=bar))
        write_json(replay_path, res["replay"])
        metrics = dict(res["metrics"], replay_path=str(replay_path))
        write_json(out, metrics)
        m = metrics
        lap = (
            f"lap {m['lap_time_s']:.2f} s"
            if m["lap_time_s"] is not None
            else f"{m['distance_m']:.0f} m in {m['sim_time_s']:.1f} s"
        )
        typer.echo(
            f"wrote {out} ({m['end_reason']}): {lap}, violations {m['track_violations']}, "
            f"collisions {m['collisions']}, "
            f"solve median {m['solve_time_ms']['median']:.1f} ms / max {m['solve_time_ms']['max']:.1f} ms, "
            f"missed deadlines {m['missed_deadlines']}, RMS lateral error {m['rms_lateral_error_m']:.3f} m, "
            f"max a_y {m['max_lateral_accel_g']:.2f} g; replay {replay_path}"
        )

    @app.command()
    def compare(
        out: Path = typer.Option(
            ..., help="Output folder (table1.md, table1.json, fig8_speed.png, fig9_compute_time.png)."
        ),
        track: Path | None = typer.Option(None, help="TUM racetrack CSV (default: the shipped Spielberg)."),
        laps: int = typer.Option(1, help="Laps per run (1 to 50)."),
        segment_m: float | None = typer.Option(None, help="Drive this distance (m) per run instead of whole laps."),
        obstacles: Path | None = typer.Option(
            None, help="Obstacles JSON (default: the shipped file for the track, or 3 on the centreline)."
        ),
        approximation: Path | None = typer.Option(None, help="Convex approximation JSON for the 2DI planner."),
        vehicle: str | None = typer.Option(None, help=VEHICLE_HELP),
        tire: Path | None = typer.Option(None, help=TIRE_HELP),
        mu: float = typer.Option(1.0, help=MU_HELP),
        viability: str = typer.Option("centreline", help=VIABILITY_HELP),
        quiet: bool = typer.Option(False, help="No progress bars."),
    ) -> None:
        """Both planners with and without obstacles: the paper's Table I and Figs. 8-9."""
        from nearlimits.core import ParameterError
        from nearlimits.storage import load_approximation, load_obstacles, load_track, load_vehicle

        _check_laps(laps)
        _check_viability(viability)
        if segment_m is not None and not (math.isfinite(segment_m) and segment_m >= 50.0):
            raise ParameterError("segment-m", f"must be at least 50 m, got {segment_m}")
        car = load_vehicle(vehicle, tire)
        trk = load_track(track)
        obs = load_obstacles(obstacles) if obstacles is not None else None
        approx = load_approximation(approximation) if approximation is not None else None
        result = run_compare(
            trk,
            out,
            laps=laps,
            segment_m=segment_m,
            obstacles=obs,
            vehicle=car,
            approximation=approx,
            progress_enabled=False if quiet else None,
            mu=mu,
            viability=viability,
        )
        for r in result["rows"]:
            m = r["metrics"]
            typer.echo(
                f"{r['planner']:9s} obstacles={'yes' if r['obstacles'] else 'no ':3s} {m['end_reason']}: "
                f"time {m['sim_time_s']:.2f} s, solve mean {m['solve_time_ms']['mean']:.1f} ms, "
                f"missed {m['missed_deadlines']}, "
                f"RMS/max lat. err {m['rms_lateral_error_m']:.3f}/{m['max_lateral_error_m']:.3f} m, "
                f"max a_y {m['max_lateral_accel_g']:.2f} g, violations {m['track_violations']}, "
                f"collisions {m['collisions']}"
            )
        typer.echo(f"wrote {out}/table1.md, table1.json, fig8_speed.png, fig9_compute_time.png")
