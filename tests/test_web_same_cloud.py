"""The viewer and POST /api/envelope return the same cloud for the same (vehicle, condition,
samples, seed): the viewer samples progressively in chunks of COARSE_SAMPLES, chunk k being
samples [k c, (k+1) c) of the seed's stream, and the API draws all of them at once.

Real physics (the 9-DoF sampler), 6,000 samples so that a chunk straddles a control-draw block
(4,096). Cost: about 20-40 s on 2 shared cores (two compiled batch shapes).
"""

from __future__ import annotations

import numpy as np
from _api_client import make_app
from fastapi.testclient import TestClient

from nearlimits.core import preset
from nearlimits.services import COARSE_SAMPLES, EnvelopeQuery

N, SEED = 6_000, 3


def test_viewer_chunks_and_the_api_give_the_same_cloud(tmp_path):
    app = make_app(tmp_path, json_max_samples=N)
    runtime = app.state.runtime
    # The viewer's path: what EnvelopePanel.query builds from its sliders, sampled progressively.
    query = EnvelopeQuery(preset("berline"), 20.0, 0.5, 0.8, N, SEED)
    stages = []
    viewer = runtime.envelopes.progressive(query, COARSE_SAMPLES, lambda k, n, r: stages.append(len(r.accel)))
    assert stages == [2_000, 4_000, 6_000] and viewer.samples.first_samples == (0, 2_000, 4_000)
    body = {"vehicle": "berline", "vx": 20.0, "vy": 0.5, "mu": 0.8, "samples": N, "seed": SEED, "include_points": True}
    with TestClient(app) as client:
        shared = client.post("/api/envelope", json=body).json()
        assert shared["summary"]["cached"] is True  # one cache: the API finds the viewer's cloud
        runtime.cache.clear()
        fresh = client.post("/api/envelope", json=body).json()
    assert fresh["summary"]["cached"] is False
    api = np.asarray(fresh["accelerations"])
    # Point for point, exactly: sample i depends only on (seed, i), not on the batch it ran in.
    np.testing.assert_array_equal(api, viewer.accel)
    np.testing.assert_array_equal(np.asarray(shared["accelerations"]), viewer.accel)
    # And it is a physical cloud: braking reaches about mu g, cornering stays within the friction circle.
    assert api[:, 0].min() < -0.6 * 9.81 and np.abs(api[:, 1]).max() < 1.2 * 0.8 * 9.81
    # The coarse answer the viewer shows first is itself the API's answer for 2,000 samples.
    np.testing.assert_array_equal(runtime.envelopes.compute(query.prefix(COARSE_SAMPLES)).accel, api[:COARSE_SAMPLES])
