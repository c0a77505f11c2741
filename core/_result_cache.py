"""Arrays that take seconds to compute, kept on disk between processes (the race line's QP).

The folder is ``NEARLIMITS_CACHE_DIR`` or ``$XDG_CACHE_HOME/nearlimits`` (``~/.cache/nearlimits``),
the same root as the planners' compiled NLPs. An entry is a ``.npy`` file named by a digest of
everything the result depends on (the caller's key and the source of the module that computes
it), so a changed input or an edited solver makes a new name and never reads a stale one.
Caching is an optimisation, never a reason to fail: a missing, unreadable or corrupt file is
recomputed (and rewritten), a folder that cannot be written is skipped; writes are atomic, so
two processes computing the same entry at once both end with a whole file.
"""

from __future__ import annotations

import contextlib
import hashlib
import inspect
import logging
import os
import tempfile
from collections.abc import Callable
from pathlib import Path
from types import ModuleType

import numpy as np

from ._jit_cache import user_cache_root

log = logging.getLogger(__name__)


def cache_root() -> Path:
    """``NEARLIMITS_CACHE_DIR``, or ``_jit_cache.user_cache_root()`` (``~/.cache/nearlimits``)."""
    root = os.environ.get("NEARLIMITS_CACHE_DIR")
    return Path(root) if root else user_cache_root()


def entry_path(namespace: str, key: bytes, computed_by: ModuleType) -> Path:
    """Where the entry of ``key`` (bytes naming every input) computed by module ``computed_by``
    is stored."""
    digest = hashlib.sha256(key)
    digest.update(inspect.getsource(computed_by).encode())
    digest.update(np.__version__.encode())
    return cache_root() / namespace / f"{digest.hexdigest()[:24]}.npy"


def cached_array(namespace: str, key: bytes, computed_by: ModuleType, make: Callable[[], np.ndarray]) -> np.ndarray:
    """The array ``make()`` returns, read from the disk entry of ``key`` when a previous process
    stored it; ``computed_by`` is the module whose source is part of the key."""
    path = entry_path(namespace, key, computed_by)
    try:
        return np.load(path, allow_pickle=False)
    except FileNotFoundError:
        pass
    except (OSError, ValueError) as exc:  # corrupt or unreadable: recompute and rewrite
        log.warning("nearlimits: cached %s entry %s unreadable (%s); recomputing", namespace, path.name, exc)
    value = np.asarray(make())
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, staged = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    except OSError as exc:
        log.info("nearlimits: %s entry not cached (%s)", namespace, exc)
        return value
    try:
        with os.fdopen(fd, "wb") as handle:
            np.save(handle, value, allow_pickle=False)
        os.replace(staged, path)
    except OSError as exc:
        log.info("nearlimits: %s entry not cached (%s)", namespace, exc)
        with contextlib.suppress(OSError):
            os.unlink(staged)
    return value
