"""Compiled NLP functions for the planners: CasADi-generated C, built once and cached on disk.

Compiled, the NLP's function evaluations (most of a solve's time on the virtual machine) are ~5x
faster; compiling takes ~10 s, so the shared library is cached under ``cache_dir()``, keyed by a
hash of the generated source, the CasADi version and the flags: a second run, or any planner with
the same NLP (tracks enter as parameters, so every circuit shares it), loads it in milliseconds.
Measurements: docs/planners.md.

Without a C compiler, with ``NEARLIMITS_CODEGEN=0``, or when compiling fails, the planners use the
virtual machine (same NLP, same results, slower): :func:`shared_library` returns None and the
caller builds the solver from the symbolic NLP.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import os
import shutil
import subprocess
import tempfile
import threading
from pathlib import Path

import casadi as ca

from .._result_cache import cache_root

log = logging.getLogger(__name__)

COMPILE_FLAGS = ("-O1", "-fPIC", "-shared")
COMPILE_TIMEOUT_S = 600.0
compiles = 0
"""Number of C compilations this process has run (a cache hit adds none; tests read it)."""
_lock = threading.Lock()


def enabled() -> bool:
    """False when ``NEARLIMITS_CODEGEN`` is 0/false/no or no C compiler is on the PATH."""
    if os.environ.get("NEARLIMITS_CODEGEN", "1").strip().lower() in ("0", "false", "no", "off"):
        return False
    return compiler() is not None


def compiler() -> str | None:
    """The C compiler used: ``$CC`` if set, else cc or gcc on the PATH, else None."""
    for name in (os.environ.get("CC"), "cc", "gcc"):
        if name and shutil.which(name):
            return shutil.which(name)
    return None


def cache_dir() -> Path:
    """``casadi/`` in ``core._result_cache.cache_root()`` (``NEARLIMITS_CACHE_DIR`` or
    ``~/.cache/nearlimits``)."""
    return cache_root() / "casadi"


def shared_library(symbolic_solver: ca.Function, name: str = "planner") -> Path | None:
    """The cached shared library of ``symbolic_solver``'s NLP functions (compiled on first need),
    or None when code generation is off or compiling failed. Pass its path to ``ca.nlpsol`` in
    place of the NLP to get a solver that evaluates compiled C.

    ``symbolic_solver`` is a solver built from the SX NLP: its derivative functions are what gets
    generated (they depend on the plugin, not on its options).
    """
    if not enabled():
        return None
    try:
        return _shared_library(symbolic_solver)
    except Exception as exc:  # noqa: BLE001 -- no usable compiler output: the virtual machine still works
        log.warning("nearlimits: compiling the %s NLP failed (%s); using CasADi's virtual machine", name, exc)
        return None


def generated_source(solver: ca.Function) -> str:
    """The C of the solver's NLP functions (what ``generate_dependencies`` writes, as a string)."""
    gen = ca.CodeGenerator("nlp.c")
    gen.add(solver.oracle())
    for fname in solver.get_function():
        gen.add(solver.get_function(fname))
    return gen.dump()


def library_path(solver: ca.Function) -> Path:
    """Where the shared library of ``solver``'s NLP is (or will be) cached: named by a hash of the
    generated C, the CasADi version and the compile flags."""
    return _path_for(generated_source(solver).encode())


def _path_for(source: bytes) -> Path:
    digest = hashlib.sha256(source + ca.__version__.encode() + " ".join(COMPILE_FLAGS).encode()).hexdigest()[:20]
    return cache_dir() / f"nlp-{digest}.so"


@contextlib.contextmanager
def _across_processes(lock_path: Path):
    """Hold an exclusive lock on ``lock_path`` (flock) while the block runs, so that two processes
    (the test workers, a server and a CLI) needing the same NLP compile it once: the second waits
    and then finds the library. Where flock is missing (not POSIX) there is no lock, only the
    atomic rename."""
    try:
        import fcntl
    except ImportError:
        yield
        return
    with open(lock_path, "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _shared_library(solver: ca.Function) -> Path:
    global compiles
    source = generated_source(solver).encode()
    target = _path_for(source)
    if target.exists():
        return target
    target.parent.mkdir(parents=True, exist_ok=True)
    # one compile at a time per process (2 cores; a second request waits for the first), and one
    # per library across processes
    with _lock, _across_processes(target.with_suffix(".lock")):
        if target.exists():
            return target
        cc = compiler()
        if cc is None:
            raise RuntimeError("no C compiler")
        log.info("nearlimits: compiling a planner NLP (%d kB of C, once; cached in %s)",
                 len(source) // 1024, target.parent)
        with tempfile.TemporaryDirectory(prefix="nearlimits-cg-") as tmp:
            c_file = Path(tmp, "nlp.c")
            c_file.write_bytes(source)
            partial = Path(tmp, "nlp.so")
            subprocess.run([cc, *COMPILE_FLAGS, str(c_file), "-o", str(partial), "-lm"],
                           check=True, capture_output=True, timeout=COMPILE_TIMEOUT_S)
            staged = target.with_suffix(f".{os.getpid()}.tmp")
            shutil.copyfile(partial, staged)
            os.replace(staged, target)  # atomic: another process sees all of it or nothing
        compiles += 1
    return target
