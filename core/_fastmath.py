"""Vectorisable atan, sin, cos and exp for the model's hot path, and the switch that selects them.

Why: XLA's CPU backend lowers ``atan``, ``sin`` and ``cos`` to scalar library calls, which do not
vectorise; the Magic Formula evaluates about 28 of them per wheel per RK4 stage, so they dominated
the rollout time. These versions are branch-free polynomial/rational evaluations with
``jnp.where`` selects: XLA fuses and vectorises them on CPU, and they are ordinary jnp code on a
GPU. Each keeps its input dtype (float32 in, float32 out) and has separate float32 and float64
coefficient sets.

Stated accuracy (absolute error against numpy's float64 functions, measured in
``tests/test_fastmath.py`` on dense grids; the float32 figures include float32 rounding of the
input-to-output path, i.e. they are comparable to numpy's own float32 functions):

=========  =======================  ==================  ==================
function   argument range           float32 max error   float64 max error
=========  =======================  ==================  ==================
atan       all reals                2.4e-7 rad          4.5e-16 rad
sin, cos   abs(x) <= 4 rad          2.0e-7              4.5e-16
sin, cos   abs(x) <= 1e4 rad        6e-7                4.5e-16
exp        [-80, 80] (clamped)      relative 2.4e-7     relative 4.5e-16
=========  =======================  ==================  ==================

(numpy's own float32 functions are within about 7e-8 of float64 on the same inputs; measured
maxima here are 1.4e-7 for atan and 1.8e-7 for sin/cos in float32, 2-3e-16 in float64.)

Algorithms: atan and exp are Cephes' (S. L. Moshier) argument reductions and coefficient sets;
sin and cos reduce by multiples of pi with a three-part (Cody-Waite) pi and evaluate one odd
polynomial on [-pi/2, pi/2] (float32: degree 9, minimax-fitted, 3.3e-9 truncation error; float64:
Taylor to degree 21, truncation error 1.3e-18). sin and cos lose absolute accuracy in proportion
to abs(x) beyond the table's range, like any float implementation.

The switch: :func:`fast_math_enabled` is read when a function is traced, so :func:`set_fast_math`
clears JAX's compilation caches; :func:`exact_math` is a context manager for comparisons (tests).
The default is on; the environment variable ``NEARLIMITS_FAST_MATH=0`` turns it off at import.
"""

from __future__ import annotations

import contextlib
import math
import os

import jax
import jax.numpy as jnp
from jax import lax

_enabled = os.environ.get("NEARLIMITS_FAST_MATH", "1").strip().lower() not in ("0", "false", "no", "off")


def fast_math_enabled() -> bool:
    """Whether the model's hot path uses this module's functions (True) or jnp's exact ones."""
    return _enabled


def set_fast_math(enabled: bool) -> None:
    """Select fast (True) or exact (False) math for everything traced from now on.

    Clears JAX's caches, since already-compiled functions hold the previous choice.
    """
    global _enabled
    enabled = bool(enabled)
    if enabled != _enabled:
        _enabled = enabled
        jax.clear_caches()


@contextlib.contextmanager
def exact_math(exact: bool = True):
    """Context manager: trace with jnp's exact atan/sin/cos/exp inside (``exact=False``: fast)."""
    previous = _enabled
    set_fast_math(not exact)
    try:
        yield
    finally:
        set_fast_math(previous)


def _is64(x) -> bool:
    return x.dtype == jnp.float64


def _poly(z, coeffs):
    """Horner evaluation, highest-order coefficient first; coefficients are weak-typed floats."""
    acc = jnp.full_like(z, coeffs[0])
    for c in coeffs[1:]:
        acc = acc * z + c
    return acc


def _as_float(x):
    x = jnp.asarray(x)
    if not jnp.issubdtype(x.dtype, jnp.floating):
        x = x.astype(jnp.result_type(float))
    return x


# ---------------------------------------------------------------- atan
_T3P8 = 2.41421356237309504880  # tan(3 pi / 8)
_ATAN32 = (8.05374449538e-2, -1.38776856032e-1, 1.99777106478e-1, -3.33329491539e-1)
_ATAN64_P = (
    -8.750608600031904122785e-1,
    -1.615753718733365076637e1,
    -7.500855792314704667340e1,
    -1.228866684490136173410e2,
    -6.485021904942025371773e1,
)
_ATAN64_Q = (
    1.0,
    2.485846490142306297962e1,
    1.650270098316988542046e2,
    4.328810604912902668951e2,
    4.853903996359136964868e2,
    1.945506571482613964425e2,
)
_MOREBITS = 6.123233995736765886130e-17  # pi/2 - float64(pi/2), Cephes


def atan(x):
    """Arctangent, rad, in [-pi/2, pi/2]; max error float32 2.4e-7, float64 4.5e-16 (all reals)."""
    x = _as_float(x)
    a = jnp.abs(x)
    big = a > _T3P8
    # Cephes: float32 splits at tan(pi/8), float64 at 0.66 (with the MOREBITS correction).
    mid = jnp.logical_and(a > (0.66 if _is64(x) else 0.4142135623730950488), jnp.logical_not(big))
    one = jnp.ones_like(a)
    num = jnp.where(big, -one, jnp.where(mid, a - 1.0, a))
    den = jnp.where(big, a, jnp.where(mid, a + 1.0, one))
    r = num / den
    base = jnp.where(big, math.pi / 2, jnp.where(mid, math.pi / 4, 0.0)).astype(a.dtype)
    z = r * r
    if _is64(x):
        corr = jnp.where(big, _MOREBITS, jnp.where(mid, 0.5 * _MOREBITS, 0.0))
        y = base + (r + (r * z * _poly(z, _ATAN64_P) / _poly(z, _ATAN64_Q) + corr))
    else:
        y = base + (r + r * z * _poly(z, _ATAN32))
    # The reduction works on |x|; restore the sign (atan is odd).
    return jnp.where(x < 0, -y, y)


