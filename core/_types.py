"""Array type aliases used across core (shape in the name's docstring, SI units throughout)."""

from typing import Any, TypeAlias

import jax
import numpy as np

Array: TypeAlias = jax.Array | np.ndarray
"""Any JAX or NumPy array."""
Scalar: TypeAlias = Array | float
"""A 0-d array or a Python float."""
StateVec: TypeAlias = Any
"""(..., 14) 9-DoF state: see :data:`nearlimits.core.model.STATE_NAMES`."""
ControlVec: TypeAlias = Any
"""(..., 3) control (T_f N m per front wheel, T_r N m per rear wheel, delta rad)."""
AccelVec: TypeAlias = Any
"""(..., 3) accelerations (a_X m/s^2, a_Y m/s^2, a_psi rad/s^2)."""
