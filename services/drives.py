"""Closed-loop drives and the planner comparison (the paper's Table I) as plain functions.

Inputs are validated core values (:class:`DriveInputs`); the work reports progress to and stops on
a :class:`~nearlimits.services.jobs.WorkContext`; results are JSON-ready dicts
(``{"planner", "metrics", "replay"}`` per run), the same for a job of the API, a click in the
viewer and the ``drive`` / ``compare`` commands.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from typing import Any

from nearlimits.core import VehicleParams
from nearlimits.core.approximation import ConvexApproximation
from nearlimits.core.closed_loop import drive as closed_loop_drive
from nearlimits.core.planners import PLANNER_NAMES, Obstacle
from nearlimits.core.track import Track

from .inputs import jsonable
from .jobs import WorkContext

ClosedLoop = Callable[..., Any]
"""nearlimits.core.closed_loop.drive, or a stand-in with its signature (tests)."""


@dataclasses.dataclass(frozen=True)
class DriveInputs:
    """One closed-loop run: circuit, planner, vehicle (None: berline), laps, static obstacles
    (Frenet s_m, n_m, radius_m), the 2DI planner's approximation (None: the paper's), replanning
    rate (Hz), optional stop after max_time_s (s) or distance_m (m), and road friction mu: one
    coefficient for the plant's tires and the planner (the 2DI scales its approximation, braking and
    speed bound to it, the kinematic planner its friction ellipse; issue 10 item 4); viability: where
    the planners' speed bound comes from, "centreline" or "raceline" (``core.planners.viability``)."""

    track: Track
    planner: str = "2di"
    vehicle: VehicleParams | None = None
    laps: int = 1
    obstacles: tuple[Obstacle, ...] = ()
    approximation: ConvexApproximation | None = None
    replan_hz: float = 10.0
    max_time_s: float | None = None
    distance_m: float | None = None
    mu: float = 1.0
    viability: str = "centreline"


def drive(
    inputs: DriveInputs,
    ctx: WorkContext,
    closed_loop: ClosedLoop = closed_loop_drive,
    span: tuple[float, float] = (0.0, 1.0),
) -> dict[str, Any]:
    """Run ``inputs.planner`` in closed loop on the 9-DoF car; progress is mapped into ``span``."""
    lo, hi = span
    result = closed_loop(
        inputs.track,
        planner=inputs.planner,
        vehicle=inputs.vehicle,
        laps=inputs.laps,
        obstacles=inputs.obstacles,
        approximation=inputs.approximation,
        replan_hz=inputs.replan_hz,
        max_time_s=inputs.max_time_s,
        distance_m=inputs.distance_m,
        mu=inputs.mu,
        planner_options={"mu": inputs.mu, "viability": inputs.viability},
        progress=lambda f: ctx.progress(lo + (hi - lo) * float(f)),
        cancel=ctx.cancelled,
    )
    return {"planner": inputs.planner, "metrics": jsonable(result.metrics), "replay": jsonable(result.replay)}


def compare(
    inputs: DriveInputs,
    ctx: WorkContext,
    closed_loop: ClosedLoop = closed_loop_drive,
    planners: Sequence[str] = PLANNER_NAMES,
    span: tuple[float, float] = (0.0, 1.0),
) -> dict[str, Any]:
    """The same run with each planner (``inputs.planner`` is ignored): {"runs", "metrics"} by planner."""
    lo, hi = span
    step = (hi - lo) / len(planners)
    runs = {}
    for k, planner in enumerate(planners):
        runs[planner] = drive(
            dataclasses.replace(inputs, planner=planner), ctx, closed_loop, (lo + k * step, lo + (k + 1) * step)
        )
    return {"runs": runs, "metrics": {k: v["metrics"] for k, v in runs.items()}}
