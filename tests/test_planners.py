"""MPC planners: physical facts about their plans (frames, bounds, track limits, obstacles, fallback).

Cost: about 20-40 s on 2 shared cores (each planner build ~0.2 s, each solve 10-150 ms).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from nearlimits.core import ParameterError, berline
from nearlimits.core.approximation import paper_approximation
from nearlimits.core.planners import (
    DoubleIntegratorPlanner,
    KinematicBicyclePlanner,
    Obstacle,
    PlannerState,
    make_planner,
)
from nearlimits.core.track import parse_tum_csv
from nearlimits.storage import load_track

APPROX = paper_approximation()
UNTIMED = {"max_solve_time_s": 30.0}
"""Planners here get no real-time budget: what a plan is must not depend on the load of a shared CPU."""
CAR = berline()
"""Every 2DI here is built for the berline's footprint, as the closed-loop drives build it: one NLP
(and one with obstacle slots) for the whole suite to compile, instead of a second pair for the
vehicle-less default (its 2-corner footprint is still built and solved in test_planner_solvers)."""


def circle_track(radius: float, width: float = 5.0):
    t = np.linspace(0.0, 2 * np.pi, 400, endpoint=False)
    rows = [f"{radius * math.cos(a)},{radius * math.sin(a)},{width},{width}" for a in t]
    return parse_tum_csv("\n".join(rows), f"circle{radius:g}", smoothing_m=0.0)


@pytest.fixture(scope="module")
def spielberg():
    return load_track(None)


def advance(plan, dt):
    """The state the plan predicts after dt (the plan followed perfectly)."""
    f = lambda a: float(np.interp(dt, plan.t_s, a))  # noqa: E731
    return PlannerState(f(plan.s_m), f(plan.n_m), f(plan.xi_rad), f(plan.vx_mps), f(plan.vy_mps),
                        f(plan.yaw_rate_radps))


def ground_acceleration(track, plan):
    """CoM acceleration magnitude from the plan's ground-frame positions (central differences, m/s^2)."""
    X, Y = track.from_frenet(plan.s_m, plan.n_m)
    h = plan.t_s[1] - plan.t_s[0]
    ax = (X[2:] - 2 * X[1:-1] + X[:-2]) / h**2
    ay = (Y[2:] - 2 * Y[1:-1] + Y[:-2]) / h**2
    return np.hypot(ax, ay)


@pytest.mark.parametrize("v0", [20.0, 35.0])
def test_2di_cannot_corner_faster_than_its_envelope(v0):
    """Frames: a turn of radius R at speed v needs v^2/R of CoM acceleration. Constraining the
    literal v_dot = u would leave the centripetal psi_dot v_x free and the plan would hold 35 m/s on
    a 60 m circle (20 m/s^2); the planned trajectory's own ground-frame acceleration must stay inside
    the ellipse (largest semi-axis 9.4 m/s^2)."""
    R = 60.0
    track = circle_track(R)
    planner = DoubleIntegratorPlanner(track, vehicle=CAR, **UNTIMED)
    plan = planner.plan(PlannerState(10.0, 0.0, 0.0, v0, 0.0, v0 / R))
    assert plan.success, plan.status
    acc = ground_acceleration(track, plan)
    bound = max(APPROX.alpha_mps2, APPROX.beta_mps2)
    assert np.max(acc) <= 1.05 * bound, acc
    if v0 == 20.0:
        # feasible start: the plan stays on the circle (nearly concentric), so the steady-turn
        # relation holds node by node: v^2 / (R - n) within beta
        v = np.hypot(plan.vx_mps, plan.vy_mps)
        assert np.all(np.abs(plan.n_m) <= 5.0)
        assert np.all(v**2 / (R - plan.n_m) <= 1.05 * APPROX.beta_mps2)
    # and the planned accelerations themselves satisfy every constraint of the approximation
    accel = np.column_stack([plan.ax_mps2, plan.ay_mps2, plan.apsi_radps2])
    assert np.all(APPROX.contains(accel, plan.vx_mps[:-1], tol=1e-4))
    if v0 == 35.0:
        assert plan.vx_mps[-1] < math.sqrt(APPROX.beta_mps2 * (R + 5.0))  # it had to slow down


