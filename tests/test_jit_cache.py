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
