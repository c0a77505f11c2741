"""The model's functions evaluated on concrete arrays through compiled programs: tire curves and
wheel forces for calibration and diagnostics (numpy in, float64 numpy out).

Called eagerly, the Magic Formula's jnp operations are each compiled apart on their first call
with a new shape: about a hundred small XLA compiles, 3-5 s of a process that calibrates a
controller or checks a trajectory. Here each function is one jitted program whose tire or
vehicle numbers are inputs (``core._traced_params``), its arrays padded to a power-of-two length
(at least 512), so one program serves every tire or vehicle of one structure and most lengths.
"""

from __future__ import annotations

import functools

import jax
import numpy as np

from ._traced_params import (
    STRUCTURAL_TIRE_FIELDS,
    compile_key,
    dataclass_key,
    dataclass_vector,
    parameter_vector,
    traced_dataclass,
    traced_vehicle,
)
from .model import wheel_forces
from .tire import TireParams, magic_formula_forces
from .vehicle import VehicleParams

MIN_BUCKET = 512
"""Shortest padded length: the calibration's curves all fit in one program."""


def bucket(n: int) -> int:
    """The padded length for n points: the power of two >= n, at least :data:`MIN_BUCKET`."""
    return max(MIN_BUCKET, 1 << max(0, int(n) - 1).bit_length())


def _pad(a: np.ndarray, n: int) -> np.ndarray:
    """``a`` padded along its first axis to n rows with copies of its last row (valid inputs)."""
    return np.concatenate([a, np.repeat(a[-1:], n - len(a), axis=0)]) if len(a) < n else a


@functools.partial(jax.jit, static_argnames=("structure",))
def _pure_slip_program(structure: tuple, tire_vector, kappa, alpha_rad, fz_n, mu):
    tire = traced_dataclass(TireParams, STRUCTURAL_TIRE_FIELDS, structure, tire_vector)
    return magic_formula_forces(kappa, alpha_rad, fz_n, mu, tire)


def pure_slip_forces(tire: TireParams, kappa, alpha_rad, fz_n, mu: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
    """Wheel-frame (F_x, F_y) in N of one tire (``magic_formula_forces``) at slip ratios ``kappa``,
    ISO slip angles ``alpha_rad`` (rad) and loads ``fz_n`` (N), broadcast to one 1-D shape; road
    friction ``mu``. float64 numpy arrays."""
    k, a, fz = (np.asarray(x, np.float64) for x in np.broadcast_arrays(kappa, alpha_rad, fz_n))
    if k.ndim != 1 or k.size == 0:
        raise ValueError("kappa, alpha_rad and fz_n must broadcast to one non-empty 1-D shape")
    n = bucket(k.size)
    structure, numbers = dataclass_key(tire, STRUCTURAL_TIRE_FIELDS), dataclass_vector(tire, STRUCTURAL_TIRE_FIELDS)
    fx, fy = _pure_slip_program(structure, numbers, _pad(k, n), _pad(a, n), _pad(fz, n), np.float64(mu))
    return np.asarray(fx)[: k.size], np.asarray(fy)[: k.size]


@functools.partial(jax.jit, static_argnames=("key",))
def _wheel_forces_program(key: tuple, params, states, controls, mu):
    return wheel_forces(traced_vehicle(key, params), states, controls, mu)


def wheel_forces_of(vehicle: VehicleParams, states, controls, mu) -> dict[str, np.ndarray]:
    """``core.model.wheel_forces`` of a recorded run: states (n, 14), controls (n, 3), mu scalar or
    (n,); a dict of (n, 4) float64 arrays (FL, FR, RL, RR)."""
    s = np.asarray(states, np.float64)
    u = np.asarray(controls, np.float64)
    if s.ndim != 2 or u.shape != (len(s), 3) or len(s) == 0:
        raise ValueError("states must be (n, 14) and controls (n, 3), n >= 1")
    m = np.broadcast_to(np.asarray(mu, np.float64), (len(s),))
    n = bucket(len(s))
    w = _wheel_forces_program(compile_key(vehicle), parameter_vector(vehicle), _pad(s, n), _pad(u, n), _pad(m, n))
    return {k: np.asarray(v)[: len(s)] for k, v in w.items()}


def compiled_programs() -> int:
    """How many programs this module has compiled in this process (tests: new tires reuse them)."""
    return _pure_slip_program._cache_size() + _wheel_forces_program._cache_size()
