"""Compiled rollout programs kept on disk, so that a second process neither traces nor lowers them.

JAX's persistent compilation cache (core/_jit_cache.py) saves the XLA compile, but every process
still traces the Python model into a jaxpr and lowers it to StableHLO before it can look the
compiled program up: for the 9-DoF rollout that is most of a warm CLI run. This module keeps
the compiled executable itself (``jax.experimental.serialize_executable``), in a sub-folder of
the same cache folder, under a key that names everything the program depends on:

- jax and jaxlib versions, the backend (platform and its version), ``XLA_FLAGS``;
- the x64 and fast-math switches;
- the source of every module of ``nearlimits.core`` (an edit of the model makes a new key);
- the static arguments (vehicle, step count, dt, sub-steps) and each input's shape and dtype.

A fresh process then loads the executable (about what reading the persistent cache costs) and
calls it: same program, so bitwise the same results as the traced path. Caching is an
optimisation, never a reason to fail: a missing, corrupt, stale or unreadable file, or a folder
that cannot be written, falls back to the traced path (and rewrites the file when it can).
File names start with a digest of the format, jax, jaxlib and core's source; writing a program
deletes those of other builds, which no key can reach again. Each call reads its file: this is
for one-call processes (the CLI); a long-lived process keeps ``rollout``'s in-memory jit cache.

One trap, handled here: an executable that JAX itself read from its persistent cache serialises
into a file that loads but fails to run ("Function ... not found"). So these programs stay out
of the persistent cache (their compile is never written there), a persistent-cache hit during
their compile is watched for (then they are compiled under a module name of their own), and a
loaded program that fails to run is deleted and the traced path runs instead.

Not ``jax.export``: calling an exported program still lowers it in every process (and its CPU
lowering imports scipy.linalg), and its serialisation needs the optional ``flatbuffers`` package.
Loading a file here runs native code, exactly like JAX's own cache: the folder must be the
user's own (it is, by the rules of core/_jit_cache.py).
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import math
import os
import tempfile
import zlib
from pathlib import Path

import jax
import jax.numpy as jnp

from . import _fastmath
from .model import rollout

FORMAT = 1
"""Version of the file layout below; part of every key."""

SUBFOLDER = "nearlimits-programs"
"""Sub-folder of the compilation-cache folder that holds the programs."""

_SUFFIX = ".xprog"
_MAGIC = b"nearlimits-program\n"

last_source: str | None = None
"""Where the last :func:`cached_rollout` got its program: "disk", "traced" (and written),
"traced-unsaved" (the folder could not be written) or "uncached" (no cache folder)."""


_HIT_EVENT = "/jax/compilation_cache/cache_hits"
_persistent_hits = 0


def _count_hits(event: str, **_kwargs) -> None:
    global _persistent_hits
    if event == _HIT_EVENT:
        _persistent_hits += 1


jax.monitoring.register_event_listener(_count_hits)


def program_folder() -> Path | None:
    """``<compilation-cache folder>/nearlimits-programs``, or None when JAX's persistent cache is off."""
    base = jax.config.jax_compilation_cache_dir
    return Path(base) / SUBFOLDER if base else None


@functools.lru_cache(maxsize=1)
def _core_source_digest() -> str:
    """sha256 of every ``.py`` file of nearlimits.core (names and contents), read once per process."""
    root = Path(__file__).resolve().parent
    h = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _build_id() -> str:
    """Digest of what every program of this installation shares: file format, jax, jaxlib, core's source."""
    import jaxlib

    parts = (f"format={FORMAT}", f"jax={jax.__version__}", f"jaxlib={jaxlib.__version__}", _core_source_digest())
    return hashlib.sha256("\n".join(parts).encode()).hexdigest()[:16]


def program_key(name: str, static: tuple, args: tuple, device) -> str:
    """The file name stem of a program, ``<build>-<program>``: digests of everything listed in the
    module docstring (the build part: what all programs of this installation share)."""
    build = _build_id()
    parts = [
        build,
        name,
        f"platform={device.platform}",
        f"backend={device.client.platform_version}",
        f"device={device.id}",
        f"xla_flags={os.environ.get('XLA_FLAGS', '')}",
        f"x64={jax.config.jax_enable_x64}",
        f"fast_math={_fastmath.fast_math_enabled()}",
        *(repr(s) for s in static),
        *(f"{a.shape}:{a.dtype}:{getattr(a, 'weak_type', False)}" for a in args),
    ]
    digest = hashlib.sha256("\n".join(parts).encode()).hexdigest()
    return f"{build}-{digest}"


def _prune(folder: Path, build: str) -> None:
    """Delete the programs of other builds (an edited core, another jax): no key can reach them again."""
    for old in folder.glob(f"*{_SUFFIX}"):
        if not old.name.startswith(build + "-"):
            with contextlib.suppress(OSError):
                old.unlink()


