"""Use every core for batched rollouts: host device count, and a map that shards a batch over devices.

Why: XLA's CPU backend runs one rollout program largely on one core (the scan over time is
sequential and its per-step kernels are small; the benchmark shows one device using 1-2 cores
depending on load). Exposing N host
"devices" (``--xla_force_host_platform_device_count=N``) and giving each device a slice of the
batch runs N programs at once, one per core. On a GPU, JAX sees one (or more) GPU devices and
the same code shards over those instead.

:func:`configure_host_devices` must run before JAX creates its CPU backend; ``nearlimits.core``
calls it on import (before it imports jax). The rule:

- ``NEARLIMITS_HOST_DEVICES=N`` set: N host devices (unless ``XLA_FLAGS`` already names a count);
- otherwise, ``XLA_FLAGS`` set by the user: left exactly as it is (their choice wins);
- otherwise: one host device per core this process may run on (``os.sched_getaffinity``).

Only the CPU platform is affected; everything not sharded explicitly still runs on device 0.
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Callable
from typing import Any

_ENV_DEVICES = "NEARLIMITS_HOST_DEVICES"
_XLA_COUNT_FLAG = "--xla_force_host_platform_device_count"


def _available_cores() -> int:
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):
        return max(1, os.cpu_count() or 1)


def configure_host_devices(environ: dict | None = None) -> int | None:
    """Set the host device count in ``XLA_FLAGS`` as the module docstring says.

    Returns the count it set, or None when it left the environment alone. Has an effect only
    before JAX initialises its CPU backend (the flag is read then).
    """
    env = os.environ if environ is None else environ
    flags = env.get("XLA_FLAGS", "")
    if _XLA_COUNT_FLAG in flags:
        return None
    requested = env.get(_ENV_DEVICES)
    if requested is None:
        if flags.strip():
            return None
        count = _available_cores()
    else:
        try:
            count = int(requested)
        except ValueError:
            count = 0
        if count < 1:
            # Not a NearLimitsError: this runs at import time, before the package exists.
            raise ValueError(f"{_ENV_DEVICES}: must be a positive integer, got {requested!r}")
    env["XLA_FLAGS"] = f"{flags} {_XLA_COUNT_FLAG}={count}".strip()
    return count


def device_count() -> int:
    """Devices a :func:`batched_map` shards over (the default backend's local devices)."""
    import jax

    return jax.local_device_count()


@functools.lru_cache(maxsize=64)
def _sharded(fn: Callable, n_devices: int):
    import jax
    import numpy as np
    from jax.sharding import Mesh, NamedSharding, PartitionSpec

    mesh = Mesh(np.array(jax.local_devices()[:n_devices]), ("batch",))
    spec = PartitionSpec("batch")
    # check_vma=False: fn is ordinary per-shard code (no collectives), and custom_vmap inside it
    # (model.step) has no varying-manual-axes rule.
    mapped = jax.shard_map(fn, mesh=mesh, in_specs=spec, out_specs=spec, check_vma=False)
    return jax.jit(mapped), NamedSharding(mesh, spec)


def batched_map(fn: Callable, inputs: Any, batch_size: int = 16384, *, progress: Callable[[float], Any] | None = None):
    """Apply ``fn`` to ``inputs`` in chunks of ``batch_size`` rows, each chunk split over all devices.

    Args:
      fn: maps a pytree of arrays with a leading batch axis to a pytree of arrays with the same
        leading axis, row by row (no mixing between rows: each device sees only its slice). It
        is traced once per chunk shape, for a slice of ``chunk / device_count()`` rows; pass the
        same function object each time (the compiled program is cached on it).
      inputs: an array or pytree of arrays (numpy or JAX), all with the same leading length n.
      batch_size: at most this many rows per chunk (memory is O(batch_size)), up to rounding to a
        multiple of the device count; chunks are evened out so that little padding is computed.
        Below about 4096 rows per device the fixed per-step cost of a rollout dominates, so keep
        chunks large.
      progress: optional callable(fraction_done) called after each chunk.

    Returns:
      The outputs as numpy arrays (same pytree as ``fn``'s), leading length n, in input order.
      Rows padded to fill the last chunk (copies of the last row) are dropped.
    """
    import jax
    import numpy as np

    leaves, treedef = jax.tree_util.tree_flatten(inputs)
    if not leaves:
        raise ValueError("batched_map: inputs has no arrays")
    leaves = [np.asarray(x) for x in leaves]
    n = leaves[0].shape[0] if leaves[0].ndim else 0
    if any(x.ndim == 0 or x.shape[0] != n for x in leaves):
        raise ValueError("batched_map: every input needs the same leading (batch) length")
    if n == 0:
        raise ValueError("batched_map: empty batch")
    if int(batch_size) < 1:
        raise ValueError(f"batch_size: must be a positive integer, got {batch_size!r}")
    n_dev = device_count()
    # As many chunks as batch_size asks for, but evened out so that the last one is not mostly
    # padding (10^5 rows in chunks of 16384 would otherwise compute 14.7 % padding).
    n_chunks = math.ceil(n / int(batch_size))
    chunk = n_dev * math.ceil(n / (n_chunks * n_dev))
    call, sharding = _sharded(fn, n_dev)

    def launch(start: int):
        stop = min(start + chunk, n)
        parts = []
        for x in leaves:
            part = x[start:stop]
            if stop - start < chunk:
                pad = np.repeat(part[-1:], chunk - (stop - start), axis=0)
                part = np.concatenate([part, pad], axis=0)
            parts.append(jax.device_put(part, sharding))
        return stop - start, call(jax.tree_util.tree_unflatten(treedef, parts))

    results = []
    pending = None
    # Dispatch is asynchronous: the next chunk is launched before the previous one is fetched,
    # so the devices never wait on the host copy; at most two chunks are in flight.
    for start in range(0, n, chunk):
        launched = launch(start)
        if pending is not None:
            results.append(_fetch(*pending))
            if progress is not None:
                progress(min(1.0, start / n))
        pending = launched
    results.append(_fetch(*pending))
    if progress is not None:
        progress(1.0)
    out_leaves, out_def = zip(*[jax.tree_util.tree_flatten(r) for r in results], strict=True)
    merged = [np.concatenate(parts, axis=0) for parts in zip(*out_leaves, strict=True)]
    return jax.tree_util.tree_unflatten(out_def[0], merged)


def _fetch(rows: int, out):
    import jax
    import numpy as np

    return jax.tree_util.tree_map(lambda a: np.asarray(a)[:rows], out)


__all__ = ["configure_host_devices", "device_count", "batched_map"]
