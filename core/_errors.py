"""Errors raised for user mistakes: each names the offending field and the allowed range."""

import math

import numpy as np


class NearLimitsError(ValueError):
    """Base class of every user-facing error of nearlimits (bad file, argument or request)."""


class ParameterError(NearLimitsError):
    """A parameter (vehicle, tire, condition, solver option) is missing, malformed or out of range."""

    def __init__(self, field: str, message: str):
        self.field = field
        self.reason = message
        super().__init__(f"{field}: {message}")


class StateError(NearLimitsError):
    """A vehicle state the 9-DoF model cannot integrate (e.g. standstill or reversing)."""


class TrackError(NearLimitsError):
    """A circuit file or array that cannot describe a drivable closed track."""


MU_RANGE = (0.05, 1.5)
"""Road friction coefficients nearlimits accepts everywhere (plant, sampler, approximation, race
lines, planners, checks): ice (0.05) to a dry road with racing rubber (1.5). One range, so that no
race line, bound or plan is computed for a road the plant itself refuses."""


def check_mu(mu, field: str = "mu") -> float:
    """``mu`` as a float when it is a finite number in :data:`MU_RANGE`, else a ParameterError naming it."""
    return check_number(field, mu, *MU_RANGE)


def check_number(field: str, value, lo: float, hi: float, unit: str = "") -> float:
    """``value`` as a float when it is a finite real number in [lo, hi]; otherwise a ParameterError
    naming the field, the allowed range and its unit. Booleans are refused (True is not 1 m/s)."""
    suffix = f" {unit}" if unit else ""
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float, np.integer, np.floating))
        or not math.isfinite(value)
    ):
        raise ParameterError(field, f"must be a finite number in [{lo:g}, {hi:g}]{suffix}, got {value!r}")
    if not lo <= value <= hi:
        raise ParameterError(field, f"must be in [{lo:g}, {hi:g}]{suffix}, got {value:g}")
    return float(value)
