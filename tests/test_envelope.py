"""Algorithm 1 (core.envelope): the streaming quadratic fit, physical ranges of the sampled
envelope, reproducibility, argument validation. Cost: ~8k rollouts, ~30-60 s on 2 shared cores."""

import math

import jax.numpy as jnp
import numpy as np
import pytest

from nearlimits.core import GRAVITY_MPS2, ParameterError, StateError, berline, initial_state, rollout
from nearlimits.core.envelope import (
    draw_controls,
    fit_accelerations,
    quadratic_fit_weights,
    sample_envelope,
    sampling_substeps,
)

CAR = berline()


@pytest.fixture(scope="module")
def cloud20():
    """20 m/s, mu 1, v_y0 0: the paper's reference condition."""
    return sample_envelope(CAR, 20.0, 0.0, 1.0, n_samples=4096, seed=0)


def test_streaming_weights_recover_known_acceleration_exactly():
    n, dt = 100, 1e-3
    t = np.arange(n + 1) * dt
    w = quadratic_fit_weights(n, dt)
    for x0, v0, a in [(0.0, 20.0, -9.3), (3.0, -1.5, 4.2), (0.0, 0.0, 0.0), (-2.0, 7.0, 123.4)]:
        x = x0 + v0 * t + 0.5 * a * t**2
        assert 2.0 * w @ x == pytest.approx(a, rel=1e-9, abs=1e-9)
        assert fit_accelerations(t, x[:, None])[0] == pytest.approx(a, rel=1e-9, abs=1e-9)
    # The weights annihilate constants and lines: subtracting v_x0 t from X changes nothing.
    assert abs(w.sum()) < 1e-6 and abs(w @ t) < 1e-9


def test_streaming_fit_equals_fit_of_stored_trajectory(cloud20):
    state0 = initial_state(CAR, 20.0, 0.0, jnp.float32)
    sub = sampling_substeps(CAR, 20.0, 0.1, 1e-3)
    t = np.arange(101) * 1e-3
    for i in (0, 1, 2, 3):
        traj = np.asarray(rollout(CAR, state0, jnp.asarray(cloud20.controls[i], jnp.float32), 1.0, 100, 1e-3, sub))
        ref = fit_accelerations(t, traj[:, :3].astype(np.float64))
        np.testing.assert_allclose(cloud20.accel[i], ref, atol=2e-3)


def test_envelope_ranges_at_20mps(cloud20):
    a = cloud20.accel
    assert a.shape == (4096, 3) and cloud20.controls.shape == (4096, 3)
    # From zero side-slip, within 0.1 s only the front axle builds lateral force.
    assert 4.5 <= np.abs(a[:, 1]).max() <= 8.0
    assert -11.0 <= a[:, 0].min() <= -8.0
    assert 3.5 <= a[:, 0].max() <= 5.0


def test_controls_cover_the_box_uniformly(cloud20):
    u = cloud20.controls
    lo, hi = np.array(CAR.control_lower), np.array(CAR.control_upper)
    assert np.all(u >= lo - 1e-3) and np.all(u <= hi + 1e-3)
    frac = (u - lo) / (hi - lo)
    # Uniform on [0, 1]: mean 1/2 within 4 sigma (sigma = 1/sqrt(12 n)).
    assert np.all(np.abs(frac.mean(axis=0) - 0.5) < 4.0 / math.sqrt(12 * len(u)))


def test_lateral_acceleration_is_symmetric(cloud20):
    ay = cloud20.accel[:, 1]
    sigma = ay.std()
    assert abs(ay.mean()) < 4.0 * sigma / math.sqrt(ay.size)
    q05, q95 = np.quantile(ay, [0.05, 0.95])
    assert abs(q05 + q95) < 0.25
    assert abs(ay.max() + ay.min()) < 0.3


def test_low_friction_limits_lateral_acceleration():
    s = sample_envelope(CAR, 20.0, 0.0, 0.3, n_samples=4096, seed=0)  # cloud20's compiled shape
    ay_max = np.abs(s.accel[:, 1]).max()
    assert ay_max <= 0.3 * GRAVITY_MPS2 * 1.25
    assert ay_max >= 0.3 * GRAVITY_MPS2 * 0.4  # and friction is still used


def test_same_seed_same_samples(cloud20):
    a = sample_envelope(CAR, 20.0, n_samples=64, seed=0)
    b = sample_envelope(CAR, 20.0, n_samples=64, seed=0)
    c = sample_envelope(CAR, 20.0, n_samples=64, seed=1)
    np.testing.assert_array_equal(a.accel, b.accel)
    np.testing.assert_array_equal(a.controls, b.controls)
    assert not np.allclose(a.controls, c.controls)
    # The first k samples of a larger draw are the draw of k (batching never changes samples).
    np.testing.assert_array_equal(a.controls, cloud20.controls[:64])
    np.testing.assert_allclose(a.accel, cloud20.accel[:64], atol=1e-4)
    np.testing.assert_array_equal(draw_controls(CAR, 10, 5), draw_controls(CAR, 5000, 5)[:10])


def test_no_nan_at_one_metre_per_second():
    s = sample_envelope(CAR, 1.0, 0.0, 1.0, n_samples=64, seed=0)
    assert np.all(np.isfinite(s.accel))
    # Braking cannot exceed what friction allows even where the car stops within the horizon.
    assert s.accel[:, 0].min() > -15.0


