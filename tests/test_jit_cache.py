"""The persistent JAX compilation cache: which folder each environment picks, and that a fresh
process really compiles into it and reads it back (the second run writes nothing new)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from nearlimits.core._jit_cache import cache_dir_from_env, default_cache_dir


def test_folder_rules():
    assert cache_dir_from_env({"XDG_CACHE_HOME": "/x"}) == Path("/x/nearlimits/jax")
    assert cache_dir_from_env({"NEARLIMITS_JAX_CACHE": "/y"}) == Path("/y")
    for off in ("0", "off", "FALSE"):
        assert cache_dir_from_env({"NEARLIMITS_JAX_CACHE": off}) is None
    # JAX's own variable (the Docker image sets it) wins: nearlimits leaves JAX alone.
    assert cache_dir_from_env({"JAX_COMPILATION_CACHE_DIR": "/z", "NEARLIMITS_JAX_CACHE": "/y"}) is None
    assert default_cache_dir({}).parts[-2:] == ("nearlimits", "jax")


_PROGRAM = """
import jax, jax.numpy as jnp, nearlimits.core as core
print(core.JAX_CACHE_DIR)
# A scan long enough to take well over MIN_COMPILE_TIME_S to compile on any machine.
f = jax.jit(lambda x: jax.lax.fori_loop(0, 3, lambda i, y: jnp.sin(y) @ y.T + jnp.cos(y * i), x))
print(float(f(jnp.eye(64)).sum()))
"""


def test_second_process_reads_the_cache(tmp_path):
    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    env["NEARLIMITS_JAX_CACHE"] = str(tmp_path)
    # Every compile is written in this test (the rule's threshold is about time, not correctness).
    program = _PROGRAM.replace(
        "print(core.JAX_CACHE_DIR)",
        "print(core.JAX_CACHE_DIR); jax.config.update('jax_persistent_cache_min_compile_time_secs', 0)",
    )
    first = subprocess.run([sys.executable, "-c", program], env=env, capture_output=True, text=True, check=True)
    assert first.stdout.splitlines()[0] == str(tmp_path)
    entries = sorted(p.name for p in tmp_path.iterdir())
    assert entries, "the first process wrote no compiled program"
    second = subprocess.run([sys.executable, "-c", program], env=env, capture_output=True, text=True, check=True)
    assert second.stdout.splitlines()[1] == first.stdout.splitlines()[1]
    assert sorted(p.name for p in tmp_path.iterdir()) == entries, "the second process compiled anew"


# --- Compiled programs on disk (core/program_cache.py): the second process neither traces nor lowers.

N_STEPS = 300  # 0.3 s of braking while turning: the program has every part of simulate's (sub-step loop, scan)


def _manoeuvre(dtype):
    import jax.numpy as jnp

    from nearlimits.core import berline, initial_state

    car = berline()
    return car, initial_state(car, 20.0, 0.0, dtype), jnp.asarray([-1500.0, -1500.0, 0.087], dtype)


def test_program_key_names_what_the_program_depends_on(monkeypatch):
    import dataclasses

    import jax
    import jax.numpy as jnp

    from nearlimits.core import _fastmath
    from nearlimits.core.program_cache import program_key

    car, s0, u = _manoeuvre(jnp.float64)
    mu = jnp.asarray(1.0, jnp.float64)
    dev = jax.devices()[0]

    def key(vehicle=car, n=N_STEPS, dt=1e-3, args=(s0, u, mu)):
        return program_key("rollout", (vehicle, n, dt, None), args, dev)

    base = key()
    assert key() == base, "the same program must find its file again"
    heavier = dataclasses.replace(car, mass_kg=car.mass_kg + 0.5)
    f32 = tuple(a.astype(jnp.float32) for a in (s0, u, mu))
    batch = (jnp.stack([s0, s0]), u, mu)
    others = [key(vehicle=heavier), key(n=N_STEPS + 1), key(dt=5e-4), key(args=f32), key(args=batch)]
    monkeypatch.setattr(_fastmath, "fast_math_enabled", lambda: False)
    others.append(key())
    assert len({base, *others}) == len(others) + 1, "a program that differs must not share a file"


def test_program_from_disk_is_bitwise_the_traced_path(tmp_path):
    import jax.numpy as jnp
    import numpy as np

    from nearlimits.core import program_cache, rollout

    car, s0, u = _manoeuvre(jnp.float64)
    stale = tmp_path / ("0" * 16 + "-of-an-older-core.xprog")
    stale.write_bytes(b"x")
    # What simulate computed before the cache existed (mu a Python float).
    traced = np.asarray(rollout(car, s0, u, 1.0, N_STEPS, 1e-3))
    first = np.asarray(program_cache.cached_rollout(car, s0, u, 1.0, N_STEPS, 1e-3, folder=tmp_path))
    assert program_cache.last_source == "traced"
    files = list(tmp_path.iterdir())
    assert len(files) == 1 and not stale.exists(), "writing a program removes those of other builds"
    second = np.asarray(program_cache.cached_rollout(car, s0, u, 1.0, N_STEPS, 1e-3, folder=tmp_path))
    assert program_cache.last_source == "disk"
    assert first.tobytes() == traced.tobytes() and second.tobytes() == traced.tobytes()
    # The car brakes and turns left: a real trajectory, not zeros compared with zeros.
    assert second[-1, 3] < 19.0 and second[-1, 2] > 0.0

    # A program file of another step count put under this key: its output shape gives it away.
    other = np.asarray(program_cache.cached_rollout(car, s0, u, 1.0, N_STEPS - 100, 1e-3, folder=tmp_path))
    foreign = next(p for p in tmp_path.iterdir() if p != files[0])
    files[0].write_bytes(foreign.read_bytes())
    again = np.asarray(program_cache.cached_rollout(car, s0, u, 1.0, N_STEPS, 1e-3, folder=tmp_path))
    assert program_cache.last_source == "traced" and again.tobytes() == traced.tobytes()
    assert other.shape == (N_STEPS - 99, 14)


def test_corrupt_program_file_falls_back_and_is_rewritten(tmp_path):
    import jax.numpy as jnp
    import numpy as np

    from nearlimits.core import program_cache, rollout

    car, s0, u = _manoeuvre(jnp.float32)
    traced = np.asarray(rollout(car, s0, u, 1.0, N_STEPS, 1e-3))
    program_cache.cached_rollout(car, s0, u, 1.0, N_STEPS, 1e-3, folder=tmp_path)
    (path,) = tmp_path.iterdir()
    good = path.read_bytes()
    # A foreign file, and a file cut short (as by a full disk or a killed writer).
    for bad in (b"not a program", good[: len(good) // 2]):
        path.write_bytes(bad)
        out = np.asarray(program_cache.cached_rollout(car, s0, u, 1.0, N_STEPS, 1e-3, folder=tmp_path))
        assert program_cache.last_source == "traced", "a corrupt file must be retraced, not used"
        assert out.dtype == np.float32 and out.tobytes() == traced.tobytes()
        # ... and replaced by a working one.
        np.asarray(program_cache.cached_rollout(car, s0, u, 1.0, N_STEPS, 1e-3, folder=tmp_path))
        assert program_cache.last_source == "disk"


def test_unwritable_program_folder_still_runs(tmp_path):
    import jax.numpy as jnp
    import numpy as np

    from nearlimits.core import program_cache, rollout

    car, s0, u = _manoeuvre(jnp.float64)
    blocker = tmp_path / "a-file-not-a-folder"
    blocker.write_text("x")
    out = np.asarray(program_cache.cached_rollout(car, s0, u, 1.0, N_STEPS, 1e-3, folder=blocker))
    assert program_cache.last_source == "traced-unsaved"
    assert out.tobytes() == np.asarray(rollout(car, s0, u, 1.0, N_STEPS, 1e-3)).tobytes()


_TRAP = """
import hashlib, sys
import jax, jax.numpy as jnp, numpy as np, nearlimits.core as core
from nearlimits.core import program_cache as pc
jax.config.update('jax_persistent_cache_min_compile_time_secs', 0)
car = core.berline()
s0 = core.initial_state(car, 20.0, 0.0, jnp.float64)
u, mu = jnp.asarray([-1500.0, -1500.0, 0.087], jnp.float64), jnp.asarray(1.0, jnp.float64)
run = core.rollout if sys.argv[1] == "plain" else pc.cached_rollout
out = np.asarray(run(car, s0, u, mu, 300, 1e-3))
print(pc.last_source, hashlib.sha256(out.tobytes()).hexdigest())
"""


def test_program_already_in_the_persistent_cache_still_gets_a_working_file(tmp_path):
    """The trap of core/program_cache.py: another process compiled the same rollout into JAX's
    persistent cache; re-serialising that cached executable would give a file that cannot run.
    The program file written then still runs (third process), with the same bits."""
    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    env["NEARLIMITS_JAX_CACHE"] = str(tmp_path)

    def run(kind):
        proc = subprocess.run([sys.executable, "-c", _TRAP, kind], env=env, capture_output=True, text=True, check=True)
        return proc.stdout.split()

    _, plain = run("plain")
    persistent = sorted(p.name for p in tmp_path.iterdir() if p.is_file())
    assert persistent, "the plain process wrote nothing to the persistent cache"
    source, written = run("cached")
    assert source == "traced"
    assert sorted(p.name for p in tmp_path.iterdir() if p.is_file()) == persistent, "programs stay out of it"
    source, loaded = run("cached")
    assert source == "disk"
    assert written == plain and loaded == plain
