"""The one friction rule: the approximation at road friction mu is the mu = 1 one scaled by mu.

Physical facts checked against the 9-DoF car's sampled envelope (20 m/s, v_y0 = 0): the scaled set
keeps covering the cloud as the mu = 1 set does, and it is as tight (it does not enclose a cloud
half its size with room to spare, as the unscaled set does)."""

from __future__ import annotations

import numpy as np
import pytest

from nearlimits.core import ParameterError, berline, paper_approximation
from nearlimits.core.envelope import sample_envelope


def test_scaling_is_linear_and_round_trips():
    ap = paper_approximation()
    half = ap.at_friction(0.5)
    assert half.mu == 0.5 and half.alpha_mps2 == pytest.approx(4.7) and half.beta_mps2 == pytest.approx(4.5)
    assert half.b == pytest.approx(tuple(0.5 * x for x in ap.b))
    assert half.ax_min(20.0) == pytest.approx(0.5 * ap.ax_min(20.0))
    assert half.A == ap.A  # the polytope's directions do not depend on friction
    assert half.at_friction(1.0).to_dict()["alpha"] == pytest.approx(ap.alpha_mps2)
    with pytest.raises(ParameterError, match=r"mu: must be in \[0.05, 1.5\]"):
        ap.at_friction(0.0)


@pytest.mark.parametrize("mu", [0.04, 1.6])
def test_every_mu_entry_refuses_the_roads_the_plant_refuses(mu):
    """One friction range: a race line, a planner bound or an approximation at a road the 9-DoF
    plant refuses would be the mu = 1 set scaled beyond every sampled road, so each entry point
    refuses it with the same message as the sampler and the closed loop."""
    from nearlimits.core._errors import MU_RANGE
    from nearlimits.core.envelope import MU_RANGE as sampler_range
    from nearlimits.core.planners import DoubleIntegratorPlanner, KinematicBicyclePlanner
    from nearlimits.core.speed_profile import grip_limits
    from nearlimits.storage import load_track

    assert sampler_range == MU_RANGE == (0.05, 1.5)
    ap, car, track = paper_approximation(), berline(), load_track(None)
    message = rf"mu: must be in \[0.05, 1.5\], got {mu:g}"
    entries = [
        lambda: ap.at_friction(mu),
        lambda: grip_limits(ap, car, mu),
        lambda: DoubleIntegratorPlanner(track, ap, vehicle=car, mu=mu),
        lambda: KinematicBicyclePlanner(track, car, mu=mu),
        lambda: sample_envelope(car, 20.0, 0.0, mu, n_samples=8),
    ]
    for entry in entries:
        with pytest.raises(ParameterError, match=message):
            entry()


@pytest.mark.parametrize("mu", [0.5, 0.3])
def test_scaled_set_fits_the_low_friction_cloud(mu):
    ap = paper_approximation()
    cloud = sample_envelope(berline(), 20.0, 0.0, mu, n_samples=4096, seed=1).accel
    scaled = ap.at_friction(mu)
    assert scaled.contains(cloud, 20.0).mean() >= 0.95
    # Tightness: the cloud's lateral reach against the set's, the same share as at mu = 1.
    ref = sample_envelope(berline(), 20.0, 0.0, 1.0, n_samples=4096, seed=1).accel
    reach_1 = np.abs(ref[:, 1]).max() / ap.beta_mps2
    reach_mu = np.abs(cloud[:, 1]).max() / scaled.beta_mps2
    assert reach_mu == pytest.approx(reach_1, rel=0.15)
    assert np.abs(cloud[:, 1]).max() / ap.beta_mps2 < 0.6 * reach_1  # unscaled: far too loose
