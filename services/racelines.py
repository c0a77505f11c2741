"""Race lines as work: the minimum-curvature or minimum-time line of a circuit with its QSS speed
profile, the same for ``nearlimits raceline``, ``POST /api/jobs/raceline`` and the circuit view.

:func:`compute_line` is the computation (``core.raceline``, ``core.raceline_mintime``,
``core.speed_profile``); :func:`compute` runs it as job work (progress and cancellation between
its stages: grip limits, the minimum-curvature QP, the minimum-time OCP, the centreline baseline)
and returns a JSON-ready result with the per-point arrays and TUM's ``traj_race_cl.csv`` text
(:func:`csv_text`, the one writer the command line uses too). :func:`submit` queues it on a
Runtime and keeps the finished line in the Runtime's :class:`RaceLineRegistry`, where the viewer
finds it; the registry also keeps checked trajectories (``services.checks``), so the circuit view
draws both from one list.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from typing import TYPE_CHECKING, Any

from nearlimits.core import ParameterError, VehicleParams
from nearlimits.core._errors import check_mu, check_number
from nearlimits.core.approximation import ConvexApproximation
from nearlimits.core.raceline import MARGIN_M, RaceLine, centreline, min_curvature_line
from nearlimits.core.raceline_mintime import min_time_line
from nearlimits.core.speed_profile import grip_limits
from nearlimits.core.track import Track
from nearlimits.core.trajectory_verdict import check_trajectory
from nearlimits.storage.trajectory import format_race_trajectory, from_race_line

from .inputs import jsonable
from .jobs import Job, WorkContext
from .registry import NamedRegistry

if TYPE_CHECKING:  # the Runtime imports this module for its registry
    from .runtime import Runtime

METHODS = ("mincurv", "mintime")
HEADING_CONVENTION = "psi_rad in the CSV: 0 = north (+y), counter-clockwise"
ENTRY_KINDS = ("raceline", "check")


@dataclasses.dataclass(frozen=True)
class RaceLineInputs:
    """One race-line computation: circuit, vehicle, approximation (unscaled), method, road friction
    ``mu`` (None: the approximation's own), ``margin_m`` kept from each edge (m), the minimum-time
    OCP's grid ``step_m`` (m), the track's id in the TrackStore (for the result, may be None) and
    ``drive_curve``: the car's straight-line drive at speed caps a_X^max (False: the approximation
    alone, as in the paper; ``GripLimits.drive_curve``)."""

    track: Track
    vehicle: VehicleParams
    approximation: ConvexApproximation
    method: str = "mincurv"
    mu: float | None = None
    margin_m: float = MARGIN_M
    step_m: float = 4.0
    track_id: str | None = None
    drive_curve: bool = True

    def __post_init__(self) -> None:
        if not isinstance(self.track, Track):
            raise ParameterError("track", f"must be a Track, got {type(self.track).__name__}")
        if self.method not in METHODS:
            raise ParameterError("method", f"must be one of {', '.join(METHODS)}, got {self.method!r}")
        if self.mu is not None:
            check_mu(self.mu)
        if not isinstance(self.drive_curve, bool):
            raise ParameterError("drive_curve", f"must be true or false, got {self.drive_curve!r}")
        check_number("margin_m", self.margin_m, 0.0, 5.0, "m")
        check_number("step_m", self.step_m, 1.0, 20.0, "m")


def compute_line(inputs: RaceLineInputs, ctx: WorkContext | None = None) -> tuple[RaceLine, RaceLine]:
    """(the race line, the centreline with its QSS profile under the same limits). ``ctx`` gets
    progress after each stage and stops the work between stages when cancelled."""
    report = ctx.progress if ctx is not None else (lambda _f: None)
    mintime = inputs.method == "mintime"
    limits = grip_limits(inputs.approximation, inputs.vehicle, inputs.mu, drive_curve=inputs.drive_curve)
    report(0.02)
    line = min_curvature_line(inputs.track, inputs.vehicle, limits, margin_m=inputs.margin_m)
    report(0.2 if mintime else 0.8)
    if mintime:
        line = min_time_line(
            inputs.track, inputs.vehicle, limits, margin_m=inputs.margin_m, step_m=inputs.step_m, warm=line
        )
        report(0.9)
    base = centreline(inputs.track, limits)
    report(0.97)
    return line, base


def csv_text(line: RaceLine, track_name: str, vehicle_name: str) -> str:
    """TUM ``traj_race_cl.csv`` text of ``line`` (heading 0 = north, see storage.trajectory)."""
    comment = (
        f"nearlimits {line.method} race line, {track_name}, {vehicle_name}, mu {line.mu:g}, "
        f"QSS lap {line.lap_time_s:.3f} s"
    )
    return format_race_trajectory(from_race_line(line), (comment, ""))


def result_dict(line: RaceLine, base: RaceLine, track_name: str, vehicle_name: str, track_id: str | None = None):
    """JSON-ready result: lap time, method, mu, the centreline's QSS lap, solver facts, the
    per-point arrays (s, x, y, psi ENU, kappa, v, a_x, a_y; SI) and the TUM CSV text."""
    return jsonable(
        {
            "lap_time_s": line.lap_time_s,
            "method": line.method,
            "mu": line.mu,
            "length_m": line.length_m,
            "track": track_name,
            "track_id": track_id,
            "vehicle": vehicle_name,
            "centreline_lap_time_s": base.lap_time_s,
            "info": dict(line.info),
            "heading_convention": HEADING_CONVENTION,
            "points": {
                "s_m": line.s_m,
                "track_s_m": line.track_s_m,
                "n_m": line.n_m,
                "x_m": line.x_m,
                "y_m": line.y_m,
                "psi_rad": line.psi_rad,
                "kappa_1pm": line.kappa_1pm,
                "v_mps": line.v_mps,
                "ax_mps2": line.ax_mps2,
                "ay_mps2": line.ay_mps2,
            },
            "trajectory_csv": csv_text(line, track_name, vehicle_name),
        }
    )


def compute(inputs: RaceLineInputs, ctx: WorkContext, line_function: Callable = compute_line) -> dict[str, Any]:
    """The race line as job work: ``line_function`` (:func:`compute_line` or a test's stand-in with
    its signature) then :func:`result_dict`."""
    line, base = line_function(inputs, ctx)
    return result_dict(line, base, inputs.track.name, inputs.vehicle.name, inputs.track_id)


# -- the registry the viewer draws from -----------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class RaceLineEntry:
    """A finished race line (``kind`` 'raceline') or checked trajectory ('check'): its name, the
    job's JSON result, the Track it lies on (or None) and the job it came from."""

    name: str
    kind: str
    result: Mapping[str, Any]
    track: Any = None
    job_id: str | None = None


