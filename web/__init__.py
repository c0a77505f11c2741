"""nearlimits 3D views (viser): the acceleration envelope and the circuit replay.

Drawing only: the numbers come from nearlimits.core through a ``nearlimits.services.Runtime``
handed in; web never imports nearlimits.server. ``ViewerApp`` runs the viser server;
``nearlimits.server.viewer.attach_viewer`` serves it through the FastAPI port at /viewer/.
"""

from .circuit_view import CircuitPanel, CircuitScene
from .envelope_geometry import approximation_halfspaces, approximation_mesh, projection_image
from .envelope_view import COLOR_MODES, EnvelopePanel, EnvelopeScene, point_colors
from .replays import ReplayData, ReplayStore, speed_trail, track_surface, yaw_quaternion
from .viewer_app import VIEWS, ViewerApp

__all__ = [
    "CircuitPanel",
    "CircuitScene",
    "ReplayData",
    "ReplayStore",
    "speed_trail",
    "track_surface",
    "yaw_quaternion",
    "COLOR_MODES",
    "EnvelopePanel",
    "EnvelopeScene",
    "approximation_halfspaces",
    "approximation_mesh",
    "point_colors",
    "projection_image",
    "VIEWS",
    "ViewerApp",
]
