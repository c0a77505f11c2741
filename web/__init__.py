"""nearlimits 3D views (viser): the acceleration envelope and the circuit replay.

Drawing only: the numbers come from nearlimits.core; file I/O stays in nearlimits.server.
``ViewerApp`` runs the viser server; ``nearlimits.server.viewer.attach_viewer`` serves it through
the FastAPI port at /viewer/.
"""

from .circuit_view import CircuitPanel, CircuitScene, ReplayData, ReplayStore, speed_trail, track_surface, yaw_quaternion
from .envelope_view import (
    COARSE_SAMPLES,
    COLOR_MODES,
    DEFAULT_SAMPLES,
    EnvelopeCache,
    EnvelopePanel,
    EnvelopeQuery,
    EnvelopeResult,
    EnvelopeScene,
    approximation_halfspaces,
    approximation_mesh,
    point_colors,
    projection_image,
)
from .viewer_app import VIEWS, ViewerApp

__all__ = [
    "CircuitPanel", "CircuitScene", "ReplayData", "ReplayStore", "speed_trail", "track_surface", "yaw_quaternion",
    "COARSE_SAMPLES", "COLOR_MODES", "DEFAULT_SAMPLES", "EnvelopeCache", "EnvelopePanel", "EnvelopeQuery",
    "EnvelopeResult", "EnvelopeScene", "approximation_halfspaces", "approximation_mesh", "point_colors",
    "projection_image", "VIEWS", "ViewerApp",
]