def test_2di_lateral_velocity_stays_within_the_controllability_bound():
    track = circle_track(80.0)
    planner = DoubleIntegratorPlanner(track, vehicle=CAR, **UNTIMED)
    plan = planner.plan(PlannerState(0.0, 0.0, 0.0, 25.0, 0.0, 25.0 / 80.0))
    assert plan.success
    assert np.all(np.abs(plan.vy_mps[2:]) <= 0.2 * plan.vx_mps[2:] + 1e-3)


def test_2di_accelerates_at_the_cars_drive_at_speed_not_the_extrapolated_polynomial():
    """At 60 m/s on a near-straight (R = 1.5 km) the plan asks full drive, and full drive is the
    car's (``straight_line_drive``: torque less drag, 3.3 m/s^2 there), not the paper's a_X^max
    polynomial fitted on 5-40 m/s (0.95 x 3.76 m/s^2). Without ``drive_curve`` it asks the latter."""
    R, v0 = 1500.0, 60.0
    track = circle_track(R, width=6.0)
    start = PlannerState(10.0, 0.0, 0.0, v0, 0.0, v0 / R)
    planner = DoubleIntegratorPlanner(track, vehicle=CAR, **UNTIMED)
    paper = DoubleIntegratorPlanner(track, vehicle=CAR, drive_curve=False, **UNTIMED)
    plan, paper_plan = planner.plan(start), paper.plan(start)
    assert plan.success and paper_plan.success
    a0, k = planner.drive_curve
    assert np.all(plan.ax_mps2 <= a0 - k * plan.vx_mps[:-1] ** 2 + 1e-4)
    # the row binds from the third node on (the first two ease in from the previous control, 0)
    np.testing.assert_allclose(plan.ax_mps2[2:], a0 - k * plan.vx_mps[2:-1] ** 2, atol=0.05)
    assert paper.drive_curve is None
    assert np.all(paper_plan.ax_mps2[2:] > a0 - k * paper_plan.vx_mps[2:-1] ** 2 + 0.2)


def test_kinematic_respects_steering_and_rate_bounds():
    # a 30 m circle needs atan(L / R) = 5.6 deg of steering; allow only 5 deg: the bound must bind
    track = circle_track(30.0, width=6.0)
    vehicle = berline().replace(steer_max_rad=math.radians(5.0))
    planner = KinematicBicyclePlanner(track, vehicle, steer_rate_max_radps=0.5, **UNTIMED)
    plan = planner.plan(PlannerState(0.0, 0.0, 0.0, 8.0, 0.0, 8.0 / 30.0))
    assert plan.success, plan.status
    delta = planner.last_controls[:, 1]
    assert np.max(np.abs(delta)) <= math.radians(5.0) + 1e-6
    assert np.max(np.abs(delta)) >= math.radians(4.9)  # the bound is active
    assert np.all(np.abs(np.diff(delta)) <= 0.5 * 0.2 + 1e-6)
    # its lateral acceleration stays below its 0.5 g bound, consistent with the steering
    assert np.all(np.abs(plan.ay_mps2) <= 0.5 * 9.81 + 1e-4)
    L = vehicle.wheelbase_m
    beta = np.arctan(vehicle.lr_m * np.tan(delta) / L)
    v = plan.vx_mps[:-1] / np.cos(beta)
    assert np.allclose(plan.ay_mps2, v**2 * np.cos(beta) * np.tan(delta) / L)
    # a second replan continues the first: its first steering change is also rate-bounded
    planner.plan(advance(plan, 0.2))
    assert abs(planner.last_controls[0, 1] - delta[1]) <= 0.5 * 0.2 + 1e-3


