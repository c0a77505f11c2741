"""nearlimits numerical core: vehicle and tire parameters, the 9-DoF model, envelopes, planners.

Pure numerics: no web, no file or network I/O (that lives in ``nearlimits.server``).
float64 is enabled in JAX so that either precision can be chosen per call; every function keeps
the dtype of its inputs (float32 stays float32).
"""

# Before jax is imported: one XLA host device per core, so that batched rollouts can use every
# core (core/_parallel.py; NEARLIMITS_HOST_DEVICES=N overrides, a user's own XLA_FLAGS are kept).
from ._parallel import configure_host_devices as _configure_host_devices

_configure_host_devices()

import jax as _jax  # noqa: E402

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