class RaceLineRegistry(NamedRegistry[RaceLineEntry]):
    """Race lines and checked trajectories in arrival order (at most ``max_entries``, oldest
    dropped), with listeners called with each new entry (the viewer's panels).

    It also holds the functions the race-line and check jobs call, ``line_function``
    (:func:`compute_line`) and ``check_function`` (``core.trajectory_verdict.check_trajectory``):
    the core's unless a test hands in stand-ins (as ``Runtime.closed_loop`` for drives), e.g. a
    job that runs until cancelled, without a minute of IPOPT that no cancel interrupts."""

    def __init__(self, max_entries: int = 50, line_function: Callable = compute_line, check_function=None):
        super().__init__(max_entries)
        self.line_function = line_function
        self.check_function = check_function if check_function is not None else check_trajectory

    def add(self, name: str, kind: str, result: Mapping[str, Any], track: Any = None, job_id: str | None = None):
        """Keep ``result`` under ``name`` (a taken name gets ' (2)', ' (3)' ...) and tell the listeners."""
        if kind not in ENTRY_KINDS:
            raise ParameterError("kind", f"must be one of {', '.join(ENTRY_KINDS)}, got {kind!r}")
        return self._keep(name, lambda unique: RaceLineEntry(unique, kind, result, track, job_id))

    def entries(self, kind: str | None = None) -> list[RaceLineEntry]:
        return [e for e in super().entries() if kind is None or e.kind == kind]

    def for_job(self, job_id: str) -> RaceLineEntry | None:
        """The entry a job added (None: not finished, failed, or dropped)."""
        return next((e for e in self.entries() if e.job_id == job_id), None)


def entry_name(result: Mapping[str, Any]) -> str:
    """Display name of a race-line result: method, circuit, vehicle, friction and QSS lap."""
    return (
        f"{result['method']} line on {result['track']}, {result['vehicle']}, mu {result['mu']:g} "
        f"({result['lap_time_s']:.2f} s)"
    )


def submit_options(client: str | None, expires_idle: bool) -> tuple:
    """The job manager's optional (client, expires_idle) arguments, passed only when used."""
    return (client, expires_idle) if client is not None or expires_idle else ()


def submit(runtime: Runtime, inputs: RaceLineInputs, client: str | None = None, expires_idle: bool = False) -> Job:
    """A race-line job on the Runtime's manager (of ``client``, counted in its bound; ``expires_idle``:
    cancelled when nobody polls it); the finished line joins ``runtime.racelines``. QueueFull when
    a bound is reached."""

    def work(ctx: WorkContext) -> dict[str, Any]:
        result = compute(inputs, ctx, runtime.racelines.line_function)
        if not ctx.cancelled():
            runtime.racelines.add(entry_name(result), "raceline", result, inputs.track, ctx.job_id)
        return result

    return runtime.jobs.submit("raceline", work, *submit_options(client, expires_idle))


__all__ = [
    "METHODS",
    "RaceLineEntry",
    "RaceLineInputs",
    "RaceLineRegistry",
    "compute",
    "compute_line",
    "csv_text",
    "entry_name",
    "result_dict",
    "submit",
    "submit_options",
]