# ---------------------------------------------------------------- sin, cos
# sin(r) = r * P(r^2) on [-pi/2, pi/2], highest order first.
_SIN32 = (2.5904884029590582e-06, -0.0001980089770873933, 0.008332899822352973, -0.16666647634571286, 0.999999976589755)
_SIN64 = tuple((-1.0) ** k / math.factorial(2 * k + 1) for k in range(10, -1, -1))
# pi split so that k * _PI1 and k * _PI2 are exact for the k that occur (Cephes DP1..DP3 times 4).
_PI32 = (3.140625, 9.67502593994140625e-4, 1.509957990978376432e-7)
_PI64 = (3.14159250259399414062, 1.50995788317231926967e-7, 1.07806057163162380858e-14)


def _sin_reduced(x, shift: float):
    """sin(x - shift * pi) evaluated as (-1)^k sin(r), r = x - (k + shift) pi in [-pi/2, pi/2]."""
    k = jnp.round(x * (1.0 / math.pi) - shift)
    n = k + shift
    p1, p2, p3 = _PI64 if _is64(x) else _PI32
    r = ((x - n * p1) - n * p2) - n * p3
    s = r * _poly(r * r, _SIN64 if _is64(x) else _SIN32)
    odd = (0.5 * k - jnp.floor(0.5 * k)) > 0.25
    return jnp.where(odd, -s, s)


def sin(x):
    """Sine of x (rad); max error float32 2e-7 for |x| <= 4, 6e-7 up to 1e4; float64 4.5e-16."""
    return _sin_reduced(_as_float(x), 0.0)


def cos(x):
    """Cosine of x (rad), as -sin(x - pi/2) reduced exactly; accuracy as :func:`sin`."""
    return -_sin_reduced(_as_float(x), 0.5)


# ---------------------------------------------------------------- exp
_LOG2E = 1.4426950408889634073599
_EXP32 = (1.9875691500e-4, 1.3981999507e-3, 8.3334519073e-3, 4.1665795894e-2, 1.6666665459e-1, 5.0000001201e-1)
_EXP32_LN2 = (0.693359375, -2.12194440e-4)
_EXP64_P = (1.26177193074810590878e-4, 3.02994407707441961300e-2, 9.99999999999999999910e-1)
_EXP64_Q = (3.00198505138664455042e-6, 2.52448340349684104192e-3, 2.27265548208155028766e-1, 2.00000000000000000009e0)
_EXP64_LN2 = (6.93145751953125e-1, 1.42860682030941723212e-6)


def exp(x):
    """Exponential; relative error float32 2.4e-7, float64 4.5e-16 on [-80, 80] (clamped there)."""
    x = _as_float(jnp.clip(_as_float(x), -80.0, 80.0))
    n = jnp.round(x * _LOG2E)
    c1, c2 = _EXP64_LN2 if _is64(x) else _EXP32_LN2
    r = (x - n * c1) - n * c2
    if _is64(x):
        rr = r * r
        px = r * _poly(rr, _EXP64_P)
        e = 1.0 + 2.0 * (px / (_poly(rr, _EXP64_Q) - px))
        bits = lax.shift_left((n.astype(jnp.int64) + 1023), jnp.int64(52))
        scale = lax.bitcast_convert_type(bits, jnp.float64)
    else:
        e = _poly(r, _EXP32) * (r * r) + r + 1.0
        bits = lax.shift_left((n.astype(jnp.int32) + 127), jnp.int32(23))
        scale = lax.bitcast_convert_type(bits, jnp.float32)
    return e * scale


# ---------------------------------------------------------------- exact identities
def cos_atan(x):
    """cos(atan(x)) = 1 / sqrt(1 + x^2), exactly (no trigonometric call)."""
    x = _as_float(x)
    return lax.rsqrt(1.0 + x * x)


class _Ops:
    """A namespace of the functions the hot path calls; ``fast`` tells which set it is."""

    def __init__(self, fast: bool, **functions):
        self.fast = fast
        self.__dict__.update(functions)


_FAST_OPS = _Ops(True, atan=atan, sin=sin, cos=cos, exp=exp, cos_atan=cos_atan)
_EXACT_OPS = _Ops(
    False, atan=jnp.arctan, sin=jnp.sin, cos=jnp.cos, exp=jnp.exp, cos_atan=lambda x: jnp.cos(jnp.arctan(x))
)


def ops() -> _Ops:
    """The functions to trace with now: this module's (fast) or jnp's (exact, the plain path)."""
    return _FAST_OPS if _enabled else _EXACT_OPS


__all__ = ["ops", "atan", "sin", "cos", "exp", "cos_atan", "fast_math_enabled", "set_fast_math", "exact_math"]
