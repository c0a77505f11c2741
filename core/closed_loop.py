"""Closed-loop driving: an MPC planner replanning at a fixed rate, a tracking controller, the 9-DoF plant.

Loop (per replanning period T = 1 / replan_hz, 0.1 s by default):

1. The plant's state at the period's start (t_k) is mapped to Frenet coordinates
   (``track.to_frenet``) and handed to the planner as a :class:`PlannerState`.
2. The planner's compute time c is measured (wall clock around ``plan()``). The simulation does
   not wait for it: if c <= T the new plan is in force from t_k (latency below one period is
   ignored); if c > T the replan **missed its deadline**: the previous plan stays in force for
   ceil(c / T) periods, the late plan takes over at t_k + ceil(c/T) T (it was computed from the
   state at t_k, and the arc-length tracking below picks it up where the car actually is), and the
   next solve starts then. ``wait_for_planner=True`` applies every plan at once (the simulation
   waits) while still counting the misses, and lifts the planner's own solve-time budget
   (``max_solve_time_s``) for planners built here: tests use it so that physical outcomes do not
   depend on the load of a shared CPU.
3. The plan (Frenet nodes every step_s) becomes a dense Cartesian reference: s(t), n(t) by cubic
   Hermite interpolation with the plan's own s_dot, n_dot at the nodes, then
   ``track.from_frenet`` every 10 ms; speed linear between nodes, longitudinal acceleration
   constant per interval (as planned).
4. The plant (``nearlimits.core.model.step``, float64, 1 ms, adaptive RK4 sub-steps) and the
   low-level controller (``core.tracking``, every 1 ms) run one period inside one jitted
   ``lax.scan``: Python runs once per replan.

The loop itself is data and two functions (:mod:`nearlimits.core.drive_loop`: ``init``, ``step`` on
an immutable ``LoopState``); :func:`drive` validates its arguments into a ``DriveConfig``
(:func:`configure`), runs the steps and turns the final state into metrics
(:mod:`nearlimits.core.drive_metrics`, where the metrics are defined) and a replay
(:mod:`nearlimits.core.replay`).
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from ._errors import ParameterError, check_mu, check_number
from .drive_loop import DT_S, DriveConfig, LoopState, init, plan_reference, recording, step
from .drive_metrics import drive_metrics, footprint_corners
from .planners import make_planner
from .planners.base import Obstacle
from .replay import replay_dict
from .track import Track
from .tracking import TrackingGains, road_capabilities, understeer_gradient
from .vehicle import VehicleParams, berline

WAIT_SOLVE_TIME_S = 30.0
"""Solve-time budget given to planners built here when the simulation waits for them, s."""


@dataclasses.dataclass(frozen=True)
class DriveResult:
    """Outcome of :func:`drive`: ``metrics`` (JSON-able dict) and ``replay`` (JSON-able dict)."""

    metrics: dict
    replay: dict


def _check_obstacles(obstacles: Sequence[Obstacle]) -> tuple[Obstacle, ...]:
    obstacles = tuple(obstacles)
    for i, ob in enumerate(obstacles):
        if not isinstance(ob, Obstacle):
            raise ParameterError(f"obstacles[{i}]", f"must be an Obstacle, got {type(ob).__name__}")
        finite = math.isfinite(ob.s_m) and math.isfinite(ob.n_m) and math.isfinite(ob.radius_m)
        if not (finite and 0.0 < ob.radius_m <= 20.0):
            raise ParameterError(f"obstacles[{i}]", f"needs finite s_m, n_m and radius_m in (0, 20] m, got {ob}")
    return obstacles


def _build_planner(planner, track, vehicle, approximation, planner_options, wait_for_planner, mu):
    """The planner object for a name ("2di", "kinematic") or the given object (anything with ``plan``).

    A planner built here plans on the road the plant drives on (``mu``) unless ``planner_options``
    says otherwise: planning for grip the tires do not have sends the car off at the first corner.
    """
    if isinstance(planner, str):
        options = dict(planner_options or {})
        options.setdefault("mu", mu)
        if wait_for_planner:
            # the simulation waits for each plan: no real-time budget inside the planner either,
            # so that physical outcomes do not depend on the load of the CPU
            options.setdefault("max_solve_time_s", WAIT_SOLVE_TIME_S)
        return make_planner(planner, track, vehicle, approximation=approximation, **options)
    if hasattr(planner, "plan"):
        return planner
    raise ParameterError("planner", f"must be '2di', 'kinematic' or a Planner, got {planner!r}")


def configure(
    track,
    planner,
    *,
    vehicle,
    laps,
    obstacles,
    approximation,
    replan_hz,
    max_time_s,
    distance_m,
    start_s_m,
    start_speed_mps,
    mu,
    gains,
    planner_options,
    wait_for_planner,
    replay_hz,
) -> DriveConfig:
    """Validate :func:`drive`'s arguments (a ParameterError names the first bad one) and build the planner.

    Every argument means what it means for :func:`drive` (no defaults here: those are drive's).
    """
    if not isinstance(track, Track):
        raise ParameterError("track", f"must be a nearlimits.core.track.Track, got {type(track).__name__}")
    vehicle = berline() if vehicle is None else vehicle
    if not isinstance(vehicle, VehicleParams):
        raise ParameterError("vehicle", f"must be a VehicleParams, got {type(vehicle).__name__}")
    if isinstance(laps, bool) or not isinstance(laps, (int, np.integer)) or not 1 <= laps <= 50:
        raise ParameterError("laps", f"must be an integer in [1, 50], got {laps!r}")
    replan_hz = check_number("replan_hz", replan_hz, 1.0, 100.0, "Hz")
    n_steps = int(round(1.0 / (replan_hz * DT_S)))
    if abs(n_steps * DT_S * replan_hz - 1.0) > 1e-6:
        raise ParameterError("replan_hz", f"must divide 1000 Hz (the plant's 1 ms step) evenly, got {replan_hz:g}")
    L = track.length_m
    goal_m = laps * L if distance_m is None else check_number("distance_m", distance_m, 1.0, 50 * L, "m")
    start_s_m = check_number("start_s_m", start_s_m, -1e7, 1e7, "m") % L
    v0 = check_number("start_speed_mps", start_speed_mps, 1.0, 80.0, "m/s")
    mu = check_mu(mu)
    max_time_s = check_number("max_time_s", 60.0 + goal_m / 8.0 if max_time_s is None else max_time_s, 0.1, 1e5, "s")
    replay_hz = check_number("replay_hz", replay_hz, 1.0, 1000.0, "Hz")
    obstacles = _check_obstacles(obstacles)
    gains = gains or TrackingGains()
    brake_cap, drive_cap = road_capabilities(vehicle, mu, gains.friction_estimate)
    planner_obj = _build_planner(planner, track, vehicle, approximation, planner_options, wait_for_planner, mu)
    if hasattr(planner_obj, "prepare"):
        # build the NLP variants these obstacles need before the clock runs (built on first need
        # inside the loop, one costs a missed deadline when the first obstacle comes near)
        planner_obj.prepare(obstacles)
    return DriveConfig(
        track=track,
        vehicle=vehicle,
        planner=planner_obj,
        planner_name=getattr(planner_obj, "name", type(planner_obj).__name__),
        laps=int(laps),
        distance_m=None if distance_m is None else goal_m,
        goal_m=goal_m,
        start_s_m=start_s_m,
        start_speed_mps=v0,
        mu=mu,
        max_time_s=max_time_s,
        replan_hz=replan_hz,
        n_steps=n_steps,
        replay_every=max(1, int(round(1.0 / (replay_hz * DT_S)))),
        obstacles=obstacles,
        gains=gains,
        wait_for_planner=wait_for_planner,
        k_us=float(understeer_gradient(vehicle)),
        brake_cap_mps2=brake_cap,
        drive_cap_mps2=drive_cap,
    )


def run(
    config: DriveConfig, progress: Callable[[float], None] | None = None, cancel: Callable[[], bool] | None = None
) -> LoopState:
    """Step the loop until it ends: ``cancel()`` is checked before each period, ``progress(fraction)``
    called after each simulated one."""
    state = init(config)
    while state.end_reason is None:
        if cancel is not None and cancel():
            return dataclasses.replace(state, end_reason="cancelled")
        k = state.k
        state = step(config, state)
        if progress is not None and state.k > k:
            progress(min(1.0, max(0.0, state.distance_m / config.goal_m)))
    return state


def drive(
    track,
    planner: Any = "2di",
    vehicle: VehicleParams | None = None,
    laps: int = 1,
    obstacles: Sequence[Obstacle] = (),
    approximation=None,
    replan_hz: float = 10.0,
    max_time_s: float | None = None,
    progress: Callable[[float], None] | None = None,
    cancel: Callable[[], bool] | None = None,
    *,
    distance_m: float | None = None,
    start_s_m: float = 0.0,
    start_speed_mps: float = 10.0,
    mu: float = 1.0,
    gains: TrackingGains | None = None,
    planner_options: dict | None = None,
    wait_for_planner: bool = False,
    replay_hz: float = 20.0,
) -> DriveResult:
    """Drive ``laps`` laps (or ``distance_m`` metres from ``start_s_m``) of ``track`` in closed loop.

    ``planner``: "2di" | "kinematic" (built with :func:`nearlimits.core.planners.make_planner`,
    ``approximation`` and ``planner_options`` passed on) or any object with ``plan(state,
    obstacles) -> Plan`` and ``name``. ``progress(fraction)`` is called after each replanning period
    and ``cancel()`` checked before each: a True stops the run (``metrics['cancelled']``).
    Returns a :class:`DriveResult`; the metrics are defined in :mod:`nearlimits.core.drive_metrics`,
    the replay in :mod:`nearlimits.core.replay`.
    """
    config = configure(
        track,
        planner,
        vehicle=vehicle,
        laps=laps,
        obstacles=obstacles,
        approximation=approximation,
        replan_hz=replan_hz,
        max_time_s=max_time_s,
        distance_m=distance_m,
        start_s_m=start_s_m,
        start_speed_mps=start_speed_mps,
        mu=mu,
        gains=gains,
        planner_options=planner_options,
        wait_for_planner=wait_for_planner,
        replay_hz=replay_hz,
    )
    wall0 = time.perf_counter()
    final = run(config, progress, cancel)
    wall = time.perf_counter() - wall0
    rec = recording(final)
    return DriveResult(metrics=drive_metrics(config, final, rec, wall), replay=replay_dict(config, final, rec))


__all__ = ["DT_S", "DriveResult", "configure", "drive", "footprint_corners", "plan_reference", "run"]
