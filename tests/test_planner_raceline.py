"""The planners' speed bound taken from a race line (issue 10): physical facts about the bound and
about plans driven against it.

Cost: about 30-60 s on 2 shared cores (the min-curvature QP on Spielberg, ~7 s, is cached per
process; each solve 10-150 ms).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from nearlimits.core import ParameterError, berline
from nearlimits.core.planners import PlannerState, make_planner
from nearlimits.core.tracking import braking_capability
from nearlimits.storage.tracks import load_track

UNTIMED = {"max_solve_time_s": 30.0}
"""No real-time budget: what a plan is must not depend on the load of a shared CPU."""
HAIRPIN = (1370.0, 1420.0)
"""Spielberg's Remus hairpin (R ~ 7.7 m on the centreline), centreline s, m."""


@pytest.fixture(scope="module")
def spielberg():
    return load_track(None)


@pytest.fixture(scope="module")
def car():
    return berline()


@pytest.mark.parametrize("name", ["2di", "kinematic"])
def test_race_line_bound_is_faster_where_the_line_opens_the_corner(spielberg, car, name):
    """At the Remus hairpin's apex the race line runs a wider radius than the centreline, so its
    bound is higher there (by more than 10 %), and over the lap (the time at the bound, per metre
    of centreline) the race-line bound is faster than the centreline's."""
    line = make_planner(name, spielberg, car, viability="raceline", **UNTIMED)
    centre = make_planner(name, spielberg, car, **UNTIMED)
    assert line.viability_source == "raceline" and centre.viability_source == "centreline"
    assert line.viability_line is not None and centre.viability_line is None
    s = spielberg.s_m
    v_line, v_centre = line.viable_speed(s), centre.viable_speed(s)
    apex = (s > HAIRPIN[0]) & (s < HAIRPIN[1])
    assert v_line[apex].min() >= 1.1 * v_centre[apex].min()
    ds = spielberg.step_m
    assert np.sum(ds / v_line) < 0.95 * np.sum(ds / v_centre)


def test_race_line_bound_respects_the_planner_limits_along_the_line(spielberg, car):
    """The 2DI's race-line bound is the QSS profile of the line on the planner's own limits: along
    the line's arc length it never asks more lateral acceleration than margin * beta, nor more
    deceleration between two samples than the car's straight-line braking; the bound at each
    centreline sample is the line's speed at its point there."""
    planner = make_planner("2di", spielberg, car, viability="raceline", **UNTIMED)
    line = planner.viability_line
    a = planner.approximation
    np.testing.assert_allclose(planner.viable_speed(line.track_s_m), line.v_mps, rtol=0, atol=1e-9)
    assert np.max(np.abs(line.v_mps**2 * line.kappa_1pm)) <= planner.approximation_margin * a.beta_mps2 + 1e-6
    ds = np.diff(np.append(line.s_m, line.length_m))
    decel = (line.v_mps**2 - np.roll(line.v_mps, -1) ** 2) / (2 * ds)
    assert decel.max() <= planner.straight_braking_mps2 + 1e-6
    assert abs(planner.straight_braking_mps2 - braking_capability(car)) < 1e-12


def test_wet_road_scales_the_bound_by_the_square_root_of_mu(spielberg, car):
    """mu = 0.6 scales every bound of the approximation by 0.6 (``at_friction``), the braking to
    the car's at mu = 0.6, and the cornering speeds of the bound by sqrt(0.6) (v^2 kappa = a_y):
    the minimum speed at each corner's apex (the hairpin, and turn 1) within 2 %."""
    dry = make_planner("2di", spielberg, car, viability="raceline", **UNTIMED)
    wet = make_planner("2di", spielberg, car, mu=0.6, viability="raceline", **UNTIMED)
    assert wet.approximation.beta_mps2 == pytest.approx(0.6 * dry.approximation.beta_mps2)
    assert wet.straight_braking_mps2 == pytest.approx(braking_capability(car, 0.6))
    s = spielberg.s_m
    for lo, hi in (HAIRPIN, (400.0, 520.0)):
        zone = (s > lo) & (s < hi)
        ratio = wet.viable_speed(s)[zone].min() / dry.viable_speed(s)[zone].min()
        assert ratio == pytest.approx(math.sqrt(0.6), rel=0.02)


def line_state(track, line, s_m: float) -> PlannerState:
    """The state of a car on the race line at centreline s at the line's QSS speed (heading on the
    line, no side slip, the yaw rate of the line's curvature)."""
    i = int(np.argmin(np.abs(line.track_s_m - s_m)))
    xi = (line.psi_rad[i] - float(track.heading(line.track_s_m[i])) + math.pi) % (2 * math.pi) - math.pi
    v = float(line.v_mps[i])
    return PlannerState(float(line.track_s_m[i]), float(line.n_m[i]), xi, v, 0.0, v * float(line.kappa_1pm[i]))


def advance(plan, dt):
    """The state the plan predicts after dt (the plan followed perfectly)."""
    f = lambda a: float(np.interp(dt, plan.t_s, a))  # noqa: E731
    return PlannerState(f(plan.s_m), f(plan.n_m), f(plan.xi_rad), f(plan.vx_mps), f(plan.vy_mps),
                        f(plan.yaw_rate_radps))


