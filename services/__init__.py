"""nearlimits services: the work the product does, shared by the API, the command line and the viewer.

No FastAPI and no viser here: the front ends in ``nearlimits.server`` and ``nearlimits.web`` adapt
these to HTTP, the terminal and the browser (see docs/architecture.md). One :class:`Runtime` per
process holds what they share.
"""

from .cache import ResultCache, request_key
from .drives import DriveInputs
from .envelopes import COARSE_SAMPLES, DEFAULT_SAMPLES, EnvelopeQuery, EnvelopeResult, Envelopes
from .jobs import Cancelled, ClientGone, Job, JobManager, QueueFull, RequestPool, WorkContext
from .replays import ReplayEntry, ReplayRegistry
from .runtime import Limits, Runtime

__all__ = [
    "ResultCache",
    "request_key",
    "DriveInputs",
    "COARSE_SAMPLES",
    "DEFAULT_SAMPLES",
    "EnvelopeQuery",
    "EnvelopeResult",
    "Envelopes",
    "Cancelled",
    "ClientGone",
    "Job",
    "JobManager",
    "QueueFull",
    "RequestPool",
    "WorkContext",
    "ReplayEntry",
    "ReplayRegistry",
    "Limits",
    "Runtime",
]
