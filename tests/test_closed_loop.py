"""Closed loop: the tracking controller on the 9-DoF plant, the metrics, and MPC runs on the default circuit.

Cost on 2 shared cores: about 60-90 s (JIT compile of the period integrator ~5 s once, two
400 m MPC segments ~15-25 s each, the rest fast with a scripted planner).
"""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest

from nearlimits.core import berline, initial_state
from nearlimits.core.closed_loop import configure, drive
from nearlimits.core.drive_loop import init, step
from nearlimits.core.drive_metrics import collision_count, count_runs
from nearlimits.core.planners import Obstacle, Plan, PlannerState
from nearlimits.core.track import Track, parse_tum_csv
from nearlimits.core.tracking import (
    TrackingGains,
    braking_capability,
    dynamic_understeer_table,
    reference_from_samples,
    understeer_gradient,
)
from nearlimits.core.tracking_period import compiled_period_programs, run_period
from nearlimits.core.vehicle import GRAVITY_MPS2, preset
from nearlimits.storage import data_path

VEH = berline()


def _circle_run(radius_m: float, speed_mps: float, seconds: float):
    """Follow a circle of the given radius at constant speed; the reference is rebuilt every 0.1 s
    from the car's angle (as a replanning planner would). Starts on the circle with the steady
    yaw rate. Returns (lateral errors, lateral accelerations) every 1 ms."""
    gains = TrackingGains()
    k_us = understeer_gradient(VEH)
    state = np.array(initial_state(VEH, speed_mps, 0.0, jnp.float64))
    state[5] = speed_mps / radius_m
    integ = jnp.asarray(0.0, jnp.float64)
    errs, ays = [], []
    t = np.arange(301) * 0.01
    for _ in range(int(round(seconds / 0.1))):
        phi0 = math.atan2(state[0], radius_m - state[1])
        phi = phi0 + speed_mps * t / radius_m
        ref = reference_from_samples(
            radius_m * np.sin(phi), radius_m * (1 - np.cos(phi)), np.full(301, speed_mps), np.zeros(301), 0.01
        ).stacked()
        s, integ, _, _, logs = run_period(
            VEH, gains, k_us, jnp.asarray(state), integ, ref, 1.0, 100, 1e-3, 0.01, round(braking_capability(VEH), 3)
        )
        state = np.asarray(s)
        logs = np.asarray(logs)
        errs.append(logs[:, 0])
        ays.append(logs[:, 3])
    return np.concatenate(errs), np.concatenate(ays)


@pytest.fixture(scope="module")
def circle_run():
    # R = 100 m at 24.5 m/s: v^2/R = 6.0 m/s^2 = 0.61 g, well inside the ~0.88 g the plant holds.
    return _circle_run(100.0, 24.5, 10.0)


def test_circle_lateral_error_is_small(circle_run):
    # Bound: 0.2 m is a fifth of the 0.91 m the planner keeps between the CoM and a track edge and
    # below the paper's 0.25 m RMS. The car starts with no side-slip and ends up ~0.35 m outside
    # while it builds; the feedback and the integral remove that within a few seconds: the last
    # 3 s of 10 s must be inside the bound.
    e, _ = circle_run
    settled = e[-3000:]
    assert np.max(np.abs(settled)) < 0.2
    assert np.sqrt(np.mean(settled**2)) < 0.1


def test_plant_reaches_the_planned_lateral_acceleration(circle_run):
    _, ay = circle_run
    target = 24.5**2 / 100.0
    # the CoM's physical body-frame acceleration averaged over the last 3 s: within 3 %
    assert abs(np.mean(ay[-3000:]) - target) < 0.03 * target
    # and it is a left turn: every sample positive
    assert np.min(ay[-3000:]) > 0.5 * target


