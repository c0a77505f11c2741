"""The closed loop as data: an immutable :class:`LoopState`, :func:`init` and :func:`step`.

One :func:`step` is one replanning period of ``DriveConfig.n_steps`` plant steps (the rules are in
:mod:`nearlimits.core.closed_loop`): locate the car on the track, apply a late plan that has come
due, replan unless a late solve still runs, build the dense reference and run the jitted period
(:func:`nearlimits.core.tracking_period.run_period`), then append what the period logged and note laps
and the finish. A step never mutates the state it is given; the planner object is the one mutable
thing it touches (its warm start). :func:`nearlimits.core.closed_loop.drive` is the Python glue
(cancel, progress, wall clock) around ``init`` and ``step``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from typing import Any

import jax.numpy as jnp
import numpy as np

from .model import IPSI, IVX, IVY, IX, IY, IYAW, STATE_SIZE, V_STOP_MPS
from .plan_reference import REF_DT_S, initial_plant_state, plan_reference, wrap_angle
from .planners.base import Obstacle, PlannerState
from .tracking import TrackingGains
from .tracking_period import LOG_FIELDS, run_period
from .vehicle import VehicleParams

DT_S = 1e-3
"""Plant and controller step, s."""
CHECK_EVERY_STEPS = 10
"""Track-limit and collision checks every 10 ms."""
LEFT_TRACK_MARGIN_M = 15.0
"""The run ends ("left_track") when the CoM is this far beyond the wider of the two track edges, m."""


@dataclasses.dataclass(frozen=True)
class DriveConfig:
    """A validated closed-loop run: what :func:`step` needs besides the loop state."""

    track: Any
    """The circuit (:class:`nearlimits.core.track.Track`)."""
    vehicle: VehicleParams
    planner: Any
    """Object with ``plan(state, obstacles) -> Plan``."""
    planner_name: str
    laps: int
    distance_m: float | None
    """Distance asked for instead of laps, m (None: laps)."""
    goal_m: float
    """Distance the CoM must cover along the centreline, m."""
    start_s_m: float
    """Start arc length in [0, track length), m."""
    start_speed_mps: float
    mu: float
    """Road friction coefficient."""
    max_time_s: float
    """Simulated-time limit, s."""
    replan_hz: float
    n_steps: int
    """Plant steps of DT_S per replanning period."""
    replay_every: int
    """Plant steps between replay samples."""
    obstacles: tuple[Obstacle, ...]
    gains: TrackingGains
    wait_for_planner: bool
    k_us: float
    """The vehicle's linear understeer gradient, rad per (m/s^2)."""
    brake_cap_mps2: float
    """Straight-line deceleration the tracking controller plans with on this road, m/s^2."""
    drive_cap_mps2: float
    """Straight-line acceleration the car's drive gives on this road (load transfer), m/s^2."""

    @property
    def period_s(self) -> float:
        """Replanning period, s."""
        return self.n_steps * DT_S


@dataclasses.dataclass(frozen=True)
class ReplanRecord:
    """One call of the planner."""

    t_s: float
    """Simulated time of the state it planned from, s."""
    compute_s: float
    """Wall-clock time of ``plan()``, s."""
    success: bool
    missed: bool
    """Compute time beyond the replanning period (a missed deadline)."""


@dataclasses.dataclass(frozen=True, eq=False)
class PlanRecord:
    """A usable plan as the replay shows it: its nodes in ground coordinates."""

    t0_s: float
    """Simulated time of the state it planned from, s."""
    active_from_s: float
    """Simulated time it took over, s."""
    x_m: np.ndarray
    y_m: np.ndarray
    vx_mps: np.ndarray
    success: bool


@dataclasses.dataclass(frozen=True, eq=False)
class PeriodLog:
    """What one replanning period recorded."""

    states: np.ndarray
    """Plant states at the start of every ``replay_every``-th step, (k, 14)."""
    controls: np.ndarray
    """Controls applied during those steps, (k, 3)."""
    t_s: np.ndarray
    """Their times, s."""
    check_states: np.ndarray
    """Plant states every CHECK_EVERY_STEPS steps (after the step), for track limits and collisions."""
    ay_mps2: np.ndarray
    """Body-frame lateral acceleration every 10 ms, m/s^2."""


