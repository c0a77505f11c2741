"""core._compiled_eval: the Magic Formula and the wheel forces on concrete arrays through one
compiled program each, the tire's or the vehicle's numbers as inputs."""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np
import pytest

from nearlimits.core import berline, magic_formula_forces, model
from nearlimits.core._compiled_eval import compiled_programs, pure_slip_forces, wheel_forces_of
from nearlimits.core.tire import TireParams, peak_lateral_force_n

TIRE = TireParams()


def test_tire_curves_are_the_magic_formula_and_one_program_serves_every_tire():
    """The same forces as the plain call (to 1e-12), and another tire of the same structure (20 %
    more peak friction, a stiffer one) compiles nothing new and peaks 20 % higher."""
    kappa = np.linspace(-0.2, 0.2, 61)
    alpha = np.linspace(-0.3, 0.3, 61)
    fz = np.linspace(2000.0, 6000.0, 61)
    fx, fy = pure_slip_forces(TIRE, kappa, alpha, fz, 0.8)
    plain_x, plain_y = magic_formula_forces(jnp.asarray(kappa), jnp.asarray(alpha), jnp.asarray(fz), 0.8, TIRE)
    np.testing.assert_allclose(fx, np.asarray(plain_x), rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(fy, np.asarray(plain_y), rtol=1e-12, atol=1e-9)
    compiled = compiled_programs()
    grippy = dataclasses.replace(TIRE, pDy1=TIRE.pDy1 * 1.2, pKy1=TIRE.pKy1 * 1.3)
    sweep = np.linspace(0.0, 0.3, 301)
    _, fy_grippy = pure_slip_forces(grippy, 0.0, sweep, 4000.0)
    assert compiled_programs() == compiled
    ratio = np.abs(fy_grippy).max() / np.abs(pure_slip_forces(TIRE, 0.0, sweep, 4000.0)[1]).max()
    assert ratio == pytest.approx(peak_lateral_force_n(4000.0, 1.0, grippy) / peak_lateral_force_n(4000.0, 1.0, TIRE),
                                  rel=0.02)


def test_wheel_forces_of_a_run_are_the_model_s_and_another_car_compiles_nothing():
    """A recorded run's per-wheel loads and forces equal model.wheel_forces (float64); the loads of
    a car at rest on its wheels sum to its weight; a 300 kg heavier car reuses the program."""
    car = berline()
    rng = np.random.default_rng(0)
    s0 = np.asarray(model.initial_state(car, 25.0, 0.5, jnp.float64))
    states = s0 + rng.normal(0.0, 0.05, (777, 14))
    controls = rng.uniform([-1000.0, -1000.0, -0.2], [500.0, 0.0, 0.2], (777, 3))
    got = wheel_forces_of(car, states, controls, 0.9)
    plain = model.wheel_forces(car, jnp.asarray(states), jnp.asarray(controls), 0.9)
    for k, v in plain.items():
        np.testing.assert_allclose(got[k], np.asarray(v), rtol=1e-9, atol=1e-9, err_msg=k)
    compiled = compiled_programs()
    heavy = car.replace(mass_kg=car.mass_kg + 300.0, name="heavy")
    rest = np.broadcast_to(np.asarray(model.initial_state(heavy, 10.0, 0.0, jnp.float64)), (700, 14))
    loads = wheel_forces_of(heavy, rest, np.zeros((700, 3)), 1.0)["fz"]
    assert compiled_programs() == compiled
    np.testing.assert_allclose(loads.sum(axis=1), heavy.mass_kg * 9.81, rtol=1e-3)


def test_bad_shapes_are_refused():
    with pytest.raises(ValueError, match="1-D"):
        pure_slip_forces(TIRE, np.zeros((2, 2)), 0.0, 1000.0)
    with pytest.raises(ValueError, match="states"):
        wheel_forces_of(berline(), np.zeros((3, 14)), np.zeros((2, 3)), 1.0)