def test_braking_capability_is_the_front_brake_limit():
    # front brakes: 2 x 1500 N m / 0.313 m = 9.58 kN; the rear adds its unloaded tires' grip.
    a = braking_capability(VEH) / 0.95
    front_only = 2 * 1500 / VEH.wheel_radius_m / VEH.mass_kg
    assert front_only < a < 9.81
    assert 7.0 < a < 8.0


def _braking_circle_run(vehicle, gains, radius_m: float, speed_mps: float, decel_mps2: float, seconds: float):
    """Brake at ``decel_mps2`` along a circle from ``speed_mps``, starting in the steady turn; the
    reference (speed falling at the deceleration) is rebuilt every 0.1 s from the car's angle and
    speed. Returns the lateral errors every 1 ms."""
    k_us = understeer_gradient(vehicle)
    state = np.array(initial_state(vehicle, speed_mps, 0.0, jnp.float64))
    state[5] = speed_mps / radius_m
    integ = jnp.asarray(0.0, jnp.float64)
    errs = []
    t = np.arange(301) * 0.01
    for _ in range(int(round(seconds / 0.1))):
        v0 = float(np.hypot(state[3], state[4]))
        v = np.maximum(v0 - decel_mps2 * t, 1.0)
        phi = math.atan2(state[0], radius_m - state[1]) + np.concatenate([[0.0], np.cumsum(v[:-1] * 0.01)]) / radius_m
        ref = reference_from_samples(radius_m * np.sin(phi), radius_m * (1 - np.cos(phi)), v, -decel_mps2 + 0 * t, 0.01)
        s, integ, _, _, logs = run_period(
            vehicle,
            gains,
            k_us,
            jnp.asarray(state),
            integ,
            ref.stacked(),
            1.0,
            100,
            1e-3,
            0.01,
            round(braking_capability(vehicle), 3),
        )
        state = np.asarray(s)
        errs.append(np.asarray(logs)[:, 0])
    return np.concatenate(errs)


def test_understeer_falls_under_braking_and_the_bmw_is_neutral_at_rest():
    # Braking moves M h a_x / L of load to the front; cornering stiffness follows the load, so the
    # understeer gradient falls. At a_x = 0 the table is the static gradient.
    for vehicle in (VEH, preset("bmw_320i")):
        grid, k_us = (np.asarray(t) for t in dynamic_understeer_table(vehicle))
        assert np.all(np.diff(k_us) > 0.0)
        assert np.interp(0.0, grid, k_us) == pytest.approx(understeer_gradient(vehicle), abs=1e-5)
    # CommonRoad's tire has K_y proportional to F_z on both axles: a neutral car at rest (|K_us| below
    # 0.01 deg/g), oversteering under any braking, with a critical speed under 35 m/s at 5 m/s^2
    bmw = preset("bmw_320i")
    grid, k_us = (np.asarray(t) for t in dynamic_understeer_table(bmw))
    assert abs(math.degrees(understeer_gradient(bmw)) * 9.81) < 0.01
    k_brake = np.interp(-5.0, grid, k_us)
    assert k_brake < 0.0 and math.sqrt(bmw.wheelbase_m / -k_brake) < 35.0


@pytest.fixture(scope="module")
def bmw_braking_turns():
    # R = 200 m from 40 m/s (a_y = 8 m/s^2) braking at 4 m/s^2 for 3 s: the BMW's critical speed
    # at 4 m/s^2 is ~37 m/s; the total demand (0.92 g at the start) is inside its grip.
    bmw = preset("bmw_320i")
    return {
        flag: _braking_circle_run(bmw, TrackingGains(yaw_stabilization=flag), 200.0, 40.0, 4.0, 3.0)
        for flag in (False, True)
    }


