"""nearlimits numerical core: vehicle and tire parameters, the 9-DoF model, envelopes, planners.

Pure numerics: no web, no file or network I/O (that lives in ``nearlimits.server``).
float64 is enabled in JAX so that either precision can be chosen per call; every function keeps
the dtype of its inputs (float32 stays float32).
"""

import jax as _jax

_jax.config.update("jax_enable_x64", True)

from ._errors import NearLimitsError, ParameterError, StateError, TrackError  # noqa: E402
from .model import (  # noqa: E402
    CONTROL_NAMES,
    STATE_NAMES,
    STATE_SIZE,
    V_MIN_MPS,
    V_STOP_MPS,
    WHEEL_NAMES,
    check_control,
    check_speeds,
    derivatives,
    initial_state,
    rk4_step,
    rollout,
    step,
    substeps_for_speed,
    wheel_forces,
)
from .tire import TireParams, magic_formula_forces, peak_lateral_force_n, peak_longitudinal_force_n  # noqa: E402
from .vehicle import GRAVITY_MPS2, PRESETS, VehicleParams, berline, preset  # noqa: E402

__all__ = [
    "NearLimitsError", "ParameterError", "StateError", "TrackError",
    "CONTROL_NAMES", "STATE_NAMES", "STATE_SIZE", "V_MIN_MPS", "V_STOP_MPS", "WHEEL_NAMES",
    "check_control", "check_speeds", "derivatives", "initial_state", "rk4_step", "rollout", "step",
    "substeps_for_speed", "wheel_forces",
    "TireParams", "magic_formula_forces", "peak_lateral_force_n", "peak_longitudinal_force_n",
    "GRAVITY_MPS2", "PRESETS", "VehicleParams", "berline", "preset",
]