@dataclasses.dataclass(frozen=True, eq=False)
class LoopState:
    """Everything the loop carries from one replanning period to the next."""

    plant: np.ndarray
    """9-DoF plant state (14,) at the start of period ``k``."""
    integral: Any
    """Tracking controller's integral state (jax float64 scalar), rad."""
    k: int = 0
    """Index of the next period."""
    t_s: float = 0.0
    """Simulated time at the start of period ``k``, s."""
    s_unwrapped_m: float = 0.0
    """Arc length of the CoM at the last period start, laps accumulated, m."""
    s_wrapped_m: float = 0.0
    """The same in [0, track length), m."""
    distance_m: float = 0.0
    """Distance covered since the start at the end of the last period, m."""
    active_ref: np.ndarray | None = None
    """Stacked reference (7, M) of the plan in force."""
    pending: tuple[np.ndarray, int] | None = None
    """A late plan's stacked reference and the period index it takes over at."""
    busy_until: int = 0
    """Period index before which a late solve still occupies the planner."""
    ref_len: int | None = None
    """Samples of the first reference: every later one is resampled to it (one compiled shape)."""
    replans: tuple[ReplanRecord, ...] = ()
    plans: tuple[PlanRecord, ...] = ()
    logs: tuple[PeriodLog, ...] = ()
    planner_errors: int = 0
    first_planner_error: str = ""
    lateral_sq_sum_m2: float = 0.0
    """Sum of squared lateral errors over every 1 ms sample, m^2."""
    lateral_samples: int = 0
    lateral_max_m: float = 0.0
    ay_max_mps2: float = 0.0
    lap_marks_s: tuple[float, ...] = ()
    """Times the CoM completed each lap, s."""
    finish_t_s: float | None = None
    """Time the CoM covered the goal distance, s (interpolated at 1 ms)."""
    end_reason: str | None = None
    """Why the run ended (None while it runs): completed, cancelled, max_time, left_track, no_plan,
    non_finite_state, stalled."""


def init(config: DriveConfig) -> LoopState:
    """The loop before its first period: the car on the centreline at the start, no plan yet."""
    plant = initial_plant_state(config.vehicle, config.track, config.start_s_m, config.start_speed_mps)
    return LoopState(
        plant=plant,
        integral=jnp.asarray(0.0, jnp.float64),
        s_unwrapped_m=config.start_s_m,
        s_wrapped_m=config.start_s_m,
    )


def step(config: DriveConfig, state: LoopState) -> LoopState:
    """One replanning period; the returned state has ``end_reason`` set when the run is over.

    A run that ends before its period is simulated (time limit, off the track, no plan, a
    non-finite plant state) keeps ``k`` unchanged.
    """
    if state.end_reason is not None:
        return state
    if state.t_s >= config.max_time_s - 1e-9:
        return dataclasses.replace(state, end_reason="max_time")
    state, n_now, xi = _locate(config, state)
    track = config.track
    s_w = state.s_wrapped_m
    if abs(n_now) > max(float(track.width_left(s_w)), float(track.width_right(s_w))) + LEFT_TRACK_MARGIN_M:
        return dataclasses.replace(state, end_reason="left_track")
    if state.pending is not None and state.pending[1] == state.k:
        state = dataclasses.replace(state, active_ref=state.pending[0], pending=None)
    if state.k >= state.busy_until:
        state = _replan(config, state, n_now, xi)
    if state.active_ref is None:
        return dataclasses.replace(state, end_reason="no_plan")
    return _simulate_period(config, state)


def _locate(config: DriveConfig, state: LoopState) -> tuple[LoopState, float, float]:
    """Frenet pose of the car at the period start: the state with its arc length advanced, n (m), xi (rad)."""
    track, plant = config.track, state.plant
    s_w, n = track.to_frenet(plant[IX], plant[IY], s_guess_m=state.s_wrapped_m)
    s_w, n = float(s_w), float(n)
    xi = float(wrap_angle(plant[IPSI] - float(track.heading(s_w))))
    L = track.length_m
    ds = (s_w - state.s_wrapped_m + 0.5 * L) % L - 0.5 * L
    return dataclasses.replace(state, s_unwrapped_m=state.s_unwrapped_m + ds, s_wrapped_m=s_w), n, xi


COURSE_RATE_WINDOW = 5
"""Track checks (10 ms apart) the measured course rate is differenced over: 50 ms."""