def test_oversteer_compensation_cuts_the_drift_of_an_oversteering_car_on_a_braking_turn(bmw_braking_turns):
    # Without it the car, past its critical speed and steered by its at-rest slip tables, turns
    # inside the circle (left positive): more than 3 m after 3 s (measured 6.1 m).
    off, on = bmw_braking_turns[False], bmw_braking_turns[True]
    assert off[-1] > 3.0
    # the dynamic understeer in the feedforward and the raised yaw damping: measured 3.3 m (the
    # at-rest slip tables still miss the slips' nonlinear shift under braking); bound 0.7 of it
    assert np.max(np.abs(on)) < 0.7 * np.max(np.abs(off))


# ---- scripted planners on a circular track --------------------------------------------------


def _ring(radius=80.0, width=6.0) -> Track:
    phi = np.linspace(0.0, 2 * np.pi, 400, endpoint=False)
    return Track.from_arrays(
        radius * np.cos(phi), radius * np.sin(phi), np.full(400, width), np.full(400, width), name="ring"
    )


class CentrelinePlanner:
    """A constant-speed plan along a fixed lateral offset (a stand-in for an MPC)."""

    name = "centreline"

    def __init__(self, track, speed=15.0, offset=0.0, fail_every=0, raise_every=0):
        self.track, self.speed, self.offset = track, speed, offset
        self.fail_every, self.raise_every = fail_every, raise_every
        self.calls = self.failures = self.raises = 0

    def reset(self):
        pass

    def plan(self, state: PlannerState, obstacles=()):
        self.calls += 1
        if self.raise_every and self.calls % self.raise_every == 0:
            self.raises += 1
            raise RuntimeError("scripted planner error")
        ok = not (self.fail_every and self.calls % self.fail_every == 0)
        self.failures += int(not ok)
        t = np.arange(16) * 0.2
        s = state.s_m + self.speed * t
        n = state.n_m + (self.offset - state.n_m) * np.minimum(t / 1.0, 1.0)
        z = np.zeros(16)
        return Plan(
            t_s=t,
            s_m=s,
            n_m=n,
            xi_rad=z,
            vx_mps=np.full(16, self.speed),
            vy_mps=z,
            yaw_rate_radps=z,
            ax_mps2=z[:15],
            ay_mps2=z[:15],
            apsi_radps2=z[:15],
            solve_time_s=0.0,
            success=ok,
        )


@pytest.fixture(scope="module")
def ring():
    return _ring()


@pytest.fixture(scope="module")
def ring_lap(ring):
    planner = CentrelinePlanner(ring, speed=15.0, fail_every=4, raise_every=7)
    res = drive(ring, planner, laps=1, start_speed_mps=15.0)
    return planner, res


def test_ring_lap_time_and_consistency(ring, ring_lap):
    _, res = ring_lap
    m = res.metrics
    assert m["completed"] and m["end_reason"] == "completed"
    # a lap at the plan's 15 m/s: the centreline is 2 pi 80 m (within 1 %)
    assert m["lap_time_s"] == pytest.approx(ring.length_m / 15.0, rel=0.01)
    assert m["lap_time_s"] == pytest.approx(m["distance_m"] / m["average_speed_mps"], rel=1e-9)
    assert m["average_speed_mps"] == pytest.approx(m["distance_m"] / m["sim_time_s"], rel=1e-9)
    # steady turn at 15 m/s on R = 80 m: a_y = 2.8 m/s^2
    assert m["max_lateral_accel_mps2"] >= m["p99_lateral_accel_mps2"] >= 0.9 * 15.0**2 / 80.0
    assert m["rms_lateral_error_m"] <= m["max_lateral_error_m"] < 0.3
    assert m["track_violations"] == 0 and m["collisions"] == 0
    sp = m["speed_profile"]
    assert len(sp["s_m"]) == len(sp["v_mps"]) == len(res.replay["t_s"])
    # 1 g curve speed of the ring: sqrt(9.81 * 80)
    assert np.median(sp["v_1g_mps"]) == pytest.approx(math.sqrt(9.81 * 80.0), rel=0.02)


