"""The 9-DoF model: static loads, braking/driving/cornering limits, symmetry, roll, stability.

Each expected value comes from a hand calculation on the vehicle's parameters, not from a run.
"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from nearlimits.core import (
    GRAVITY_MPS2,
    STATE_NAMES,
    V_STOP_MPS,
    StateError,
    berline,
    derivatives,
    initial_state,
    magic_formula_forces,
    rollout,
    wheel_forces,
)

CAR = berline()
M, L, H, R = CAR.mass_kg, CAR.wheelbase_m, CAR.cog_height_m, CAR.wheel_radius_m
IVX, IVY, IYAW, IROLL = (STATE_NAMES.index(n) for n in ("vx", "vy", "yaw_rate", "roll"))
DT = 1e-3


CHAINED_STEPS = 1000
"""Runs longer than this many steps (whole multiples of it) are chained rollouts of this length:
the state is all a step depends on, so chaining changes nothing but how many programs compile."""


def run(vx, control, mu=1.0, seconds=1.0, vy=0.0, dtype=jnp.float64, car=CAR, dt=DT):
    s0 = initial_state(car, vx, vy, dtype)
    u = jnp.asarray(control, dtype)
    n = int(round(seconds / dt))
    if n <= CHAINED_STEPS or n % CHAINED_STEPS:
        return np.asarray(rollout(car, s0, u, mu, n, dt))
    parts = [np.asarray(rollout(car, s0, u, mu, CHAINED_STEPS, dt))]
    for _ in range(n // CHAINED_STEPS - 1):
        parts.append(np.asarray(rollout(car, jnp.asarray(parts[-1][-1], dtype), u, mu, CHAINED_STEPS, dt))[1:])
    return np.concatenate(parts)


def mean_accel(traj, t0, t1, dt=DT):
    i0, i1 = int(round(t0 / dt)), int(round(t1 / dt))
    return (traj[i1, IVX] - traj[i0, IVX]) / (t1 - t0)


def drag_n(v):
    return 0.5 * CAR.air_density_kgpm3 * CAR.drag_area_m2 * v * v


def test_static_wheel_loads():
    fz = np.asarray(wheel_forces(CAR, initial_state(CAR, 10.0, dtype=jnp.float64), jnp.zeros(3), 1.0)["fz"])
    front = M * GRAVITY_MPS2 * CAR.lr_m / (2 * L)
    rear = M * GRAVITY_MPS2 * CAR.lf_m / (2 * L)
    np.testing.assert_allclose(fz, [front, front, rear, rear], rtol=1e-12)
    assert front == pytest.approx(5374.5, abs=1.0) and rear == pytest.approx(3552.6, abs=1.0)
    assert fz.sum() == pytest.approx(M * GRAVITY_MPS2)


def test_initial_state_rolls_without_slip_and_rejects_standstill():
    s = np.asarray(initial_state(CAR, 20.0, 1.5, jnp.float64))
    np.testing.assert_allclose(s[10:], 20.0 / R)
    kappa = np.asarray(wheel_forces(CAR, jnp.asarray(s), jnp.zeros(3), 1.0)["kappa"])
    np.testing.assert_allclose(kappa, 0.0, atol=1e-12)
    for bad in (0.0, 0.2, -5.0, float("nan")):
        with pytest.raises(StateError, match="vx"):
            initial_state(CAR, bad)
    with pytest.raises(StateError, match="vy"):
        initial_state(CAR, 5.0, 6.0)


def _hand_braking_decel(mu, v_mid):
    """Quasi-static straight braking at T_f = T_r = T_min: fronts brake-torque limited, rears locked.

    The front brake force is 2 (|T_min| - I_r a / r_w + rolling) / r_w; each locked rear tire slides
    at its Magic Formula force at kappa = -1 under the rear load reduced by pitch load transfer.
    """
    a = 7.0
    for _ in range(50):
        fz_f = M * GRAVITY_MPS2 * CAR.lr_m / (2 * L) + M * a * H / (2 * L)
        fz_r = M * GRAVITY_MPS2 * CAR.lf_m / (2 * L) - M * a * H / (2 * L)
        front = 2 * (-CAR.torque_front_min_nm - CAR.wheel_inertia_kgm2 * a / R + CAR.tire.qsy1 * fz_f * R) / R
        fx_r, _ = magic_formula_forces(-1.0, 0.0, fz_r, mu, CAR.tire)
        capacity_f = 2 * float(magic_formula_forces(-0.12, 0.0, fz_f, mu, CAR.tire)[0])
        front = min(front, -capacity_f)
        a = (front - 2 * float(fx_r) + drag_n(v_mid)) / M
    return a


def test_straight_braking_matches_hand_calculation():
    # 1.5 s as a 1 s rollout continued from its last state: the same steps as one 1.5 s rollout, in
    # the 1000-step program the other 1 s runs here compile anyway (a 1500-step one is a compile more)
    u = (CAR.torque_front_min_nm, CAR.torque_rear_min_nm, 0.0)
    first = run(20.0, u, seconds=1.0)
    more = np.asarray(rollout(CAR, jnp.asarray(first[-1]), jnp.asarray(u, jnp.float64), 1.0, 1000, DT))
    traj = np.concatenate([first, more[1:501]])
    assert traj.shape[0] == 1501
    measured = -mean_accel(traj, 0.5, 1.5)
    v_mid = traj[1000, IVX]
    expected = _hand_braking_decel(1.0, v_mid)
    assert 6.5 < expected < 7.6  # brake-torque limited, well below mu g
    assert measured == pytest.approx(expected, rel=0.10)
    # The rear wheels lock (but never spin backwards); the fronts keep rolling.
    omega = traj[:, 10:]
    assert omega[-1, 2] * R < 0.1 * traj[-1, IVX] and omega[-1, 0] * R > 0.8 * traj[-1, IVX]
    assert omega.min() > -0.5


@pytest.mark.parametrize("tf,tr", [(-1500, -1500), (-1500, 0), (-600, -1500), (-300, -300), (-900, -600)])
def test_braking_on_ice_stays_below_friction_limit(tf, tr):
    traj = run(20.0, (tf, tr, 0.0), mu=0.3, seconds=1.0)
    decel = -(traj[100:, IVX] - traj[:-100, IVX]) / 0.1  # every 0.1 s window
    assert decel.max() <= 3.5


def test_full_front_torque_acceleration():
    traj = run(20.0, (CAR.torque_front_max_nm, 0.0, 0.0), seconds=1.0)
    measured = mean_accel(traj, 0.3, 1.0)
    v_mid = traj[650, IVX]
    expected = 2 * CAR.torque_front_max_nm / (R * M) - drag_n(v_mid) / M
    assert measured == pytest.approx(expected, rel=0.05)
    assert measured < expected  # rolling resistance and wheel inertia only take away


@pytest.mark.parametrize("vx", [10.0, 40.0, 70.0])
def test_straight_line_drive_is_the_full_drive_at_every_speed(vx):
    """``straight_line_drive`` (a_0 - k v^2, the planners' and speed profiles' cap on a_x) is what
    the 9-DoF car does at full drive torque on a straight, to 1.5 %, at low and at top speeds; at
    70 m/s it is well below the paper's a_X^max polynomial, fitted on 5-40 m/s."""
    from nearlimits.core import paper_approximation
    from nearlimits.core.tracking_calibration import straight_line_drive

    traj = run(vx, (CAR.torque_front_max_nm, CAR.torque_rear_max_nm, 0.0), seconds=1.0)
    measured = mean_accel(traj, 0.3, 1.0)
    a0, k = straight_line_drive(CAR)
    v_mid = traj[650, IVX]
    assert measured == pytest.approx(a0 - k * v_mid**2, rel=0.015)
    if vx == 70.0:
        assert paper_approximation().ax_max(v_mid) - measured > 0.6


