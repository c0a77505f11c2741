"""No compile on the interactive path (issue 13.1): after the viewer's warm-up (one chunk at a speed
of each sub-step count of the v_x slider's range), 20 slider moves through the services -- new
speeds over the whole slider range, lateral speeds, friction values, sample counts from 1 to 25
chunks in the viewer's steps, a renamed copy of the vehicle and one 0.5 kg heavier (its
parameters are inputs of the compiled program, not constants) -- compile nothing: JAX's compile
log (``jax_log_compiles``) records no "Compiling" line.

Real physics (the 9-DoF sampler) at a small chunk (256 samples, the sampler's small batch, instead
of the viewer's 2,000: the same rule, every chunk one compiled shape, at an eighth of the cost).
Cost: three compiles in the warm-up (or loads from the persistent cache), then ~25k rollouts: about
20-40 s on 2 shared cores.
"""

from __future__ import annotations

import logging

import jax
import numpy as np
import pytest

from nearlimits.core import preset
from nearlimits.core.envelope import substep_speeds
from nearlimits.services import EnvelopeQuery, Envelopes, ResultCache
from nearlimits.web.envelope_view import VX_SLIDER_MPS

CHUNK = 256


class _CompileLog(logging.Handler):
    def __init__(self) -> None:
        super().__init__(logging.DEBUG)
        self.compiled: list[str] = []

    def emit(self, record: logging.LogRecord) -> None:
        message = record.getMessage()
        if message.startswith("Compiling "):
            self.compiled.append(message[:160])


@pytest.fixture
def compile_log():
    handler = _CompileLog()
    logger = logging.getLogger("jax")
    previous = jax.config.jax_log_compiles
    jax.config.update("jax_log_compiles", True)
    logger.addHandler(handler)
    try:
        yield handler
    finally:
        logger.removeHandler(handler)
        jax.config.update("jax_log_compiles", previous)


def test_twenty_slider_moves_compile_nothing_after_the_warm_up(compile_log):
    car = preset("berline")
    envelopes = Envelopes(ResultCache(64))
    lo, hi, step = VX_SLIDER_MPS
    speeds = substep_speeds(car, np.arange(lo, hi + 0.5 * step, step))
    assert sorted(speeds) == [1, 2, 4]  # three programs cover 5-40 m/s
    for vx in speeds.values():  # what ViewerApp.warm_up does
        envelopes.get(EnvelopeQuery(car, vx, 0.0, 1.0, CHUNK))
    warm_up = len(compile_log.compiled)
    compile_log.compiled.clear()

    rng = np.random.default_rng(13)
    renamed = car.replace(name="my uploaded berline")
    heavier = car.replace(name="berline + 0.5 kg", mass_kg=1820.5)  # compiled anew for 13.7 s before
    slider = np.arange(lo, hi + 0.5 * step, step)
    assert substep_speeds(heavier, slider).keys() == speeds.keys()
    moves = []
    for i in range(20):
        vx = float(rng.choice(np.arange(lo, hi + 0.5 * step, step)))
        vy = float(np.round(rng.uniform(-0.5, 0.5) * min(4.0, vx), 1))
        mu = float(rng.choice(np.arange(0.2, 1.2001, 0.05)).round(2))
        # the full view (25 chunks) once: every chunk is the same compiled shape, so more of them
        # would check nothing new and cost half the test's time
        chunks = 25 if i == 0 else int(rng.choice([1, 2, 3, 5, 8]))
        vehicle = {4: renamed, 2: heavier}.get(i % 5, car)
        query = EnvelopeQuery(vehicle, vx, vy, mu, chunks * CHUNK)
        result = envelopes.progressive(query, CHUNK)
        moves.append((vx, vy, mu, len(result.accel)))
        # Each answer is a physical cloud of the asked size: braking and cornering within mu g (+25 %).
        a = result.accel
        assert len(a) == chunks * CHUNK and np.all(np.isfinite(a))
        assert np.hypot(a[:, 0], a[:, 1]).max() < 1.25 * mu * 9.81 + 0.5
    assert len({m[0] for m in moves}) >= 10 and {m[3] for m in moves} >= {CHUNK, 25 * CHUNK}
    print(f"warm-up compiles: {warm_up}; compiles over 20 moves: {len(compile_log.compiled)}")
    assert compile_log.compiled == []
    jax.jit(lambda x: 2.0 * x + 13.0)(np.ones(13))  # and the log does see a compile
    assert len(compile_log.compiled) >= 1
