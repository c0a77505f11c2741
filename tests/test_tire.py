"""Pacejka combined-slip tire: peak forces, signs, symmetry, combined-slip reduction, load and mu."""

import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from nearlimits.core import ParameterError, TireParams, magic_formula_forces, peak_longitudinal_force_n
from nearlimits.storage import data_path

TIRE = TireParams()
KAPPA = jnp.linspace(-1.0, 1.0, 4001)
ALPHA = jnp.linspace(-0.5, 0.5, 2001)


def test_default_coefficients_are_the_reference_set():
    reference = json.loads(data_path("pacejka-2006-205-60R15.json").read_text())
    assert TireParams.from_dict(reference) == TIRE


@pytest.mark.parametrize("load_factor", [0.5, 1.0, 1.5])
@pytest.mark.parametrize("mu", [1.0, 0.3])
def test_peak_pure_longitudinal_force(load_factor, mu):
    fz = TIRE.fz_nominal_n * load_factor
    dfz = load_factor - 1.0
    expected = (TIRE.pDx1 + TIRE.pDx2 * dfz) * mu * fz
    fx, _ = magic_formula_forces(KAPPA, 0.0, fz, mu, TIRE)
    assert float(jnp.max(fx)) == pytest.approx(expected, rel=2e-3)
    assert float(-jnp.min(fx)) == pytest.approx(expected, rel=2e-3)
    assert peak_longitudinal_force_n(fz, mu, TIRE) == pytest.approx(expected)


def test_lateral_force_sign_is_iso():
    """Positive ISO slip angle (contact point sliding left) gives a rightward, negative F_y."""
    _, fy = magic_formula_forces(0.0, jnp.array([0.02, 0.1]), 4000.0, 1.0, TIRE)
    assert np.all(np.asarray(fy) < -500.0)
    _, fy = magic_formula_forces(0.0, jnp.array([-0.02, -0.1]), 4000.0, 1.0, TIRE)
    assert np.all(np.asarray(fy) > 500.0)


def test_lateral_force_is_nearly_odd_in_alpha():
    _, fy = magic_formula_forces(0.0, ALPHA, 4000.0, 1.0, TIRE)
    fy = np.asarray(fy)
    peak = np.max(np.abs(fy))
    asym = np.max(np.abs(fy + fy[::-1]))
    # Only the shifts break the oddness: at most twice the vertical shift S_Vy plus the
    # horizontal shift S_Hy times the cornering stiffness.
    fz0 = TIRE.fz_nominal_n
    k_y = abs(TIRE.pKy1) * fz0 * np.sin(TIRE.pKy4 * np.arctan(1.0 / TIRE.pKy2))
    bound = 2.0 * (abs(TIRE.pVy1) * fz0 + abs(TIRE.pHy1) * k_y)
    assert asym < bound
    assert asym > 1e-4 * peak  # the shifts are really there, the set is the book's
    odd_peak = np.max(0.5 * np.abs(fy - fy[::-1]))
    assert odd_peak == pytest.approx(abs(TIRE.pDy1) * 4000.0, rel=0.01)


def _odd_lateral(kappa, alpha):
    """The part of F_y odd in alpha: the cornering force, free of the kappa-induced shift S_Vykappa
    (which is even in alpha and, in this set, adds ~100 N under light braking)."""
    _, fy_pos = magic_formula_forces(kappa, alpha, 4000.0, 1.0, TIRE)
    _, fy_neg = magic_formula_forces(kappa, -alpha, 4000.0, 1.0, TIRE)
    return 0.5 * np.abs(np.asarray(fy_pos) - np.asarray(fy_neg))


def test_combined_slip_reduces_lateral_force_as_kappa_grows():
    kappas = jnp.array([0.0, 0.05, 0.1, 0.2, 0.4, 1.0])
    for alpha in (0.03, 0.08, 0.2):
        for sign in (1.0, -1.0):
            mag = _odd_lateral(sign * kappas, alpha)
            assert np.all(np.diff(mag) < 0.0), (alpha, sign, mag)
            assert mag[-1] < 0.5 * mag[0]


def test_combined_slip_reduces_longitudinal_force_as_alpha_grows():
    alphas = jnp.array([0.0, 0.05, 0.1, 0.2, 0.4])
    for kappa in (0.05, -0.1):
        fx, _ = magic_formula_forces(kappa, alphas, 4000.0, 1.0, TIRE)
        mag = np.abs(np.asarray(fx))
        assert np.all(np.diff(mag) < 0.0), mag


