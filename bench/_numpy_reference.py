"""BENCHMARK BASELINE ONLY: the project's 9-DoF model executed by numpy instead of JAX.

Not a second copy of the physics: the source of nearlimits/core/_body.py, _integration.py and tire.py is
loaded with ``jax.numpy`` replaced by ``numpy`` (the code is written against the shared
numpy/jax.numpy API), so the numbers are those of the one model, run the way a plain numpy user
would run it: a Python loop over 1 ms RK4 steps on a (14, n) field-major batch. Used only by
bench/bench_envelope.py to measure what JIT compilation buys.
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np

_CORE = Path(__file__).resolve().parents[1] / "core"


def _load(name: str, path: Path, replacements: dict[str, str]):
    source = path.read_text()
    for old, new in replacements.items():
        source = source.replace(old, new)
    full = f"nearlimits.core.{name}"
    spec = importlib.util.spec_from_loader(full, loader=None)
    module = importlib.util.module_from_spec(spec)
    module.__package__ = "nearlimits.core"
    module.__file__ = str(path)
    sys.modules[full] = module
    exec(compile(source, str(path), "exec"), module.__dict__)
    return module


def numpy_model():
    """The model (body and integration) numpy-backed, as one namespace (cached in sys.modules)."""
    if "nearlimits.core._bench_numpy_model" in sys.modules:
        return sys.modules["nearlimits.core._bench_numpy_model"]
    import nearlimits.core  # noqa: F401  (package context for the relative imports)

    numpy_jnp = {"import jax.numpy as jnp": "import numpy as jnp"}
    _load("_bench_numpy_tire", _CORE / "tire.py", numpy_jnp)
    body = _load("_bench_numpy_body", _CORE / "_body.py", {
        **numpy_jnp,
        "from .tire import": "from ._bench_numpy_tire import",
    })
    model = _load("_bench_numpy_model", _CORE / "_integration.py", {
        **numpy_jnp,
        "from ._body import": "from ._bench_numpy_body import",
    })
    model.initial_state = body.initial_state
    return model


def rollout_accelerations(vehicle, vx_mps: float, controls: np.ndarray, mu: float = 1.0, n_steps: int = 100,
                          dt: float = 1e-3, substeps: int = 1) -> np.ndarray:
    """(n, 3) fitted accelerations of n controls, numpy all the way (batched over samples)."""
    from nearlimits.core.envelope import quadratic_fit_weights

    m = numpy_model()
    n = controls.shape[0]
    s0 = np.asarray(m.initial_state(vehicle, vx_mps, 0.0, np.float64))
    state = np.repeat(s0[None], n, axis=0)
    u = np.asarray(controls, dtype=np.float64)
    w = quadratic_fit_weights(n_steps, dt)
    acc = np.zeros((n, 3))
    for k in range(1, n_steps + 1):
        state = np.asarray(m.step(vehicle, state, u, mu, dt, substeps))
        pos = np.stack([state[:, 0] - vx_mps * k * dt, state[:, 1], state[:, 2]], axis=1)
        acc += w[k] * pos
    return 2.0 * acc