def test_solver_failures_and_errors_are_counted_not_fatal(ring_lap):
    planner, res = ring_lap
    m = res.metrics
    assert m["completed"]
    assert m["planner_errors"] == planner.raises > 0
    # a raised error is a failure too (no new plan); a success=False plan is a failure
    assert m["solver_failures"] == planner.failures + planner.raises
    assert m["replans"] == planner.calls
    assert "scripted planner error" in m["first_planner_error"]


def test_replay_log_has_each_plan_and_state(ring_lap):
    _, res = ring_lap
    r = res.replay
    n = len(r["t_s"])
    for key in ("X", "Y", "psi", "vx", "vy", "yaw_rate", "roll", "steer_rad", "torque_front_nm", "torque_rear_nm"):
        assert len(r[key]) == n and np.all(np.isfinite(r[key]))
    assert np.allclose(np.diff(r["t_s"]), 0.05)
    assert len(r["plans"]) >= res.metrics["replans"] - res.metrics["planner_errors"]
    assert {"t0_s", "X", "Y", "vx"} <= set(r["plans"][0])


def test_a_plan_beyond_the_edge_is_counted_as_a_violation(ring):
    # a plan 7 m left of the centreline (edge at 6 m): the footprint leaves the track
    planner = CentrelinePlanner(ring, speed=12.0, offset=7.0)
    m = drive(ring, planner, distance_m=150.0, start_speed_mps=12.0).metrics
    assert m["track_violations"] >= 1
    assert m["max_track_violation_m"] > 0.5


def test_an_obstacle_on_the_path_of_a_blind_planner_is_a_collision(ring):
    planner = CentrelinePlanner(ring, speed=12.0)
    m = drive(ring, planner, distance_m=100.0, start_speed_mps=12.0, obstacles=(Obstacle(60.0, 0.0, 1.0),)).metrics
    assert m["collisions"] == 1


def test_cancel_stops_promptly(ring):
    calls = {"n": 0}

    def cancel():
        calls["n"] += 1
        return calls["n"] > 5

    res = drive(ring, CentrelinePlanner(ring), laps=1, cancel=cancel, start_speed_mps=15.0)
    assert res.metrics["cancelled"] and not res.metrics["completed"]
    assert res.metrics["sim_time_s"] == pytest.approx(0.5)
    assert res.metrics["replans"] == 5


def test_two_laps_each_take_one_lap_length_at_the_planned_speed(ring):
    # a rolling start 30 m before the line at the plan's own speed: every lap is 2 pi 80 m at 15 m/s
    m = drive(ring, CentrelinePlanner(ring, speed=15.0), laps=2, start_s_m=-30.0, start_speed_mps=15.0).metrics
    assert m["completed"] and m["laps"] == 2
    assert m["distance_m"] == pytest.approx(2 * ring.length_m, rel=1e-12)
    assert len(m["lap_times_s"]) == 2
    for lap in m["lap_times_s"]:
        assert lap == pytest.approx(ring.length_m / 15.0, rel=0.01)
    assert sum(m["lap_times_s"]) == pytest.approx(m["sim_time_s"], abs=1e-9)


def _ring_config(ring, planner, **overrides):
    args = dict(
        vehicle=None,
        laps=1,
        obstacles=(),
        approximation=None,
        replan_hz=10.0,
        max_time_s=None,
        distance_m=None,
        start_s_m=0.0,
        start_speed_mps=15.0,
        mu=1.0,
        gains=None,
        planner_options=None,
        wait_for_planner=False,
        replay_hz=20.0,
    )
    return configure(ring, planner, **(args | overrides))


