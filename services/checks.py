"""Trajectory checks as work: anyone's trajectory judged against the 9-DoF car (docs/checking.md),
the same for ``POST /api/jobs/check`` and the circuit view.

The file's text is parsed by ``storage.timeseries`` (TUM traj CSV, race lines without speeds,
time series CSV/JSON, our replays; one error naming the column and row), a race line without
speeds gets the QSS profile of ``qss_share`` of the limits (``core.trajectory_verdict.
qss_trajectory``), and ``core.trajectory_verdict.check_trajectory`` gives the report: its JSON
(with the per-point arrays the view draws), its Markdown summary and where the file came from.
:func:`submit` queues it on a Runtime; the finished check joins the Runtime's race-line registry
(kind 'check') so the circuit view draws it coloured by envelope usage.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from typing import TYPE_CHECKING, Any

from nearlimits.core import ParameterError, VehicleParams
from nearlimits.core._errors import check_number
from nearlimits.core.approximation import ConvexApproximation
from nearlimits.core.track import Track
from nearlimits.core.trajectory_path import Trajectory
from nearlimits.core.trajectory_verdict import check_trajectory, qss_trajectory
from nearlimits.storage.timeseries import TrajectoryFile, parse_trajectory_text

from .inputs import jsonable
from .jobs import Job, WorkContext
from .racelines import submit_options

if TYPE_CHECKING:
    from .runtime import Runtime

MAX_TEXT_BYTES = 2_000_000
"""Largest trajectory file checked, bytes (a server tightens it to its upload bound)."""


@dataclasses.dataclass(frozen=True)
class CheckInputs:
    """One check: the file's text and name, vehicle, approximation (unscaled), road friction ``mu``,
    the Track for the limits (or None), whether to drive it (``simulate``) and to compare with
    sampled hulls (``hull``), the QSS share for files without speeds, loop or open segment
    (``closed``, None: from the format) and the size bound ``max_bytes`` of the text."""

    text: str
    vehicle: VehicleParams
    approximation: ConvexApproximation
    name: str = "trajectory"
    mu: float = 1.0
    track: Track | None = None
    simulate: bool = True
    hull: bool = False
    qss_share: float = 1.0
    closed: bool | None = None
    max_bytes: int = MAX_TEXT_BYTES
    lateral_limit_m: float = 1.0
    """Lateral error beyond which the driven car did not follow, m."""
    speed_tolerance: float = 0.10
    """Speed deficit (share of the plan) beyond which the driven car did not follow."""

    def __post_init__(self) -> None:
        if not isinstance(self.text, str):
            raise ParameterError("file", f"must be text, got {type(self.text).__name__}")
        size = len(self.text.encode("utf-8"))
        if size > self.max_bytes:
            raise ParameterError("file", f"must be at most {self.max_bytes} bytes, got {size}")
        check_number("mu", self.mu, 0.05, 1.5)
        check_number("qss_share", self.qss_share, 0.1, 1.0)
        if self.track is not None and not isinstance(self.track, Track):
            raise ParameterError("track", f"must be a Track or None, got {type(self.track).__name__}")


def trajectory_of(data: TrajectoryFile, inputs: CheckInputs) -> Trajectory:
    """The trajectory to check: the file's own speeds (or times), else the QSS profile of
    ``qss_share`` of the approximation at mu on the file's line (the command line's rule)."""
    if data.speeds == "none":
        return qss_trajectory(data.x_m, data.y_m, inputs.vehicle, inputs.approximation, inputs.mu, inputs.qss_share)
    return data.trajectory(closed=inputs.closed)


def prepare(inputs: CheckInputs) -> tuple[TrajectoryFile, Trajectory]:
    """(the file's columns, the trajectory to check): a bad file raises here, before any work is
    queued (the API's 422 names the column and row)."""
    data = parse_trajectory_text(inputs.text, inputs.name)
    return data, trajectory_of(data, inputs)


def check(
    inputs: CheckInputs,
    ctx: WorkContext,
    prepared: tuple[TrajectoryFile, Trajectory] | None = None,
    check_function: Callable = check_trajectory,
) -> dict[str, Any]:
    """The check as job work: the report's JSON (``points`` included), ``markdown`` and ``source``.
    ``prepared``: :func:`prepare`'s answer when the caller already parsed the file;
    ``check_function``: ``check_trajectory`` or a test's stand-in with its signature."""
    data, traj = prepared if prepared is not None else prepare(inputs)
    ctx.progress(0.05)
    report = check_function(
        traj,
        inputs.vehicle,
        inputs.approximation,
        inputs.mu,
        track=inputs.track,
        simulate=inputs.simulate,
        hull=inputs.hull,
        progress=lambda f: ctx.progress(0.05 + 0.93 * float(f)),
        cancel=ctx.cancelled,
        lateral_limit_m=inputs.lateral_limit_m,
        speed_tolerance=inputs.speed_tolerance,
    )
    result = jsonable(report.to_dict())
    result["markdown"] = report.to_markdown()
    result["source"] = {
        "file": inputs.name,
        "format": data.kind,
        "speeds": data.speeds,
        "qss_share": inputs.qss_share if data.speeds == "none" else None,
        "track": None if inputs.track is None else inputs.track.name,
    }
    return result


def entry_name(result: dict[str, Any]) -> str:
    """Display name of a check: the file, the verdict and the worst usage."""
    verdict = "feasible" if result["feasible"] else "NOT feasible"
    return f"check of {result['source']['file']}: {verdict}, max {100 * result['max_usage']:.0f} %"


def submit(
    runtime: Runtime,
    inputs: CheckInputs,
    prepared: tuple[TrajectoryFile, Trajectory] | None = None,
    client: str | None = None,
    expires_idle: bool = False,
) -> Job:
    """A check job on the Runtime's manager (``prepared``: :func:`prepare`'s answer, else the job
    parses the file); the finished check joins ``runtime.racelines`` (kind 'check'). QueueFull when
    a bound is reached."""

    def work(ctx: WorkContext) -> dict[str, Any]:
        result = check(inputs, ctx, prepared, runtime.racelines.check_function)
        if not ctx.cancelled():
            runtime.racelines.add(entry_name(result), "check", result, inputs.track, ctx.job_id)
        return result

    return runtime.jobs.submit("check", work, *submit_options(client, expires_idle))


__all__ = ["MAX_TEXT_BYTES", "CheckInputs", "check", "entry_name", "prepare", "submit", "trajectory_of"]
