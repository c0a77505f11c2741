"""The compiled-NLP cache across processes: a process that needs a library another process is
compiling waits for it and loads it instead of compiling it again (both test workers, or a server
and a CLI, build the same planner NLPs)."""

from __future__ import annotations

import fcntl
import os
import subprocess
import sys
import time

import pytest

from nearlimits.core.planners import codegen

SCRIPT = """
import casadi as ca
from nearlimits.core.planners import codegen
x = ca.SX.sym("x", 2)
solver = ca.nlpsol("s", "ipopt", {"x": x, "f": (x[0] - 1) ** 2 + (x[1] - 2) ** 2})
print(codegen.shared_library(solver, "tiny"), codegen.compiles)
"""


def _tiny_solver():
    import casadi as ca

    x = ca.SX.sym("x", 2)
    return ca.nlpsol("s", "ipopt", {"x": x, "f": (x[0] - 1) ** 2 + (x[1] - 2) ** 2})


@pytest.mark.skipif(not codegen.enabled(), reason="no C compiler")
def test_a_second_process_waits_for_the_compile_and_loads_the_library(tmp_path, monkeypatch):
    monkeypatch.setenv("NEARLIMITS_CACHE_DIR", str(tmp_path))
    target = codegen.library_path(_tiny_solver())
    target.parent.mkdir(parents=True)
    env = dict(os.environ, NEARLIMITS_CACHE_DIR=str(tmp_path))
    with open(target.with_suffix(".lock"), "a") as held:  # this process is "compiling"
        fcntl.flock(held, fcntl.LOCK_EX)
        other = subprocess.Popen([sys.executable, "-c", SCRIPT], env=env, stdout=subprocess.PIPE, text=True)
        time.sleep(3.0)  # long enough for it to import CasADi, build the solver and reach the lock
        assert other.poll() is None  # it waits rather than compiling the library itself
        target.write_bytes(b"the library the first process compiled")
        fcntl.flock(held, fcntl.LOCK_UN)
    out, _ = other.communicate(timeout=120)
    path, compiles = out.split()
    assert path == str(target) and compiles == "0"  # found the first process's library: no compile
    assert target.read_bytes() == b"the library the first process compiled"