def test_kinematic_brakes_less_while_it_turns(spielberg):
    """The kinematic plans share grip between braking and cornering (friction ellipse over the box
    bounds): braking into Spielberg T1 from 30 m/s, no interval asks full braking and full
    lateral acceleration at once, and somewhere the plan does both (the ellipse binds)."""
    planner = make_planner("kinematic", spielberg, berline(), **UNTIMED)
    state = PlannerState(400.0, 0.0, 0.0, 30.0, 0.0, 0.0)
    usage = []
    for _ in range(8):
        plan = planner.plan(state)
        assert plan.success, plan.status
        a = planner.last_controls[:, 0]
        a_lim = np.where(a < 0.0, -planner.a_min_mps2, planner.a_max_mps2)
        usage.append((a / a_lim) ** 2 + (plan.ay_mps2 / planner.ay_max_mps2) ** 2)
        state = advance(plan, 0.2)
    usage = np.concatenate(usage)
    assert np.all(usage <= 1.0 + 1e-3)
    assert np.max(usage) >= 0.98


def test_a_failed_fatrop_solve_is_rescued_by_ipopt(spielberg):
    """fatrop starved of iterations: IPOPT, from the same guess, still returns a converged plan."""
    planner = make_planner("2di", spielberg, CAR, fatrop_max_iter=2, **UNTIMED)
    plan = planner.plan(PlannerState(300.0, 0.5, 0.0, 25.0, 0.0, 0.0))
    assert planner.options.solver == "fatrop"
    assert plan.success and planner.stats["rescued"] == 1 and planner.stats["failures"] == 0
    assert plan.s_m[-1] > 300.0 + 60.0  # a real plan: 3 s at 20-25 m/s


@pytest.mark.parametrize("name", ["2di", "kinematic"])
def test_plans_stay_inside_the_track_on_a_curvy_segment(spielberg, name):
    planner = make_planner(name, spielberg, berline(), **UNTIMED)
    half_width = planner.options.half_width_m
    state = PlannerState(1300.0, 0.0, 0.0, 20.0, 0.0, 0.0)  # into Spielberg's tightest corner
    for _ in range(20):
        plan = planner.plan(state)
        assert plan.success, plan.status
        lo = -(spielberg.width_right(plan.s_m) - half_width)
        hi = spielberg.width_left(plan.s_m) - half_width
        assert np.all(plan.n_m[1:] >= lo[1:] - 0.02) and np.all(plan.n_m[1:] <= hi[1:] + 0.02)
        state = advance(plan, 0.4)
    assert state.s_m > 1415.0  # it got round the hairpin (apex near s = 1400 m)


@pytest.mark.parametrize("name", ["2di", "kinematic"])
def test_obstacle_on_the_centreline_is_avoided(spielberg, name):
    planner = make_planner(name, spielberg, berline(), **UNTIMED)
    ob = Obstacle(s_m=160.0, n_m=0.0, radius_m=1.0)
    state = PlannerState(100.0, 0.0, 0.0, 20.0, 0.0, 0.0)
    closest = np.inf
    for _ in range(10):
        plan = planner.plan(state, (ob,))
        assert plan.success, plan.status
        # densify between nodes, then measure ground-frame clearance of the car's centre
        t = np.linspace(0, plan.t_s[-1], 301)
        s, n = np.interp(t, plan.t_s, plan.s_m), np.interp(t, plan.t_s, plan.n_m)
        X, Y = spielberg.from_frenet(s, n)
        Xo, Yo = spielberg.from_frenet(ob.s_m, ob.n_m)
        closest = min(closest, float(np.min(np.hypot(X - Xo, Y - Yo))))
        state = advance(plan, 0.3)
    assert state.s_m > ob.s_m + 10.0
    # the car's centre keeps radius + half-width (+ margin) away: no contact
    assert closest >= ob.radius_m + planner.options.half_width_m