def test_a_step_is_one_period_and_leaves_its_input_unchanged(ring):
    config = _ring_config(ring, CentrelinePlanner(ring, speed=15.0))
    s0 = init(config)
    plant0 = s0.plant.copy()
    s1 = step(config, s0)
    again = step(config, s0)
    # the input state is untouched, and the same state steps to the same plant state
    assert s0.k == 0 and s0.t_s == 0.0 and s0.logs == () and np.array_equal(s0.plant, plant0)
    assert np.array_equal(s1.plant, again.plant)
    # one 0.1 s period at 15 m/s on the plan: 1.5 m along the centreline, one replan, 2 replay samples at 20 Hz
    assert s1.k == 1 and s1.t_s == pytest.approx(0.1) and s1.end_reason is None
    assert s1.distance_m == pytest.approx(1.5, rel=0.01)
    assert len(s1.replans) == 1 and len(s1.logs) == 1 and len(s1.logs[0].t_s) == 2


def test_a_wet_road_reuses_the_compiled_period(ring):
    """The road's friction and the braking capability that follows from it are inputs of the
    period program, not constants: a drive on another road compiles nothing new, and its controller
    brakes within that road's capability (``braking_capability(vehicle, mu)``, lower when wet)."""
    dry = _ring_config(ring, CentrelinePlanner(ring, speed=15.0))
    step(dry, init(dry))
    compiled = compiled_period_programs()
    wet = _ring_config(ring, CentrelinePlanner(ring, speed=15.0), mu=0.6)
    assert wet.brake_cap_mps2 == pytest.approx(float(braking_capability(wet.vehicle, 0.6)), abs=1e-3)
    assert wet.brake_cap_mps2 < dry.brake_cap_mps2
    s1 = step(wet, init(wet))
    assert compiled_period_programs() == compiled
    # 15 m/s round an 80 m ring is 2.8 m/s^2, within 0.6 g: the wet car holds the plan as the dry one
    assert s1.distance_m == pytest.approx(1.5, rel=0.01)


def test_another_car_and_other_gains_reuse_the_compiled_period(ring):
    """The vehicle's parameters and the gains are inputs of the period program, not constants: a
    renamed, heavier car with a 20 N m motor, under other lateral gains, compiles nothing new, and
    its numbers reach the program: asked to hold 15 m/s at full throttle, it slows at least at drag
    plus rolling resistance less its drive over its mass (wheels' spin inertia included; the turn's
    tire drag comes on top), where the car it was made from holds its speed."""
    base = _ring_config(ring, CentrelinePlanner(ring, speed=15.0))
    s_base = step(base, init(base))
    compiled = compiled_period_programs()
    coaster = VEH.replace(name="coaster", mass_kg=2000.0, torque_front_max_nm=20.0)
    gains = TrackingGains(omega_n_radps=1.8)
    other = _ring_config(ring, CentrelinePlanner(ring, speed=15.0), vehicle=coaster, gains=gains)
    s_other = step(other, init(other))
    assert compiled_period_programs() == compiled
    v0, rw = 15.0, coaster.wheel_radius_m
    resist = 0.5 * coaster.air_density_kgpm3 * coaster.drag_area_m2 * v0**2 + coaster.tire.qsy1 * 2000.0 * GRAVITY_MPS2
    decel = (resist - 2.0 * 20.0 / rw) / (2000.0 + 4.0 * coaster.wheel_inertia_kgm2 / rw**2)
    assert v0 - s_other.plant[3] > decel * 0.1
    assert abs(v0 - s_base.plant[3]) < 0.5 * decel * 0.1


def test_a_disc_touching_the_footprint_is_a_contact():
    # car at the origin heading +X: the footprint's front edge is at x = l_f, its sides at
    # |y| = half track + tire half-width; a disc 1 cm clear of an edge is no contact, 1 cm into it is
    hw = VEH.half_track_m + VEH.tire_half_width_m
    pose = (np.zeros(1), np.zeros(1), np.zeros(1))
    for ox, oy in [(VEH.lf_m + 1.0, 0.0), (0.0, hw + 1.0), (-VEH.lr_m - 1.0, 0.3)]:
        assert collision_count(VEH, *pose, [(ox, oy, 0.99)]) == 0
        assert collision_count(VEH, *pose, [(ox, oy, 1.01)]) == 1
    # rotated by 90 degrees the front edge faces +Y
    assert collision_count(VEH, np.zeros(1), np.zeros(1), np.full(1, np.pi / 2), [(0.0, VEH.lf_m + 1.0, 1.01)]) == 1
    # one contact episode per maximal run of touching samples
    assert count_runs(np.array([0, 1, 1, 0, 1, 0, 0, 1], bool)) == 3


