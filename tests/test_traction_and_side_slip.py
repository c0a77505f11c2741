"""The drive left while cornering (the traction ellipse) and the 2DI's side-slip: the limits the
planner and the speed profile share, and what the planner makes of a sliding car's state."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from nearlimits.core.approximation import ConvexApproximation
from nearlimits.core.planners import PlannerState, make_planner
from nearlimits.core.planners.viability import ellipse_speed_profile
from nearlimits.core.speed_profile import ax_interval, grip_limits, qss_speed_profile, traction_bound
from nearlimits.core.track import Track
from nearlimits.core.tracking import (
    TrackingGains,
    braking_capability,
    cornering_drive_limit,
    drive_capability,
)
from nearlimits.core.vehicle import GRAVITY_MPS2, berline
from nearlimits.storage.files import data_path


@pytest.fixture(scope="module")
def approx():
    return ConvexApproximation.from_dict(json.loads(data_path("berline-approximation.json").read_text()))


def test_drive_ends_where_the_controller_keeps_the_axle_for_cornering():
    # k_d mu g: 0.85 of the friction circle at mu = 1 is 8.34 m/s^2, and it scales with the road
    assert cornering_drive_limit(1.0) == pytest.approx(TrackingGains().drive_friction_share * GRAVITY_MPS2)
    assert cornering_drive_limit(0.6) == pytest.approx(0.6 * cornering_drive_limit(1.0))
    assert cornering_drive_limit(1.0, 1.0) == pytest.approx(GRAVITY_MPS2)


def test_traction_bound_is_the_ellipse_then_the_tires_drag():
    a_d = 8.0
    assert traction_bound(4.0, 0.0, a_d) == pytest.approx(4.0)
    assert traction_bound(4.0, 0.6 * a_d, a_d) == pytest.approx(4.0 * 0.8)  # sqrt(1 - 0.36)
    assert traction_bound(4.0, -0.6 * a_d, a_d) == pytest.approx(4.0 * 0.8)  # either way round
    assert traction_bound(4.0, a_d, a_d) == pytest.approx(0.0)
    # beyond it no drive is left: a_x |a_x| = a_max^2 (1 - r^2) < 0
    assert traction_bound(4.0, 1.25 * a_d, a_d) == pytest.approx(-4.0 * 0.75)


def stadium(straight_m=300.0, radius_m=60.0, ds=1.0):
    arc = int(math.pi * radius_m / ds)
    kappa = np.concatenate([np.zeros(int(straight_m / ds)), np.full(arc, 1.0 / radius_m)] * 2)
    return np.arange(len(kappa)) * ds, kappa, len(kappa) * ds


def test_the_speed_profile_accelerates_out_of_a_corner_only_on_the_traction_ellipse(approx):
    car = berline()
    plain = grip_limits(approx, car)
    a_d = cornering_drive_limit(1.0)
    traction = dataclasses.replace(plain, drive_lateral_mps2=a_d)
    s, kappa, length = stadium()
    with_drive = qss_speed_profile(s, kappa, length, plain)
    limited = qss_speed_profile(s, kappa, length, traction)
    # every tangential acceleration of the limited profile obeys the traction ellipse, whose drive
    # semi-axis is a_X^max(v) capped by the car's drive at speed (GripLimits.ax_max) ...
    ay = limited.v_mps**2 * kappa
    assert np.all(limited.ax_mps2 <= traction_bound(traction.ax_max(limited.v_mps), ay, a_d) + 1e-9)
    # ... which binds at the corner exits, so the lap is slower, and never faster anywhere
    assert limited.lap_time_s > with_drive.lap_time_s + 0.05
    assert np.all(limited.v_mps <= with_drive.v_mps + 1e-9)
    # on the straight away from the corners (a_y = 0) both accelerate alike
    lo, hi = ax_interval(traction, np.array([20.0]), np.array([0.0]), np.array([0.0]))
    lo0, hi0 = ax_interval(plain, np.array([20.0]), np.array([0.0]), np.array([0.0]))
    assert hi[0] == pytest.approx(hi0[0]) and lo[0] == pytest.approx(lo0[0])
    # an infinite limit is the paper's approximation alone
    same = qss_speed_profile(s, kappa, length, dataclasses.replace(plain, drive_lateral_mps2=math.inf))
    assert np.array_equal(same.v_mps, with_drive.v_mps)


def test_the_ellipse_pass_drives_out_of_a_corner_on_the_traction_ellipse():
    # a corner that opens out over 80 m (curvature falling linearly): the car accelerates while it
    # still corners, which is where the traction ellipse binds
    arc, ramp = np.full(150, 1.0 / 60.0), np.linspace(1.0 / 60.0, 0.0, 80)
    kappa = np.concatenate([np.zeros(300), arc, ramp, np.zeros(300)])
    kwargs = dict(lateral_mps2=8.55, braking_mps2=7.3, accel_mps2=4.0, v_max_mps=90.0)
    free = ellipse_speed_profile(kappa, 1.0, **kwargs)
    limited = ellipse_speed_profile(kappa, 1.0, drive_lateral_mps2=8.34, **kwargs)
    exit_ramp = slice(450, 530)
    assert np.all(limited <= free + 1e-12)
    assert np.max(free[exit_ramp] - limited[exit_ramp]) > 0.1  # m/s slower out of the corner
    assert np.allclose(limited[310:440], free[310:440])  # the same at the steady lateral limit


def ring_track(radius_m=80.0, n=400):
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    return Track.from_arrays(radius_m * np.cos(t), radius_m * np.sin(t), np.full(n, 6.0), np.full(n, 6.0),
                             name="ring", smoothing_m=0.0)


@pytest.fixture(scope="module")
def ring_planner():
    # the VM, not compiled C: this NLP (with the traction row) is built for these two plans only
    return make_planner("2di", ring_track(), vehicle=berline(), drive_lateral_mps2=cornering_drive_limit(1.0),
                        codegen=False)


def test_a_sliding_car_is_planned_from_its_velocity_vector(ring_planner):
    # body 0.1 rad left of the track, sliding right at 2 m/s: the velocity points along the track
    vx, vy = 20.0, -20.0 * math.tan(0.1)
    x0 = ring_planner._x0(PlannerState(s_m=10.0, n_m=0.5, xi_rad=0.1, vx_mps=vx, vy_mps=vy, yaw_rate_radps=0.25))
    assert x0[2] == pytest.approx(0.0, abs=1e-12)  # the course angle
    assert x0[3] == pytest.approx(math.hypot(vx, vy))  # the speed
    assert x0[4] == 0.0
    assert x0[5] == 0.25  # the yaw rate as measured
    # the side-slip growing at 0.05 rad/s: the path turns at 0.20 rad/s, and the plan starts from that
    x0 = ring_planner._x0(PlannerState(s_m=10.0, n_m=0.5, xi_rad=0.1, vx_mps=vx, vy_mps=vy, yaw_rate_radps=0.25,
                                       course_rate_radps=0.20))
    assert x0[5] == 0.20


def test_the_loop_measures_the_turn_rate_of_the_velocity_vector():
    """The closed loop hands the planner the course rate: heading plus side-slip, differenced over
    the last 50 ms of the plant's 10 ms checks. A body yawing at 0.3 rad/s while its side-slip
    falls at 0.1 rad/s moves along a path turning at 0.2 rad/s."""
    from nearlimits.core.drive_loop import LoopState, PeriodLog, _course_rate
    from nearlimits.core.model import IPSI, IVX, IVY, STATE_SIZE

    t = np.arange(1, 11) * 0.01
    states = np.zeros((10, STATE_SIZE))
    states[:, IPSI] = 0.3 * t
    beta = 0.05 - 0.1 * t
    states[:, IVX], states[:, IVY] = 20.0 * np.cos(beta), 20.0 * np.sin(beta)
    log = PeriodLog(states=states[:0], controls=np.zeros((0, 3)), t_s=t[:0], check_states=states, ay_mps2=t[:0])
    loop = LoopState(plant=states[-1], integral=0.0, logs=(log,))
    assert _course_rate(loop) == pytest.approx(0.2, abs=1e-9)
    assert _course_rate(LoopState(plant=states[-1], integral=0.0)) is None  # nothing measured yet


def test_plans_do_not_crab_for_speed(ring_planner):
    # the speed bounds are on v_x: a plan sliding at v_y = 0.2 v_x moves 2 % faster than they allow
    plan = ring_planner.plan(PlannerState(s_m=0.0, n_m=0.0, xi_rad=0.0, vx_mps=20.0, vy_mps=0.0,
                                          yaw_rate_radps=20.0 / 80.0))
    assert plan.success
    ratio = np.abs(plan.vy_mps) / plan.vx_mps
    assert np.max(ratio) <= ring_planner.vy_ratio_max + 1e-3
    assert np.max(np.hypot(plan.vx_mps, plan.vy_mps) / plan.vx_mps) < 1.0015


def test_planned_drive_obeys_the_traction_ellipse(ring_planner):
    # from a slow start on the ring the plan accelerates while cornering: its drive is on the ellipse
    p = ring_planner
    assert p.drive_lateral_mps2 == pytest.approx(cornering_drive_limit(1.0))
    plan = p.plan(PlannerState(s_m=100.0, n_m=0.0, xi_rad=0.0, vx_mps=15.0, vy_mps=0.0, yaw_rate_radps=15.0 / 80.0))
    assert plan.success
    ax, ay = plan.ax_mps2, plan.ay_mps2
    vx = plan.vx_mps[: len(ax)]  # each interval's limits are at its start speed
    # the drive semi-axis: the margin times a_X^max(v), capped by the car's drive at speed
    bound = traction_bound(p.grip_limits.ax_max(vx), ay, p.drive_lateral_mps2)
    assert np.all(ax <= bound + 0.02)
    # and the bound binds: the plan accelerates as hard as the ellipse lets it somewhere
    assert np.max(ax - bound) > -0.05
    assert np.max(np.abs(ay)) > 0.5 * p.drive_lateral_mps2


@pytest.mark.parametrize("mu", [1.0, 0.6])
def test_the_controller_drives_within_the_road_it_is_on(mu):
    """The tracking controller's force distribution is for the road the car is on (``road_mu``):
    asked for full drive in a turn, it gives the driven (front) axle drive below k_d mu g of
    lateral acceleration and none above it, on the wet road as on the dry one. (It assumed mu = 1
    everywhere before, which drove a wet car's front axle past its grip.)"""
    import jax.numpy as jnp

    from nearlimits.core.tracking_longitudinal import axle_forces

    car, gains, vx = berline(), TrackingGains(), 20.0
    a_d = cornering_drive_limit(mu)

    def front_drive(ay):
        ff, _fr, _fyf = axle_forces(car, gains, jnp.float64(vx), jnp.float64(ay / vx**2), jnp.float64(4.0),
                                    braking_capability(car, mu), mu, drive_capability(car, mu))
        return float(ff)

    assert front_drive(0.5 * a_d) > 0.2 * car.mass_kg * 4.0
    assert front_drive(1.02 * a_d) <= 0.0


@pytest.mark.parametrize("mu", [0.6, 0.45])
def test_full_throttle_drive_is_sized_on_the_load_of_the_road(mu):
    """Far behind its plan the controller asks ~26 m/s^2; the front-driven berline's axle load is
    then estimated at the acceleration the car reaches on this road, so the drive it is given is
    k_d mu F_zf with F_zf = M (g l_r - h a_drive(mu)) / L, straight ahead (grip, not the motor,
    limits it on these roads). With the dry road's a_drive the front load came out 410-660 N low
    and the drive 4-7 % short."""
    import jax.numpy as jnp

    from nearlimits.core.tracking_longitudinal import axle_forces

    car, gains = berline(), TrackingGains()
    a_drive = drive_capability(car, mu)
    ff, fr, _ = axle_forces(car, gains, jnp.float64(20.0), jnp.float64(0.0), jnp.float64(26.0),
                            braking_capability(car, mu), mu, a_drive)
    fzf = car.mass_kg * (GRAVITY_MPS2 * car.lr_m - car.cog_height_m * a_drive) / car.wheelbase_m
    assert gains.drive_friction_share * mu * fzf < 2.0 * car.torque_front_max_nm / car.wheel_radius_m
    assert float(ff) == pytest.approx(gains.drive_friction_share * mu * fzf, rel=1e-6)
    assert float(fr) == 0.0  # no motor on the rear axle


def _torques_at_side_slip(beta, a_cmd, vx=20.0):
    """(front, rear) wheel torques, N m, for axle brake or drive forces 0.6 / 0.4 of m a_cmd (inside
    the torque box) at side-slip ``beta`` (rad), wheels rolling without slip (the slip limiter
    stays out), no steer."""
    import jax.numpy as jnp

    from nearlimits.core.model import STATE_SIZE
    from nearlimits.core.tracking_longitudinal import wheel_torques

    car = berline()
    s = np.zeros(STATE_SIZE)
    s[3], s[4] = vx, vx * math.tan(beta)
    s[10:14] = vx / car.wheel_radius_m
    ff, fr = 0.6 * car.mass_kg * a_cmd, 0.4 * car.mass_kg * a_cmd
    t_f, t_r = wheel_torques(car, TrackingGains(), jnp.asarray(s), 0.0, ff, fr, 0.0, a_cmd)
    return float(t_f), float(t_r)


def test_side_slip_moves_the_rear_brakes_to_the_front():
    """Braking with the rear axle sliding: its brakes come off (beta_soft_rad to beta_hard_rad of
    side-slip) and the brake torque they release goes to the front wheels, so the car still
    decelerates as planned. Without the transfer a braking turn at 0.07-0.09 rad of side-slip
    decelerated at 5-6 m/s^2 against 6.5-7.3 planned and ran 6.9 m wide (Silverstone,
    docs/near-limit-laps.md)."""
    car, gains, a_cmd = berline(), TrackingGains(), -4.0
    ff, fr = 0.6 * car.mass_kg * a_cmd, 0.4 * car.mass_kg * a_cmd  # the helper's axle brake forces, N
    inertia = car.wheel_inertia_kgm2 * a_cmd / car.wheel_radius_m
    nominal_f = 0.5 * ff * car.wheel_radius_m + inertia
    nominal_r = 0.5 * fr * car.wheel_radius_m + inertia

    def torques(beta):
        return _torques_at_side_slip(beta, a_cmd)

    assert torques(0.0) == pytest.approx((nominal_f, nominal_r), rel=1e-12)
    assert gains.beta_hard_rad < gains.spin_soft_rad  # between them: the rear brakes off, the front ones all on
    t_f, t_r = torques(0.5 * (gains.beta_hard_rad + gains.spin_soft_rad))
    assert t_r == 0.0 and t_f == pytest.approx(nominal_f + nominal_r, rel=1e-12)
    halfway = torques(0.5 * (gains.beta_soft_rad + gains.beta_hard_rad))
    assert halfway[1] == pytest.approx(0.5 * nominal_r, rel=1e-9)
    assert sum(halfway) == pytest.approx(nominal_f + nominal_r, rel=1e-12)  # the total brake torque is kept


def test_a_spinning_car_comes_off_the_front_brakes_too():
    """Past ``spin_soft_rad`` of side-slip the front brakes come off as well, fully at
    ``spin_hard_rad`` (the planners' |v_y| <= 0.2 v_x), so that braking stops moving load off the
    rear axle; drive torque is left alone (it does not unload the rear)."""
    gains = TrackingGains()

    def front_torque(beta, a_cmd):
        return _torques_at_side_slip(beta, a_cmd, vx=40.0)[0]

    all_on = front_torque(0.5 * (gains.beta_hard_rad + gains.spin_soft_rad), -4.0)
    assert all_on < 0.0
    halfway = 0.5 * (gains.spin_soft_rad + gains.spin_hard_rad)
    assert front_torque(halfway, -4.0) == pytest.approx(0.5 * all_on, rel=1e-9)
    assert front_torque(gains.spin_hard_rad + 0.05, -4.0) == 0.0
    assert front_torque(gains.spin_hard_rad + 0.05, 2.0) == pytest.approx(front_torque(0.0, 2.0), rel=1e-12)


@pytest.fixture(scope="module")
def sochi():
    from pathlib import Path

    from nearlimits.core.track import parse_tum_csv

    path = Path(__file__).parent / "data" / "tracks" / "Sochi.csv"
    return parse_tum_csv(path.read_text(), "Sochi")


def test_braking_at_62_mps_through_a_curve_does_not_spin_the_car(sochi):
    """Sochi's curved back straight (TUM racetrack database, never tuned on): the race-line bound
    brakes from 62 to 20 m/s over 300 m with 4-6 m/s^2 of lateral acceleration, above the
    berline's yaw-critical speed at that deceleration (46 m/s at -5.7 m/s^2). With the front brakes
    on at any side-slip the car's side-slip grew for 4 s to 0.57 rad and it left the track by
    17 m at s = 4657 m; with them released past ``spin_soft_rad`` it stays on the track."""
    from nearlimits.core.closed_loop import drive

    m = drive(sochi, "2di", distance_m=900.0, start_s_m=3900.0, start_speed_mps=60.0, wait_for_planner=True,
              planner_options={"viability": "raceline"}).metrics
    assert m["completed"] and m["end_reason"] == "completed"
    assert m["max_speed_mps"] > 60.0  # it did arrive at the braking zone at speed
    assert m["track_violations"] == 0
