"""Errors raised for user mistakes: each names the offending field and the allowed range."""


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