def test_friction_scales_peaks():
    fx1, fy1 = magic_formula_forces(KAPPA, 0.0, 4000.0, 1.0, TIRE)
    fx3, _ = magic_formula_forces(KAPPA, 0.0, 4000.0, 0.3, TIRE)
    _, fy3 = magic_formula_forces(0.0, ALPHA, 4000.0, 0.3, TIRE)
    _, fy1 = magic_formula_forces(0.0, ALPHA, 4000.0, 1.0, TIRE)
    assert float(jnp.max(fx3) / jnp.max(fx1)) == pytest.approx(0.3, rel=0.01)
    # Peak of the odd (cornering) part; the vertical shifts degress with mu (book 4.E8), not linearly.
    odd3 = 0.5 * np.abs(np.asarray(fy3) - np.asarray(fy3)[::-1])
    odd1 = 0.5 * np.abs(np.asarray(fy1) - np.asarray(fy1)[::-1])
    assert float(odd3.max() / odd1.max()) == pytest.approx(0.3, rel=0.02)


def test_lifted_wheel_has_no_force_and_is_finite():
    fx, fy = magic_formula_forces(jnp.array([0.1, -1.0]), jnp.array([0.2, -0.3]), jnp.array([0.0, -50.0]), 1.0, TIRE)
    assert np.all(np.asarray(fx) == 0.0) and np.all(np.abs(np.asarray(fy)) < 1e-9)


def test_works_under_vmap_and_jit_in_float32():
    f = jax.jit(jax.vmap(lambda k, a, z: magic_formula_forces(k, a, z, 1.0, TIRE)))
    k = jnp.linspace(-0.3, 0.3, 64, dtype=jnp.float32)
    a = jnp.linspace(-0.2, 0.2, 64, dtype=jnp.float32)
    z = jnp.full(64, 4500.0, jnp.float32)
    with jax.numpy_dtype_promotion("strict"):
        fx, fy = f(k, a, z)
    assert fx.dtype == jnp.float32 and fy.dtype == jnp.float32
    fx64, fy64 = magic_formula_forces(k.astype(jnp.float64), a.astype(jnp.float64), 4500.0, 1.0, TIRE)
    np.testing.assert_allclose(np.asarray(fx), np.asarray(fx64), rtol=2e-4, atol=0.5)
    np.testing.assert_allclose(np.asarray(fy), np.asarray(fy64), rtol=2e-4, atol=0.5)


def test_bad_coefficients_name_the_field():
    with pytest.raises(ParameterError, match="tire.pDx1"):
        TireParams(pDx1=-1.0)
    with pytest.raises(ParameterError, match="tire.nonsense"):
        TireParams.from_dict({"nonsense": 1.0})
    with pytest.raises(ParameterError, match="tire.pCy1"):
        TireParams(pCy1=float("nan"))


@pytest.mark.parametrize(
    "field, value",
    [("pKx1", 2.151e7), ("pKx3", 1000.0), ("pKx1", -1.0), ("pEx4", 2.0), ("qsy1", 0.5), ("lKx", 0.0)],
)
def test_out_of_range_coefficients_are_refused_fast_naming_the_field(field, value):
    # 2.151e7 (a slip stiffness 10^6 times any real tire's) asked the sampler for minutes of work;
    # pKx3 = 1000 overflowed exp() (a 500): both are refused at construction, naming the field.
    with pytest.raises(ParameterError) as info:
        TireParams(**{field: value})
    assert info.value.field == f"tire.{field}"


def test_every_coefficient_has_a_finite_range_that_holds_the_shipped_tires():
    import dataclasses

    from nearlimits.core.tire import COEFFICIENT_RANGES
    from nearlimits.core.vehicle import commonroad_tire

    names = [f.name for f in dataclasses.fields(TireParams)]
    for tire in (TIRE, commonroad_tire()):
        for name in names:
            lo, hi = COEFFICIENT_RANGES.get(name, (-100.0, 100.0))
            assert lo <= getattr(tire, name) <= hi, name
    for name in names:
        hi = COEFFICIENT_RANGES.get(name, (-100.0, 100.0))[1]
        with pytest.raises(ParameterError) as info:
            TireParams(**{name: 10.0 * abs(hi) + 1.0})
        assert info.value.field == f"tire.{name}"