def test_solver_failure_returns_the_shifted_plan_and_is_counted(spielberg):
    good = make_planner("2di", spielberg, CAR, **UNTIMED)
    state = PlannerState(300.0, 0.5, 0.0, 25.0, 0.0, 0.0)
    first = good.plan(state)
    assert first.success
    starved = make_planner("2di", spielberg, CAR, max_iter=0, fatrop_max_iter=0, **UNTIMED)
    failed = starved.plan(state)  # no previous plan: the constant-speed guess, flagged
    assert not failed.success and starved.n_failures == 1
    assert np.all(np.isfinite(failed.s_m)) and failed.s_m[0] == pytest.approx(state.s_m)
    # with a previous plan, a failure returns that plan advanced to the new state
    starved._prev = good._prev
    later = advance(first, 0.2)
    fallback = starved.plan(later)
    assert not fallback.success and starved.n_failures == 2 and starved.n_solves == 2
    assert np.allclose(fallback.s_m[:-1], first.s_m[1:], atol=1e-6)
    assert np.allclose(fallback.vx_mps[:-1], first.vx_mps[1:], atol=1e-6)


def test_warm_start_needs_fewer_iterations(spielberg):
    """Iteration counts (not time) over a few replans: shifted warm start against cold starts."""
    warm = make_planner("2di", spielberg, CAR, **UNTIMED)
    cold = make_planner("2di", spielberg, CAR, **UNTIMED)
    state = PlannerState(500.0, 0.0, 0.0, 30.0, 0.0, 0.0)
    plan = warm.plan(state)
    warm_iters, cold_iters = 0, 0
    for _ in range(10):  # the first 4-5 replans still re-shape the initial plan (20-35 iterations each)
        state = advance(plan, 0.1)
        plan = warm.plan(state)
        warm_iters += warm.last_iterations
        cold.reset()
        cold.plan(state)
        cold_iters += cold.last_iterations
    assert warm.n_failures == 0 and cold.n_failures == 0
    assert warm_iters < cold_iters


def test_second_lap_s_is_continuous(spielberg):
    planner = make_planner("2di", spielberg, CAR, **UNTIMED)
    L = spielberg.length_m
    a = planner.plan(PlannerState(200.0, 0.0, 0.0, 25.0, 0.0, 0.0))
    planner.reset()
    b = planner.plan(PlannerState(200.0 + L, 0.0, 0.0, 25.0, 0.0, 0.0))
    assert b.s_m[0] == pytest.approx(200.0 + L)
    assert np.allclose(b.s_m - L, a.s_m, atol=1e-3) and np.allclose(b.n_m, a.n_m, atol=1e-3)


def test_make_planner_rejects_unknown_names(spielberg):
    with pytest.raises(ParameterError, match="2di, kinematic"):
        make_planner("mpcc", spielberg)
    with pytest.raises(ParameterError, match="step_s"):
        make_planner("2di", spielberg, step_s=0.0)
    with pytest.raises(ParameterError, match=r"edge_tightening_mps.*\[0(\.0)?, 5(\.0)?\]"):
        make_planner("2di", spielberg, edge_tightening_mps=-0.1)
    with pytest.raises(ParameterError, match="edge_tightening_max_m"):
        make_planner("kinematic", spielberg, edge_tightening_max_m=float("nan"))


def test_obstacle_across_the_start_line_is_seen(spielberg):
    """An obstacle just after s = 0 is ahead of a car just before the line (periodic s)."""
    planner = make_planner("2di", spielberg, CAR, **UNTIMED)
    L = spielberg.length_m
    ob = Obstacle(s_m=25.0, n_m=0.0, radius_m=1.0)
    plan = planner.plan(PlannerState(L - 20.0, 0.0, 0.0, 15.0, 0.0, 0.0), (ob,))
    assert plan.success and plan.s_m[-1] > L + 35.0
    t = np.linspace(0, plan.t_s[-1], 301)
    X, Y = spielberg.from_frenet(np.interp(t, plan.t_s, plan.s_m), np.interp(t, plan.t_s, plan.n_m))
    Xo, Yo = spielberg.from_frenet(ob.s_m, ob.n_m)
    assert np.min(np.hypot(X - Xo, Y - Yo)) >= ob.radius_m + planner.options.half_width_m


