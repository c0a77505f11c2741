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

from ._jit_cache import configure_compilation_cache as _configure_compilation_cache  # noqa: E402

JAX_CACHE_DIR = _configure_compilation_cache(_jax)
"""Folder of JAX's persistent compilation cache in this process, or None (see core/_jit_cache.py)."""

from ._errors import NearLimitsError, ParameterError, StateError, TrackError  # noqa: E402
from ._fastmath import exact_math, set_fast_math  # noqa: E402
from ._parallel import batched_map, device_count  # noqa: E402
from .approximation import ConvexApproximation, paper_approximation  # noqa: E402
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

# Heavier parts (scipy, casadi) load on first use, so `import nearlimits.core` stays quick.
_LAZY = {
    "EnvelopeSamples": "envelope",
    "sample_envelope": "envelope",
    "convex_hull_3d": "geometry",
    "boundary_2d": "geometry",
    "hull_contains": "geometry",
    "sweep": "sweeps",
    "FitResult": "fitting",
    "fit_approximation": "fitting",
    "approximation_quality": "fitting",
    "ggv_csv": "fitting",
    "Track": "track",
    "parse_tum_csv": "track",
    "smoothed_reference": "track_reference",
    "make_planner": "planners",
    "DoubleIntegratorPlanner": "planners",
    "KinematicBicyclePlanner": "planners",
    "PLANNER_NAMES": "planners",
    "Obstacle": "planners",
    "PlannerState": "planners",
    "Plan": "planners",
    "drive": "closed_loop",
    "DriveResult": "closed_loop",
    "TrackingGains": "tracking",
}


def __getattr__(name):
    module = _LAZY.get(name)
    if module is None:
        raise AttributeError(f"module 'nearlimits.core' has no attribute {name!r}")
    import importlib

    value = getattr(importlib.import_module(f".{module}", __name__), name)
    globals()[name] = value
    return value


__all__ = [
    "ConvexApproximation",
    "paper_approximation",
    "batched_map",
    "device_count",
    "exact_math",
    "set_fast_math",
    *_LAZY,
    "NearLimitsError",
    "ParameterError",
    "StateError",
    "TrackError",
    "CONTROL_NAMES",
    "STATE_NAMES",
    "STATE_SIZE",
    "V_MIN_MPS",
    "V_STOP_MPS",
    "WHEEL_NAMES",
    "check_control",
    "check_speeds",
    "derivatives",
    "initial_state",
    "rk4_step",
    "rollout",
    "step",
    "substeps_for_speed",
    "wheel_forces",
    "TireParams",
    "magic_formula_forces",
    "peak_lateral_force_n",
    "peak_longitudinal_force_n",
    "GRAVITY_MPS2",
    "PRESETS",
    "VehicleParams",
    "berline",
    "preset",
]
