"""TEMPORARY shim: file I/O moved to :mod:`nearlimits.storage` (issue 9). Import from there.

Kept only so that tests owned by others (test_track, test_planners, test_closed_loop, ...) and
bench scripts keep working until they import ``nearlimits.storage``; to be deleted.
"""

from nearlimits.storage import (  # noqa: F401
    DEFAULT_TRACK,
    data_path,
    load_approximation,
    load_obstacles,
    load_track,
    load_vehicle,
    read_json,
    read_text,
    save_vehicle,
    write_json,
)
