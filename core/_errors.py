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
