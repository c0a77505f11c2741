"""The persistent JAX compilation cache: which folder each environment picks, and that a fresh
process really compiles into it and reads it back (the second run writes nothing new)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from nearlimits.core._jit_cache import cache_dir_from_env, default_cache_dir


def test_folder_rules():
    assert cache_dir_from_env({"XDG_CACHE_HOME": "/x"}) == Path("/x/nearlimits/jax")
    assert cache_dir_from_env({"NEARLIMITS_JAX_CACHE": "/y"}) == Path("/y")
    for off in ("0", "off", "FALSE"):
        assert cache_dir_from_env({"NEARLIMITS_JAX_CACHE": off}) is None
    # JAX's own variable (the Docker image sets it) wins: nearlimits leaves JAX alone.
    assert cache_dir_from_env({"JAX_COMPILATION_CACHE_DIR": "/z", "NEARLIMITS_JAX_CACHE": "/y"}) is None
    assert default_cache_dir({}).parts[-2:] == ("nearlimits", "jax")


# --- Compiled programs on disk (core/program_cache.py): the second process neither traces nor lowers.

N_STEPS = 300  # 0.3 s of braking while turning: the program has every part of simulate's (sub-step loop, scan)
# Each distinct rollout program costs a compile (several seconds); the tests below share them: one
# module fixture compiles the float64 program (and one of N_STEPS - 100 steps) once, and a fallback
# to the traced path recompiles a program this process already compiled (JAX's in-memory cache).


def _manoeuvre(dtype):
    import jax.numpy as jnp

    from nearlimits.core import berline, initial_state

    car = berline()
    return car, initial_state(car, 20.0, 0.0, dtype), jnp.asarray([-1500.0, -1500.0, 0.087], dtype)


@pytest.fixture(scope="module")
def f64_programs(tmp_path_factory):
    """The float64 program written by cached_rollout into a folder (which held a stale file of an
    older build), the traced result it must equal bit for bit, and the bytes of its file and of the
    file of the same manoeuvre over N_STEPS - 100 steps."""
    import jax.numpy as jnp
    import numpy as np

    from nearlimits.core import program_cache, rollout

    folder = tmp_path_factory.mktemp("programs")
    car, s0, u = _manoeuvre(jnp.float64)
    stale = folder / ("0" * 16 + "-of-an-older-core.xprog")
    stale.write_bytes(b"x")
    first = np.asarray(program_cache.cached_rollout(car, s0, u, 1.0, N_STEPS, 1e-3, folder=folder))
    first_source = program_cache.last_source
    after_first = sorted(p.name for p in folder.iterdir())  # the tests assert that this is one file
    path = folder / after_first[0]
    good = path.read_bytes()
    # What simulate computed before the cache existed (mu a Python float).
    traced = np.asarray(rollout(car, s0, u, 1.0, N_STEPS, 1e-3))
    shorter = np.asarray(program_cache.cached_rollout(car, s0, u, 1.0, N_STEPS - 100, 1e-3, folder=folder))
    shorter_source = program_cache.last_source
    (other,) = (p for p in folder.iterdir() if p != path)
    return {
        "manoeuvre": (car, s0, u),
        "first": first,
        "first_source": first_source,
        "after_first": after_first,
        "stale_left": stale.exists(),
        "traced": traced,
        "path": path,
        "good": good,
        "shorter": shorter,
        "shorter_source": shorter_source,
        "other_bytes": other.read_bytes(),
    }


def _program_in(folder, f64_programs, content: bytes):
    """A fresh folder holding ``content`` under the float64 program's file name."""
    folder.mkdir()
    (folder / f64_programs["path"].name).write_bytes(content)
    return folder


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


def test_program_from_disk_is_bitwise_the_traced_path(f64_programs, tmp_path):
    import numpy as np

    from nearlimits.core import program_cache

    assert f64_programs["first_source"] == "traced"
    assert len(f64_programs["after_first"]) == 1 and not f64_programs["stale_left"], (
        "writing a program removes those of other builds"
    )
    car, s0, u = f64_programs["manoeuvre"]
    traced = f64_programs["traced"]
    folder = _program_in(tmp_path / "good", f64_programs, f64_programs["good"])
    second = np.asarray(program_cache.cached_rollout(car, s0, u, 1.0, N_STEPS, 1e-3, folder=folder))
    assert program_cache.last_source == "disk"
    assert f64_programs["first"].tobytes() == traced.tobytes() and second.tobytes() == traced.tobytes()
    # The car brakes and turns left: a real trajectory, not zeros compared with zeros.
    assert second[-1, 3] < 19.0 and second[-1, 2] > 0.0


