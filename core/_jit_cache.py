"""JAX's persistent compilation cache, on by default, so a second process skips the XLA compiles.

Every ``nearlimits`` process (a CLI command, the server, a test worker) otherwise pays the same
compiles again: the 9-DoF rollout programs take seconds to tens of seconds to compile on two
cores. The rule, applied once when ``nearlimits.core`` is imported:

- ``JAX_COMPILATION_CACHE_DIR`` set (JAX's own variable, e.g. in the Docker image): JAX uses it;
  left alone;
- ``NEARLIMITS_JAX_CACHE`` set to ``0``, ``off`` or ``false``: no persistent cache;
- ``NEARLIMITS_JAX_CACHE`` set to a folder: that folder;
- otherwise ``$XDG_CACHE_HOME/nearlimits/jax`` (``~/.cache/nearlimits/jax``).

Programs that compile in under ``MIN_COMPILE_TIME_S`` are not written: reading a small entry
costs about what compiling it does, and the folder stays small.
"""

from __future__ import annotations

import os
from pathlib import Path

MIN_COMPILE_TIME_S = 0.5
"""Compiles faster than this are not cached, s."""

_ENV = "NEARLIMITS_JAX_CACHE"
_OFF = ("0", "off", "false", "no")


def user_cache_root(environ: dict | None = None) -> Path:
    """``$XDG_CACHE_HOME/nearlimits``, or ``~/.cache/nearlimits``: where every nearlimits cache
    lives unless its own variable moves it."""
    env = os.environ if environ is None else environ
    return Path(env.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")) / "nearlimits"


def default_cache_dir(environ: dict | None = None) -> Path:
    """``jax/`` in :func:`user_cache_root`."""
    return user_cache_root(environ) / "jax"


def cache_dir_from_env(environ: dict | None = None) -> Path | None:
    """The folder the rule above picks, or None when the cache is off or JAX's own variable rules."""
    env = os.environ if environ is None else environ
    if env.get("JAX_COMPILATION_CACHE_DIR"):
        return None
    value = env.get(_ENV)
    if value is not None and value.strip().lower() in _OFF:
        return None
    return Path(value) if value else default_cache_dir(env)


def configure_compilation_cache(jax_module, environ: dict | None = None) -> Path | None:
    """Point JAX's persistent cache at the folder :func:`cache_dir_from_env` picks; returns it.

    A folder that cannot be created (read-only home, say) leaves the cache off: caching is an
    optimisation, never a reason to fail.
    """
    folder = cache_dir_from_env(environ)
    if folder is None:
        return None
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None
    jax_module.config.update("jax_compilation_cache_dir", str(folder))
    jax_module.config.update("jax_persistent_cache_min_compile_time_secs", MIN_COMPILE_TIME_S)
    return folder