def test_float64_agrees_with_float32():
    a = sample_envelope(CAR, 20.0, n_samples=64, seed=3, dtype="float32")
    b = sample_envelope(CAR, 20.0, n_samples=64, seed=3, dtype="float64")
    np.testing.assert_allclose(a.accel, b.accel, atol=5e-3)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"mu": 0.01}, "mu"), ({"mu": 1.6}, "mu"), ({"mu": float("nan")}, "mu"),
        ({"n_samples": 0}, "n_samples"), ({"n_samples": 10**7 + 1}, "n_samples"), ({"n_samples": 2.5}, "n_samples"),
        ({"horizon_s": 0.001}, "horizon_s"), ({"horizon_s": 2.0}, "horizon_s"), ({"dtype": "float16"}, "dtype"),
        ({"vx_mps": 0.1}, "vx"), ({"vx_mps": 10.0, "vy_mps": 11.0}, "vy"),
    ],
)
def test_bad_arguments_name_the_bound(kwargs, field):
    args = {"vx_mps": 20.0, **kwargs}
    with pytest.raises((ParameterError, StateError)) as exc:
        sample_envelope(CAR, n_samples=args.pop("n_samples", 16), **args)
    assert str(exc.value).startswith(field)


def test_substeps_are_bucketed_to_powers_of_two_at_or_above_the_stability_bound():
    from nearlimits.core.model import MAX_SUBSTEPS, substeps_for_speed

    seen = set()
    for vx in np.arange(0.5, 60.0, 0.5):
        n = sampling_substeps(CAR, float(vx), 0.1, 1e-3)
        v_slowest = max(0.3, vx * math.cos(CAR.steer_max_rad) - 1.5 * GRAVITY_MPS2 * 0.1)
        # Never fewer sub-steps than RK4's stability needs (more only cost time), a power of two.
        assert substeps_for_speed(CAR, v_slowest) <= n <= MAX_SUBSTEPS and n & (n - 1) == 0
        seen.add(n)
    assert seen == {1, 2, 4, 8, 16, 32}  # six programs from 0.5 to 60 m/s (three over the viewer's 5-40)
    assert {sampling_substeps(CAR, float(v), 0.1, 1e-3) for v in np.arange(5.0, 40.5, 0.5)} == {1, 2, 4}


def test_a_condition_needing_too_many_substeps_is_refused_fast(monkeypatch):
    import dataclasses

    from nearlimits.core import envelope

    # refused from the sub-step count, before a program is built or a sample drawn
    monkeypatch.setattr(envelope, "_row_sampler", lambda *a, **k: pytest.fail("a sampler was built"))
    stiff = CAR.replace(wheel_inertia_kgm2=0.05, tire=dataclasses.replace(CAR.tire, pKx1=100.0))
    with pytest.raises(ParameterError) as info:
        sample_envelope(stiff, 0.5, n_samples=16)
    assert info.value.field == "vx"


def test_the_name_and_the_parameters_are_not_part_of_the_compile_key():
    import dataclasses

    from nearlimits.core.envelope import compile_key

    renamed = CAR.replace(name="my car")
    heavier = CAR.replace(mass_kg=1820.5)
    # The parameters are inputs of the compiled program: only the structure is in its key.
    assert compile_key(renamed) == compile_key(CAR) == compile_key(heavier)
    assert compile_key(CAR.replace(mirror_right_tires=False)) != compile_key(CAR)
    assert compile_key(CAR.replace(tire=dataclasses.replace(CAR.tire, pEx4=0.1))) != compile_key(CAR)
    s = sample_envelope(renamed, 20.0, n_samples=64, seed=0)
    assert s.vehicle_name == "my car"
    np.testing.assert_array_equal(s.accel, sample_envelope(CAR, 20.0, n_samples=64, seed=0).accel)
    # A parameter does reach the physics: 0.5 % more mass, 0.5 % less full-drive acceleration.
    ref = sample_envelope(CAR, 20.0, n_samples=64, seed=0).accel
    heavy = sample_envelope(CAR.replace(mass_kg=1829.1), 20.0, n_samples=64, seed=0).accel
    i = np.argmax(ref[:, 0])
    assert heavy[i, 0] == pytest.approx(ref[i, 0] * 1820.0 / 1829.1, rel=2e-3) and heavy[i, 0] < ref[i, 0]


def test_slow_conditions_get_smaller_batches_so_cancellation_stays_prompt():
    """Progress and cancellation happen between batches: a batch at 32 sub-steps per 1 ms must hold
    about 1/32 of the rollouts of a one-sub-step batch (never fewer than 256), in powers of two."""
    from nearlimits.core.envelope import BATCH_SIZE, choose_batch

    n = 12 * BATCH_SIZE  # no padding at any batch size
    assert choose_batch(n, 1) == BATCH_SIZE
    for substeps in (2, 4, 8, 16, 32, 64):
        b = choose_batch(n, substeps)
        assert b == max(256, BATCH_SIZE // substeps) and b & (b - 1) == 0
    assert choose_batch(2000, 1) == choose_batch(2000, 4) == 2048  # the viewer's chunks keep one shape
    assert choose_batch(100, 64) == 256


def test_small_sample_counts_share_two_compiled_shapes():
    """Every count up to 2048 maps to one of two batches (256, 2048), so a new small count compiles
    nothing; padding is at most the work of one 2048 batch."""
    from nearlimits.core.envelope import choose_batch

    assert {choose_batch(n, 1) for n in range(1, 2049)} == {256, 2048}
    assert choose_batch(256, 1) == 256 and choose_batch(257, 1) == 2048
    assert {choose_batch(n, 8) for n in (1, 300, 2048)} == {256, 1024}  # the slow-condition cap still holds