def test_small_steer_yaw_rate_is_near_kinematic_and_understeers():
    delta = math.radians(2.0)
    traj = run(10.0, (60.0, 0.0, delta), seconds=3.0)
    v = traj[-1, IVX]
    ratio = traj[-1, IYAW] / (v * delta / L)
    # Front-heavy car (l_f < l_r, same tires): understeer, so the ratio is a little below 1.
    assert 0.85 < ratio < 1.0
    assert abs(traj[-1, IYAW] - traj[-200, IYAW]) < 1e-3  # steady state reached


def test_opposite_steer_mirrors_the_motion():
    left = run(15.0, (400.0, 0.0, math.radians(8.0)), seconds=1.0)
    right = run(15.0, (400.0, 0.0, math.radians(-8.0)), seconds=1.0)
    mirror = np.array([1, -1, -1, 1, -1, -1, -1, -1, 1, 1, 1, 1, 1, 1], dtype=float)
    swap = [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 11, 10, 13, 12]  # left and right wheels trade places
    np.testing.assert_allclose(right, (left * mirror)[:, swap], atol=1e-9, rtol=1e-9)
    assert abs(left[-1, 1]) > 1.0  # the test means something: the car really turned


def test_body_rolls_outward_and_loads_the_outer_wheels():
    traj = run(15.0, (200.0, 0.0, math.radians(5.0)), seconds=2.0)
    assert traj[-1, IYAW] > 0.2  # a left turn
    assert traj[-1, IROLL] > 0.005  # positive roll = right (outer) side down
    fz = np.asarray(wheel_forces(CAR, jnp.asarray(traj[-1]), jnp.asarray([200.0, 0.0, math.radians(5.0)]), 1.0)["fz"])
    assert fz[1] > fz[0] and fz[3] > fz[2]
    # Steady roll balances the lateral load transfer of a rigid body: dFz = M a_y h / (2 l_w) per side.
    ay = traj[-1, IVX] * traj[-1, IYAW]
    transfer = (fz[1] + fz[3] - fz[0] - fz[2]) / 2
    assert transfer == pytest.approx(M * ay * H / (2 * CAR.half_track_m), rel=0.1)