def test_plans_stay_on_the_track_braking_into_spielberg_turn_1(spielberg):
    """Spielberg T1 (R ~ 14 m at s ~ 450-460 m) approached at 32 m/s from the inside of the
    straight: a 3 s horizon ends inside the corner. Followed perfectly replan after replan, every
    plan keeps the car's footprint inside the track (the old planner, with a speed bound at its last
    node only and the envelope's 9.3 m/s^2 braking, ran its plans past the outside edge here)."""
    car = berline()
    planner = make_planner("2di", spielberg, car, **UNTIMED)
    o = planner.options
    state = PlannerState(387.5, -4.27, 0.0, 32.1, 0.0, 0.0)
    # the edges are tightened with prediction time (HorizonOptions.edge_tightening_*)
    tightening = np.minimum(o.edge_tightening_mps * np.arange(o.n_steps + 1) * o.step_s, o.edge_tightening_max_m)
    assert tightening[-1] > 0.0
    for _ in range(14):
        plan = planner.plan(state)
        assert plan.success, plan.status
        for x in (o.footprint_front_m, -o.footprint_rear_m):
            off = plan.n_m + x * np.sin(plan.xi_rad)
            y = (o.half_width_m + tightening) * np.cos(plan.xi_rad)
            assert np.all(off[1:] + y[1:] <= spielberg.width_left(plan.s_m[1:]) + 0.02)
            assert np.all(off[1:] - y[1:] >= -spielberg.width_right(plan.s_m[1:]) - 0.02)
        # the plan's speeds respect the viability bound: this start is 1.8 m/s above the profile, and
        # braking at the car's limit keeps the excess in v^2 from growing (the profile brakes at the
        # same rate per metre, v^2 - 2 B ds; the excess in v itself grows as both slow down)
        excess = max(0.0, state.vx_mps**2 - float(planner.viable_speed(state.s_m)) ** 2)
        assert np.all(plan.vx_mps[1:] ** 2 <= planner.viable_speed(plan.s_m[1:]) ** 2 + excess + 1.0)
        assert np.all(plan.ax_mps2 >= -planner.straight_braking_mps2 - 1e-6)
        state = advance(plan, 0.2)
    assert state.s_m > 435.0


@pytest.mark.parametrize("name", ["2di", "kinematic"])
def test_viability_profile_can_brake_for_every_corner(spielberg, name):
    """The centreline's v_max(s) lies below the curvature limit sqrt(a_lat / |kappa|) (so well below
    it at the Remus hairpin, R ~ 7.7 m at s ~ 1395 m) and never needs more than the car's
    straight-line braking between two samples (the front brakes' torque limit, ~7.3 m/s^2 for the
    berline). The race line's bound: tests/test_planner_raceline.py."""
    from nearlimits.core.tracking import braking_capability

    car = berline()
    planner = make_planner(name, spielberg, car, viability="centreline", **UNTIMED)
    v = planner.viable_speed(spielberg.s_m)
    a_lat = planner.viability_limits["lateral_mps2"]
    kappa = np.abs(spielberg.kappa_1pm)
    assert np.all(v <= np.sqrt(a_lat / np.maximum(kappa, 1e-9)) + 1e-9)
    hairpin = (spielberg.s_m > 1370) & (spielberg.s_m < 1420)
    assert kappa[hairpin].max() > 0.1
    assert v[hairpin].min() <= math.sqrt(a_lat / kappa[hairpin].max()) + 1e-9
    brake = planner.viability_limits["braking_mps2"]
    assert brake <= braking_capability(car) + 1e-9
    decel = (v[:-1] ** 2 - v[1:] ** 2) / (2 * np.diff(spielberg.s_m))
    assert decel.max() <= brake + 1e-6
    if name == "2di":
        assert a_lat <= APPROX.beta_mps2