def _course_rate(state: LoopState) -> float | None:
    """The velocity vector's turn rate over the last 50 ms, rad/s (None before the first period)."""
    if not state.logs or len(state.logs[-1].check_states) <= COURSE_RATE_WINDOW:
        return None
    c = state.logs[-1].check_states
    a, b = c[-1 - COURSE_RATE_WINDOW], c[-1]
    chi = [float(x[IPSI] + np.arctan2(x[IVY], max(x[IVX], 0.1))) for x in (a, b)]
    return float(wrap_angle(chi[1] - chi[0])) / (COURSE_RATE_WINDOW * CHECK_EVERY_STEPS * DT_S)


def _call_planner(config: DriveConfig, state: LoopState, n_now: float, xi: float):
    """(plan or None, wall-clock compute time s, error text or ""): a planner exception is caught
    (a planner bug must not kill the run: it is counted and reported)."""
    plant = state.plant
    ps = PlannerState(
        s_m=state.s_unwrapped_m,
        n_m=n_now,
        xi_rad=xi,
        vx_mps=float(plant[IVX]),
        vy_mps=float(plant[IVY]),
        yaw_rate_radps=float(plant[IYAW]),
        course_rate_radps=_course_rate(state),
    )
    t0 = time.perf_counter()
    plan, error = None, ""
    try:
        plan = config.planner.plan(ps, config.obstacles)
    except Exception as exc:  # noqa: BLE001  (any planner bug: counted and reported, the run goes on)
        error = f"{type(exc).__name__}: {exc}"
    return plan, time.perf_counter() - t0, error


def _replan(config: DriveConfig, state: LoopState, n_now: float, xi: float) -> LoopState:
    """Ask the planner for a plan from the current state and put it in force per the deadline rule."""
    plan, compute, error = _call_planner(config, state, n_now, xi)
    period_s = config.period_s
    ok = plan is not None and bool(plan.success)
    record = ReplanRecord(t_s=state.t_s, compute_s=compute, success=ok, missed=compute > period_s)
    state = dataclasses.replace(
        state,
        replans=state.replans + (record,),
        planner_errors=state.planner_errors + int(bool(error)),
        first_planner_error=state.first_planner_error or error,
    )
    if plan is None or not (np.all(np.isfinite(plan.s_m)) and np.all(np.isfinite(plan.n_m))):
        return state
    ref, xn, yn = plan_reference(config.track, plan)
    stacked = ref.stacked()
    ref_len = stacked.shape[1] if state.ref_len is None else state.ref_len
    if stacked.shape[1] != ref_len:  # keep one compiled shape for the run
        idx = np.linspace(0, stacked.shape[1] - 1, ref_len)
        stacked = np.stack([np.interp(idx, np.arange(stacked.shape[1]), row) for row in stacked])
    k = state.k
    periods = max(1, math.ceil(compute / period_s - 1e-9))
    start_k = k if (periods == 1 or config.wait_for_planner or state.active_ref is None) else k + periods
    record = PlanRecord(
        t0_s=state.t_s,
        active_from_s=start_k * period_s,
        x_m=xn,
        y_m=yn,
        vx_mps=np.asarray(plan.vx_mps, float),
        success=ok,
    )
    state = dataclasses.replace(state, plans=state.plans + (record,), ref_len=ref_len)
    if start_k == k:
        return dataclasses.replace(state, active_ref=stacked)
    return dataclasses.replace(state, pending=(stacked, start_k), busy_until=start_k)


def _simulate_period(config: DriveConfig, state: LoopState) -> LoopState:
    """Run the plant and controller one period on the plan in force and record it."""
    n_steps = config.n_steps
    _, integral, states, controls, logs = run_period(
        config.vehicle,
        config.gains,
        config.k_us,
        jnp.asarray(state.plant, jnp.float64),
        state.integral,
        jnp.asarray(state.active_ref),
        jnp.asarray(config.mu, jnp.float64),
        n_steps,
        DT_S,
        REF_DT_S,
        config.brake_cap_mps2,
        config.drive_cap_mps2,
    )
    states, controls, logs = np.asarray(states), np.asarray(controls), np.asarray(logs)
    if not (np.all(np.isfinite(states)) and np.all(np.isfinite(logs))):
        return dataclasses.replace(state, end_reason="non_finite_state")
    e = logs[:, LOG_FIELDS.index("lateral_error_m")]
    ay = logs[:, LOG_FIELDS.index("ay_mps2")]
    every = config.replay_every
    prev_states = np.vstack([state.plant[None], states[:-1]])  # state at the start of each step
    log = PeriodLog(
        states=prev_states[::every],
        controls=controls[::every],
        t_s=state.t_s + DT_S * np.arange(0, n_steps, every),
        check_states=states[CHECK_EVERY_STEPS - 1 :: CHECK_EVERY_STEPS],
        ay_mps2=ay[::10].copy(),
    )
    state = dataclasses.replace(
        state,
        plant=states[-1].copy(),
        integral=integral,
        k=state.k + 1,
        t_s=(state.k + 1) * config.period_s,
        logs=state.logs + (log,),
        lateral_sq_sum_m2=state.lateral_sq_sum_m2 + float(np.sum(e * e)),
        lateral_samples=state.lateral_samples + e.size,
        lateral_max_m=max(state.lateral_max_m, float(np.max(np.abs(e)))),
        ay_max_mps2=max(state.ay_max_mps2, float(np.max(np.abs(ay)))),
    )
    state = _note_progress(config, state, states)
    if state.finish_t_s is not None:
        return dataclasses.replace(state, end_reason="completed")
    if state.plant[IVX] < max(1.0, 2 * V_STOP_MPS):
        return dataclasses.replace(state, end_reason="stalled")
    return state