def test_symmetric_car_has_no_lateral_drift_and_book_tires_do():
    zero = jnp.zeros(3)
    s = initial_state(CAR, 20.0, dtype=jnp.float64)
    assert abs(float(derivatives(CAR, s, zero, 1.0)[IVY])) < 1e-9
    unmirrored = CAR.replace(mirror_right_tires=False)
    ay = float(derivatives(unmirrored, s, zero, 1.0)[IVY])
    assert 0.03 < ay < 0.12  # every tire's pHy1/pVy1 shift pushes the same way


@pytest.mark.parametrize("vx", [5.0, 10.0, 20.0, 40.0])
def test_rk4_1ms_agrees_with_0p1ms(vx):
    controls = [
        (-1500.0, -1500.0, math.radians(20.0)),
        (1250.0, 0.0, math.radians(-15.0)),
        (0.0, -800.0, math.radians(30.0)),
    ]
    for u in controls:
        coarse = run(vx, u, seconds=0.1, dt=1e-3)[-1]
        fine = run(vx, u, seconds=0.1, dt=1e-4)[-1]
        # 2e-4 m/s over 0.1 s is 2e-3 m/s^2 in the sampled accelerations.
        np.testing.assert_allclose(coarse[[IVX, IVY]], fine[[IVX, IVY]], atol=2e-4)
        assert abs(coarse[IYAW] - fine[IYAW]) < 2e-4


@pytest.mark.parametrize("vx", [0.5, 1.0, 2.0, 3.0])
@pytest.mark.parametrize("u", [(0.0, 0.0, 0.0), (1250.0, 0.0, 0.3), (-1500.0, -1500.0, -0.3), (-200.0, 0.0, 0.5)])
def test_low_speed_is_finite_and_sane(vx, u):
    traj = run(vx, u, seconds=1.0)
    assert np.all(np.isfinite(traj))
    assert traj[:, 10:].min() > -0.5  # brakes never spin a wheel backwards
    accel = np.diff(traj[:, IVX]) / DT
    assert accel.max() < 1.2 * GRAVITY_MPS2 and accel.min() > -1.3 * GRAVITY_MPS2
    if u[0] < 0:  # braking to a stop: the state freezes just below V_STOP_MPS instead of reversing
        assert traj[-1, IVX] > 0.0 and traj[-1, IVX] <= max(vx, V_STOP_MPS)


def test_float32_stays_float32_and_matches_float64():
    u = (-800.0, -500.0, math.radians(10.0))
    with jax.numpy_dtype_promotion("strict"):
        t32 = rollout(
            CAR, initial_state(CAR, 20.0, dtype=jnp.float32), jnp.asarray(u, jnp.float32), jnp.float32(1.0), 100
        )
    assert t32.dtype == jnp.float32
    t64 = run(20.0, u, seconds=0.1)
    np.testing.assert_allclose(np.asarray(t32)[-1, [IVX, IVY]], t64[-1, [IVX, IVY]], atol=2e-4)


_rollout_20 = jax.jit(lambda s, u, mu: rollout(CAR, s, u, mu, 20))


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    vx=st.floats(0.5, 45.0),
    vy_frac=st.floats(-0.3, 0.3),
    yaw=st.floats(-1.0, 1.0),
    roll=st.floats(-0.08, 0.08),
    pitch=st.floats(-0.05, 0.05),
    rates=st.floats(-0.5, 0.5),
    slip=st.lists(st.floats(0.0, 1.5), min_size=4, max_size=4),
    tf=st.floats(-1500.0, 1250.0),
    tr=st.floats(-1500.0, 0.0),
    delta=st.floats(-math.radians(30.0), math.radians(30.0)),
    mu=st.floats(0.05, 1.5),
)
def test_no_nan_or_inf_anywhere_in_bounds(vx, vy_frac, yaw, roll, pitch, rates, slip, tf, tr, delta, mu):
    s = np.zeros(14)
    s[3], s[4], s[5], s[6], s[7], s[8], s[9] = vx, vy_frac * vx, yaw, roll, rates, pitch, -rates
    s[10:] = np.asarray(slip) * vx / R
    traj = np.asarray(_rollout_20(jnp.asarray(s), jnp.asarray([tf, tr, delta]), jnp.asarray(mu)))
    assert np.all(np.isfinite(traj))


def test_substeps_are_capped_and_a_stiffer_condition_is_refused_naming_the_speed():
    import dataclasses

    from nearlimits.core import ParameterError
    from nearlimits.core.model import MAX_SUBSTEPS, substeps_for_speed

    # The berline's wheel-spin mode needs 29 sub-steps of 1 ms at the slowest speed the model runs.
    assert substeps_for_speed(CAR, V_STOP_MPS) <= MAX_SUBSTEPS
    # A legal but extreme pairing (the stiffest tire allowed on the lightest wheel) is ~90x stiffer:
    # refused at walking pace, naming the speed, while at 40 m/s it integrates as usual.
    stiff = CAR.replace(wheel_inertia_kgm2=0.05, tire=dataclasses.replace(CAR.tire, pKx1=100.0))
    with pytest.raises(ParameterError) as info:
        substeps_for_speed(stiff, 1.0)
    assert info.value.field == "vx" and str(MAX_SUBSTEPS) in str(info.value)
    assert substeps_for_speed(stiff, 40.0) <= MAX_SUBSTEPS