def _load(path: Path, in_tree, out_tree, device):
    """The compiled program in ``path``, or None when it is missing or unreadable for any reason."""
    from jax.experimental import serialize_executable

    try:
        blob = path.read_bytes()
    except OSError:
        return None
    try:
        if not blob.startswith(_MAGIC):
            return None
        payload = zlib.decompress(blob[len(_MAGIC) :])
        return serialize_executable.deserialize_and_load(payload, in_tree, out_tree, execution_devices=[device])
    except Exception:  # noqa: BLE001 - any failure to read a cache entry means "not cached"
        return None


def _save(path: Path, compiled, in_tree, out_tree) -> bool:
    """Write ``compiled`` atomically to ``path``; False when it cannot be serialised or written."""
    from jax.experimental import serialize_executable

    try:
        payload, tree_in, tree_out = serialize_executable.serialize(compiled)
    except Exception:  # noqa: BLE001 - a program that cannot be serialised is simply not cached
        return False
    if tree_in != in_tree or tree_out != out_tree:
        return False  # the loader rebuilds these trees; never write a file it would call wrongly
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=".tmp-", suffix=_SUFFIX)
        try:
            with os.fdopen(fd, "wb") as f:
                f.write(_MAGIC + zlib.compress(payload, 1))
            os.replace(tmp, path)
        except BaseException:
            os.unlink(tmp)
            raise
    except OSError:
        return False
    _prune(path.parent, path.stem.split("-")[0])
    return True


def _matches(compiled, args: tuple, out_shape: tuple) -> bool:
    """Whether a loaded program takes exactly these inputs and gives this output (shape and dtype)."""
    try:
        infos = jax.tree.leaves(compiled.args_info)
        (out,) = jax.tree.leaves(compiled.out_info)
        return (
            len(infos) == len(args)
            and all(tuple(i.shape) == a.shape and i.dtype == a.dtype for i, a in zip(infos, args, strict=True))
            and tuple(out.shape) == out_shape
            and out.dtype == args[0].dtype
        )
    except Exception:  # noqa: BLE001 - anything unexpected: not this program
        return False


def cached_rollout(
    vehicle,
    state0,
    control,
    mu,
    n_steps: int,
    dt: float = 1e-3,
    substeps: int | None = None,
    *,
    folder: Path | None | bool = True,
):
    """:func:`nearlimits.core.model.rollout`, its compiled program read from / written to disk.

    Same arguments and bitwise the same result. ``folder``: True (default) picks
    :func:`program_folder`; None or False runs the plain traced path; a Path uses that folder.
    """
    global last_source
    state0 = jnp.asarray(state0)
    control = jnp.asarray(control, state0.dtype)
    mu = jnp.asarray(mu, state0.dtype)
    args = (state0, control, mu)
    if folder is True:
        folder = program_folder()
    devices = state0.devices()
    if not folder or len(devices) != 1:
        last_source = "uncached"
        return rollout(vehicle, *args, n_steps, dt, substeps)
    (device,) = devices
    static = (vehicle, int(n_steps), float(dt), substeps)
    path = Path(folder) / (program_key("rollout", static, args, device) + _SUFFIX)
    in_tree = jax.tree.structure((args, {}))
    out_tree = jax.tree.structure(state0)
    compiled = _load(path, in_tree, out_tree, device)
    out_shape = (*state0.shape[:-1], int(n_steps) + 1, state0.shape[-1])  # rollout's (..., n + 1, 14)
    if compiled is not None and _matches(compiled, args, out_shape):
        try:
            out = compiled(*args)
            out.block_until_ready()
            last_source = "disk"
            return out
        except Exception:  # noqa: BLE001 - a program that loads but cannot run: not cached after all
            with contextlib.suppress(OSError):
                path.unlink()
    compiled, fresh = _compile_fresh(vehicle, static, args, path.stem)
    last_source = "traced" if fresh and _save(path, compiled, in_tree, out_tree) else "traced-unsaved"
    return compiled(*args)


@contextlib.contextmanager
def _no_persistent_writes():
    """JAX's persistent cache writes nothing meanwhile (these programs have their own files)."""
    option = "jax_persistent_cache_min_compile_time_secs"
    previous = getattr(jax.config, option)
    jax.config.update(option, math.inf)
    try:
        yield
    finally:
        jax.config.update(option, previous)


def _compile_fresh(vehicle, static: tuple, args: tuple, key: str):
    """Trace, lower and compile rollout, not from JAX's persistent cache; returns (compiled, fresh).

    When another caller's compile of the same program is in the persistent cache, the program is
    compiled once more under a module name of its own (which no other caller has; XLA then keeps
    the nested call, a slightly larger program). fresh is False when even that one was a hit: it
    is then not saved (see the module docstring)."""
    _, n_steps, dt, substeps = static

    def program(state0, control, mu):
        return rollout(vehicle, state0, control, mu, n_steps, dt, substeps)

    program.__name__ = program.__qualname__ = f"nearlimits_rollout_{key[-16:]}"
    with _no_persistent_writes():
        for lowered in (lambda: rollout.trace(vehicle, *args, *static[1:]), lambda: jax.jit(program).trace(*args)):
            hits = _persistent_hits
            compiled = lowered().lower().compile()
            if _persistent_hits == hits:
                return compiled, True
    return compiled, False
