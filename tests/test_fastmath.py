"""core._fastmath: the polynomial atan/sin/cos/exp meet their stated error bounds, keep the dtype,
and core._parallel's device setup and batched_map do what they say. (~10 s)"""

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import nearlimits.core  # noqa: F401  (enables float64 before the tests build arrays)
from nearlimits.core import _fastmath as fm
from nearlimits.core import _parallel

RNG = np.random.default_rng(12345)
WIDE = np.concatenate([
    np.linspace(-60.0, 60.0, 400_001),
    RNG.standard_cauchy(200_000) * 20.0,
    [0.0, -0.0, 1e-30, 0.41421356, 0.66, 2.41421356, 1e20, -1e20],
])
# Stated bounds (module docstring), absolute, against numpy float64.
BOUNDS = {
    ("atan", "float32"): 2.4e-7, ("atan", "float64"): 4.5e-16,
    ("sin4", "float32"): 2.0e-7, ("sin4", "float64"): 4.5e-16,
    ("sinwide", "float32"): 6e-7, ("sinwide", "float64"): 4.5e-16,
}


def _eval(f, x, dtype):
    xs = jnp.asarray(x.astype(dtype))
    with jax.numpy_dtype_promotion("strict"):
        y = jax.jit(f)(xs)
    assert y.dtype == dtype, f"{f.__name__} changed the dtype {dtype} -> {y.dtype}"
    # The reference is numpy float64 of the argument actually passed (after rounding to dtype).
    return np.asarray(y, np.float64), x.astype(dtype).astype(np.float64)


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_atan_error_bound(dtype):
    y, x = _eval(fm.atan, WIDE, dtype)
    assert np.max(np.abs(y - np.arctan(x))) <= BOUNDS[("atan", dtype)]
    assert np.all(np.abs(y) <= math.pi / 2 + 1e-6)
    # Odd function, exactly.
    y_neg, _ = _eval(fm.atan, -WIDE, dtype)
    assert np.array_equal(y_neg, -y)


@pytest.mark.parametrize("dtype", ["float32", "float64"])
@pytest.mark.parametrize("span, key", [(4.0, "sin4"), (1e4, "sinwide")])
def test_sin_cos_error_bound(dtype, span, key):
    x = np.linspace(-span, span, 600_001)
    for f, ref in ((fm.sin, np.sin), (fm.cos, np.cos)):
        y, xr = _eval(f, x, dtype)
        assert np.max(np.abs(y - ref(xr))) <= BOUNDS[(key, dtype)], f.__name__


@pytest.mark.parametrize("dtype, rel", [("float32", 2.4e-7), ("float64", 4.5e-16)])
def test_exp_relative_error(dtype, rel):
    x = np.linspace(-80.0, 80.0, 400_001)
    y, xr = _eval(fm.exp, x, dtype)
    assert np.max(np.abs(y / np.exp(xr) - 1.0)) <= rel


@pytest.mark.parametrize("dtype", ["float32", "float64"])
def test_special_values_stay_finite(dtype):
    x = jnp.asarray([np.inf, -np.inf, 0.0], dtype)
    a = np.asarray(fm.atan(x))
    assert a[0] == pytest.approx(math.pi / 2) and a[1] == pytest.approx(-math.pi / 2) and a[2] == 0.0
    assert np.all(np.isfinite(np.asarray(fm.exp(jnp.asarray([200.0, -200.0], dtype)))))
    assert np.asarray(fm.cos_atan(jnp.asarray([0.0, 1.0, 1e30], dtype))) == pytest.approx([1.0, 2**-0.5, 0.0], abs=1e-7)


def test_exact_math_switches_the_namespace_and_restores_it():
    assert fm.ops().fast == fm.fast_math_enabled()
    before = fm.fast_math_enabled()
    with fm.exact_math():
        assert not fm.fast_math_enabled()
        assert fm.ops().atan is jnp.arctan
    assert fm.fast_math_enabled() == before


# ---------------------------------------------------------------- core._parallel
def test_configure_host_devices_rules():
    env = {}
    count = _parallel.configure_host_devices(env)
    assert count >= 1 and env["XLA_FLAGS"] == f"--xla_force_host_platform_device_count={count}"
    env = {"XLA_FLAGS": "--xla_dump_to=/tmp/x"}
    assert _parallel.configure_host_devices(env) is None and env["XLA_FLAGS"] == "--xla_dump_to=/tmp/x"
    env = {"XLA_FLAGS": "--xla_dump_to=/tmp/x", "NEARLIMITS_HOST_DEVICES": "3"}
    assert _parallel.configure_host_devices(env) == 3
    assert env["XLA_FLAGS"] == "--xla_dump_to=/tmp/x --xla_force_host_platform_device_count=3"
    env = {"XLA_FLAGS": "--xla_force_host_platform_device_count=5", "NEARLIMITS_HOST_DEVICES": "3"}
    assert _parallel.configure_host_devices(env) is None
    with pytest.raises(ValueError, match="NEARLIMITS_HOST_DEVICES"):
        _parallel.configure_host_devices({"NEARLIMITS_HOST_DEVICES": "zero"})


def _row_fn(inputs):
    a, b = inputs["a"], inputs["b"]
    return {"sum": a + b[:, None], "norm": jnp.sqrt(jnp.sum(a * a, axis=1))}


def test_batched_map_matches_the_direct_call_in_order():
    n = 1003  # not a multiple of the chunk or of the device count: exercises the padding
    a = RNG.normal(size=(n, 3)).astype(np.float32)
    b = RNG.normal(size=n).astype(np.float32)
    progress = []
    out = _parallel.batched_map(_row_fn, {"a": a, "b": b}, batch_size=256, progress=progress.append)
    direct = jax.jit(_row_fn)({"a": a, "b": b})
    assert out["sum"].shape == (n, 3) and out["sum"].dtype == np.float32
    np.testing.assert_array_equal(out["sum"], np.asarray(direct["sum"]))
    np.testing.assert_allclose(out["norm"], np.asarray(direct["norm"]), rtol=1e-6)
    assert progress[-1] == 1.0 and progress == sorted(progress)


def test_batched_map_rejects_ragged_inputs():
    with pytest.raises(ValueError, match="leading"):
        _parallel.batched_map(_row_fn, {"a": np.zeros((4, 3)), "b": np.zeros(5)})