def test_program_of_another_step_count_under_the_key_is_not_used(f64_programs, tmp_path):
    """A program file of another step count put under this key: its output shape gives it away."""
    import numpy as np

    from nearlimits.core import program_cache

    assert f64_programs["shorter_source"] == "traced" and f64_programs["shorter"].shape == (N_STEPS - 99, 14)
    car, s0, u = f64_programs["manoeuvre"]
    folder = _program_in(tmp_path / "foreign", f64_programs, f64_programs["other_bytes"])
    again = np.asarray(program_cache.cached_rollout(car, s0, u, 1.0, N_STEPS, 1e-3, folder=folder))
    assert program_cache.last_source == "traced" and again.tobytes() == f64_programs["traced"].tobytes()


def test_corrupt_program_file_falls_back_and_is_rewritten(tmp_path):
    import jax.numpy as jnp
    import numpy as np

    from nearlimits.core import program_cache, rollout

    car, s0, u = _manoeuvre(jnp.float32)
    program_cache.cached_rollout(car, s0, u, 1.0, N_STEPS, 1e-3, folder=tmp_path)
    traced = np.asarray(rollout(car, s0, u, 1.0, N_STEPS, 1e-3))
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


def test_unwritable_program_folder_still_runs(f64_programs, tmp_path):
    import numpy as np

    from nearlimits.core import program_cache

    car, s0, u = f64_programs["manoeuvre"]
    blocker = tmp_path / "a-file-not-a-folder"
    blocker.write_text("x")
    out = np.asarray(program_cache.cached_rollout(car, s0, u, 1.0, N_STEPS, 1e-3, folder=blocker))
    assert program_cache.last_source == "traced-unsaved"
    assert out.tobytes() == f64_programs["traced"].tobytes()


# --- Three fresh processes on one persistent-cache folder. The first runs the plain rollout (it
# lands in JAX's persistent cache) and a small jitted program; the second runs cached_rollout (the
# trap: the same rollout is in the persistent cache) and the small program again; the third
# loads the program file the second wrote.

_PROCESS = """
import hashlib, sys
import jax, jax.numpy as jnp, numpy as np, nearlimits.core as core
from nearlimits.core import program_cache as pc
print(core.JAX_CACHE_DIR)
# Every compile is written in this test (the rule's threshold is about time, not correctness).
jax.config.update('jax_persistent_cache_min_compile_time_secs', 0)
# A scan long enough to take well over MIN_COMPILE_TIME_S to compile on any machine.
f = jax.jit(lambda x: jax.lax.fori_loop(0, 3, lambda i, y: jnp.sin(y) @ y.T + jnp.cos(y * i), x))
print(float(f(jnp.eye(64)).sum()))
car = core.berline()
s0 = core.initial_state(car, 20.0, 0.0, jnp.float64)
u, mu = jnp.asarray([-1500.0, -1500.0, 0.087], jnp.float64), jnp.asarray(1.0, jnp.float64)
run = core.rollout if sys.argv[1] == "plain" else pc.cached_rollout
out = np.asarray(run(car, s0, u, mu, 300, 1e-3))
print(pc.last_source, hashlib.sha256(out.tobytes()).hexdigest())
"""


@pytest.fixture(scope="module")
def three_processes(tmp_path_factory):
    """Per process: its printed lines and the persistent-cache files (not folders) after it."""
    folder = tmp_path_factory.mktemp("jax-cache")
    env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
    env["NEARLIMITS_JAX_CACHE"] = str(folder)
    runs = []
    for kind in ("plain", "cached", "cached"):
        proc = subprocess.run(
            [sys.executable, "-c", _PROCESS, kind], env=env, capture_output=True, text=True, timeout=600
        )
        assert proc.returncode == 0, proc.stderr
        runs.append((proc.stdout.splitlines(), sorted(p.name for p in folder.iterdir() if p.is_file())))
    return folder, runs


def test_second_process_reads_the_cache(three_processes):
    folder, runs = three_processes
    (first, entries), (second, after) = runs[0], runs[1]
    assert first[0] == str(folder)
    assert entries, "the first process wrote no compiled program"
    assert second[1] == first[1]
    assert after == entries, "the second process compiled anew"


def test_program_already_in_the_persistent_cache_still_gets_a_working_file(three_processes):
    """The trap of core/program_cache.py: another process compiled the same rollout into JAX's
    persistent cache; re-serialising that cached executable would give a file that cannot run.
    The program file written then still runs (third process), with the same bits."""
    _, runs = three_processes
    (plain, persistent), (cached, after), (loaded, _) = runs
    _, plain_bits = plain[2].split()
    source, written = cached[2].split()
    assert source == "traced"
    assert after == persistent, "programs stay out of the persistent cache"
    source, loaded_bits = loaded[2].split()
    assert source == "disk"
    assert written == plain_bits and loaded_bits == plain_bits