def _note_progress(config: DriveConfig, state: LoopState, states: np.ndarray) -> LoopState:
    """Distance covered after the period just run; laps and the finish located inside it at 1 ms."""
    track, L, plant = config.track, config.track.length_m, state.plant
    s_prev, s_unwrapped = state.s_wrapped_m, state.s_unwrapped_m
    s_w_end, _ = track.to_frenet(plant[IX], plant[IY], s_guess_m=s_prev)
    d_end = s_unwrapped + ((float(s_w_end) - s_prev + 0.5 * L) % L - 0.5 * L) - config.start_s_m
    state = dataclasses.replace(state, distance_m=d_end)
    goal_m = config.goal_m
    lap_targets = [(j + 1) * L for j in range(len(state.lap_marks_s), config.laps) if (j + 1) * L <= goal_m + 1e-9]
    reached = [x for x in lap_targets if d_end >= x - 1e-9]
    if not (reached or d_end >= goal_m - 1e-9):
        return state
    n_steps = config.n_steps
    s_all, _ = track.to_frenet(states[:, IX], states[:, IY], s_guess_m=np.full(n_steps, s_prev))
    d_all = s_unwrapped + ((np.asarray(s_all) - s_prev + 0.5 * L) % L - 0.5 * L) - config.start_s_m
    t_all = state.t_s - config.period_s + DT_S * np.arange(1, n_steps + 1)

    def crossing(target):
        i = int(np.argmax(d_all >= target - 1e-9))
        if i > 0 and d_all[i] > d_all[i - 1]:
            return float(t_all[i - 1] + DT_S * (target - d_all[i - 1]) / (d_all[i] - d_all[i - 1]))
        return float(t_all[i])

    marks = state.lap_marks_s + tuple(crossing(x) for x in reached)
    finish = crossing(goal_m) if d_end >= goal_m - 1e-9 else None
    return dataclasses.replace(state, lap_marks_s=marks, finish_t_s=finish)


@dataclasses.dataclass(frozen=True, eq=False)
class Recording:
    """A finished run's period logs joined into arrays."""

    states: np.ndarray
    """Replay plant states (k, 14)."""
    controls: np.ndarray
    """Replay controls (k, 3)."""
    t_s: np.ndarray
    """Replay times, s."""
    check_states: np.ndarray
    """Plant states every 10 ms (j, 14)."""
    ay_mps2: np.ndarray
    """Lateral acceleration every 10 ms, m/s^2."""


def recording(state: LoopState) -> Recording:
    """Join the period logs of ``state``."""
    logs = state.logs
    if not logs:
        return Recording(
            np.zeros((0, STATE_SIZE)), np.zeros((0, 3)), np.zeros(0), np.zeros((0, STATE_SIZE)), np.zeros(0)
        )
    return Recording(
        *(
            np.concatenate([getattr(p, f) for p in logs])
            for f in ("states", "controls", "t_s", "check_states", "ay_mps2")
        )
    )


__all__ = [
    "CHECK_EVERY_STEPS",
    "DT_S",
    "REF_DT_S",
    "DriveConfig",
    "LoopState",
    "PeriodLog",
    "PlanRecord",
    "Recording",
    "ReplanRecord",
    "init",
    "initial_plant_state",
    "plan_reference",
    "recording",
    "step",
    "wrap_angle",
]