def test_bad_arguments_are_named(ring):
    from nearlimits.core import ParameterError

    for kwargs, field in [
        ({"laps": 0}, "laps"),
        ({"replan_hz": 3.0}, "replan_hz"),
        ({"planner": "foo"}, "planner"),
        ({"obstacles": (Obstacle(1.0, 0.0, -1.0),)}, "obstacles[0]"),
    ]:
        with pytest.raises(ParameterError) as info:
            drive(ring, **({"planner": CentrelinePlanner(ring)} | kwargs))
        assert info.value.field == field


# ---- the 2DI MPC on the default circuit ----------------------------------------------------


@pytest.fixture(scope="module")
def spielberg():
    return parse_tum_csv(data_path("tracks", "Spielberg.csv").read_text(), "Spielberg")


SEGMENT = dict(start_s_m=500.0, start_speed_mps=15.0, distance_m=400.0, wait_for_planner=True)


@pytest.fixture(scope="module")
def mpc_segment(spielberg):
    return drive(spielberg, "2di", **SEGMENT)


def test_2di_segment_stays_on_track(mpc_segment):
    m = mpc_segment.metrics
    assert m["completed"]
    assert m["track_violations"] == 0
    assert m["solver_failures"] <= 0.05 * m["replans"]
    assert m["max_lateral_error_m"] < 0.3
    # the MPC picks its own speed: it accelerates well past the 15 m/s start on this stretch
    assert m["max_speed_mps"] > 25.0


def test_obstacle_on_the_racing_line_is_avoided(spielberg, mpc_segment):
    """A 1 m disc where the obstacle-free run passed 200 m into the segment; the run with it stops
    100 m past the disc (300 m, not the segment's 400: the last 100 m cannot touch it)."""
    r = mpc_segment.replay
    s, n = spielberg.to_frenet(np.asarray(r["X"]), np.asarray(r["Y"]))
    i = int(np.argmin(np.abs(s - 700.0)))
    ob = Obstacle(float(s[i]), float(n[i]), 1.0)
    res = drive(spielberg, "2di", obstacles=(ob,), **(SEGMENT | {"distance_m": 300.0}))
    m = res.metrics
    assert m["completed"]
    assert m["collisions"] == 0
    assert m["track_violations"] == 0
    ox, oy = spielberg.from_frenet(ob.s_m, ob.n_m)
    gap = np.hypot(np.asarray(res.replay["X"]) - ox, np.asarray(res.replay["Y"]) - oy).min()
    assert gap > ob.radius_m + VEH.half_track_m


def test_a_built_planner_plans_on_the_plant_road(ring):
    """drive(mu=...) is one road: a planner built by name plans on the plant's friction (its
    approximation scaled to mu) unless planner_options names another."""
    import inspect

    defaults = {
        k: p.default
        for k, p in inspect.signature(drive).parameters.items()
        if p.default is not inspect.Parameter.empty and k not in ("planner", "progress", "cancel")
    }
    wet = configure(ring, "2di", **(defaults | {"vehicle": berline(), "mu": 0.6}))
    assert wet.planner.mu == 0.6
    assert wet.planner.approximation.beta_mps2 == pytest.approx(0.6 * 9.0)
    asked = configure(ring, "2di", **(defaults | {"vehicle": berline(), "mu": 0.6, "planner_options": {"mu": 0.5}}))
    assert asked.planner.mu == 0.5
