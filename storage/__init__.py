"""nearlimits storage: every file format and on-disk store (core never touches files).

Readers turn a missing, unreadable or malformed file into a NearLimitsError naming the file and
what is wrong; writers are atomic (a temporary file renamed into place, ``files.write_bytes``).
"""

from .files import data_path, read_json, read_text, write_bytes, write_json, write_npz, write_text
from .formats import (
    DEFAULT_TRACK,
    default_obstacles,
    load_approximation,
    load_obstacles,
    load_vehicle,
    read_track_file,
    save_vehicle,
)
from .tracks import TRACK_ID_PATTERN, TrackStore, UnknownTrack, load_track

__all__ = [
    "data_path",
    "read_json",
    "read_text",
    "write_bytes",
    "write_json",
    "write_npz",
    "write_text",
    "DEFAULT_TRACK",
    "default_obstacles",
    "load_approximation",
    "load_obstacles",
    "load_vehicle",
    "read_track_file",
    "save_vehicle",
    "TRACK_ID_PATTERN",
    "TrackStore",
    "UnknownTrack",
    "load_track",
]