@pytest.mark.parametrize("s0", [330.0, 1300.0, 2350.0])
def test_plans_from_the_race_line_at_its_speed_keep_inside_the_track(spielberg, car, s0):
    """From a state on the race line at its QSS speed (braking into turn 1, into the Remus
    hairpin, and through the fast turns 6-7), plan after plan, followed perfectly, keeps every
    footprint corner inside the track (the bound lets the plan carry the line's speed; the ellipse
    and the track limits must still make the corner)."""
    planner = make_planner("2di", spielberg, car, viability="raceline", **UNTIMED)
    o = planner.options
    state = line_state(spielberg, planner.viability_line, s0)
    for _ in range(12):
        plan = planner.plan(state)
        assert plan.success, plan.status
        for x in (o.footprint_front_m, -o.footprint_rear_m):
            off = plan.n_m + x * np.sin(plan.xi_rad)
            y = o.half_width_m * np.cos(plan.xi_rad)
            assert np.all(off[1:] + y[1:] <= spielberg.width_left(plan.s_m[1:]) + 0.02)
            assert np.all(off[1:] - y[1:] >= -spielberg.width_right(plan.s_m[1:]) - 0.02)
        state = advance(plan, 0.2)
    assert state.s_m > s0 + 60.0


def test_a_given_profile_or_line_is_used_and_bad_ones_are_refused(spielberg, car):
    """An array (m/s per track sample) or a RaceLine is the bound as given; an unknown name or an
    array of the wrong shape or with non-positive speeds is refused naming the field."""
    base = make_planner("2di", spielberg, car, viability="raceline", **UNTIMED)
    v = np.full(len(spielberg.s_m), 20.0)
    assert np.all(make_planner("2di", spielberg, car, viability=v, **UNTIMED).viable_speed(spielberg.s_m) == 20.0)
    again = make_planner("2di", spielberg, car, viability=base.viability_line, **UNTIMED)
    np.testing.assert_allclose(again.viable_speed(spielberg.s_m), base.viable_speed(spielberg.s_m))
    for bad in ("apex", v[:-1], np.zeros_like(v)):
        with pytest.raises(ParameterError, match="viability"):
            make_planner("2di", spielberg, car, viability=bad, **UNTIMED)
    with pytest.raises(ParameterError, match="mu"):
        make_planner("2di", spielberg, car, mu=0.0)


def test_the_bound_beside_the_line_is_the_tighter_parallel_curve_on_a_circle():
    """On a circle of radius R, with the centreline as the line, the bound at an offset d from it
    is the steady-state speed of the concentric circle of radius R - |d| (the inside one, on
    either side of the line): v(d) / v(0) = sqrt(1 - |d| / R), to the ellipse profile's accuracy;
    on the line it is the line's own speed exactly."""
    from nearlimits.core.approximation import paper_approximation
    from nearlimits.core.planners.viability import OffsetField
    from nearlimits.core.raceline import centreline
    from nearlimits.core.speed_profile import grip_limits
    from nearlimits.core.track import parse_tum_csv

    R = 80.0
    t = np.linspace(0.0, 2 * np.pi, 400, endpoint=False)
    track = parse_tum_csv("\n".join(f"{R * math.cos(a)},{R * math.sin(a)},6,6" for a in t), "circle",
                          smoothing_m=0.0)
    line = centreline(track, grip_limits(paper_approximation(), berline()))
    field = OffsetField(track, line, line.v_mps, lateral_mps2=8.0, braking_mps2=7.0, accel_mps2=3.0,
                        v_max_mps=90.0)
    s = track.s_m[::40]
    np.testing.assert_array_equal(field(s, np.zeros_like(s)), line.v_mps[::40])
    for d in (2.0, 5.0):
        expected = math.sqrt(1.0 - d / R)
        for n in (d, -d):  # left is the inside of this anticlockwise circle; right gets the same
            np.testing.assert_allclose(field(s, np.full_like(s, n)) / line.v_mps[::40], expected, rtol=2e-3)


def test_a_plan_beside_the_race_line_is_bounded_below_the_line_speed(spielberg, car):
    """Into the Remus hairpin (a right-hander), a plan started 3 m to the right of the race line
    (its inside) at the line's speed must come below the line's speed where the line's own bound
    would have let it carry it: the bound depends on the offset. The centreline-bound planner's
    plan is not bounded that way (its rows across the track are 0)."""
    planner = make_planner("2di", spielberg, car, viability="raceline", **UNTIMED)
    line = planner.viability_line
    state = line_state(spielberg, line, 1330.0)
    beside = PlannerState(state.s_m, state.n_m - 3.0, state.xi_rad, state.vx_mps, state.vy_mps, state.yaw_rate_radps)
    plan = planner.plan(beside)
    assert plan.success, plan.status
    field = planner.viability_field(plan.s_m, plan.n_m)
    on_line = planner.viable_speed(plan.s_m)
    assert np.all(field <= on_line + 1e-9)
    # the offset costs speed on the way in: 3 m inside the line, 3 % or more somewhere before the apex
    # (read along that offset, not at the plan's nodes: the plan rejoins the line as it brakes)
    s_in = np.linspace(state.s_m, state.s_m + 60.0, 61)
    inside = planner.viability_field(s_in, np.interp(s_in, spielberg.s_m, line.n_m) - 3.0)
    assert np.min(inside / planner.viable_speed(s_in)) < 0.97
    # and the plan comes down to the lower bound: the state starts 0.6 m/s above it, and the bound
    # itself falls at the braking limit here, so the excess shrinks step by step and is gone by
    # node 5 (the NLP bounds the field's local linear model, hence 0.1 m/s)
    excess = plan.vx_mps - field
    assert excess[1] > 0.2 and np.all(np.diff(excess[1:5]) < 0.0)
    assert np.all(excess[5:] <= 0.1)
    assert make_planner("2di", spielberg, car, **UNTIMED).viability_field is None
