"""core.fitting / core.sweeps: the complete set, the fitted approximation and its quality, the
Dask and process backends, the g-g-v export. Cost: ~25k rollouts + 2 spawned workers, ~1-2 min."""

import math

import numpy as np
import pytest

from nearlimits.core import berline
from nearlimits.core.approximation import ConvexApproximation, paper_approximation
from nearlimits.core.envelope import EnvelopeSamples
from nearlimits.core.fitting import (
    ROW_COVERAGE,
    approximation_quality,
    cloud_quality,
    fit_ax_bounds,
    fit_ellipse,
    fit_from_samples,
    ggv_csv,
)
from nearlimits.core.sweeps import sweep, union, vx_conditions, vy_conditions

CAR = berline()
N = 4096


@pytest.fixture(scope="module")
def sweeps():
    vx = sweep(CAR, vx_conditions((10.0, 20.0, 30.0)), N, seed=0, workers=1)
    vy = sweep(CAR, vy_conditions((-4.0, 0.0, 4.0)), N, seed=0, workers=1)
    return vx, vy


@pytest.fixture(scope="module")
def fit(sweeps):
    return fit_from_samples(*sweeps, n_mc=5000)


def test_complete_set_reaches_lateral_grip(sweeps):
    complete = union(sweeps[1])
    # Only with initial side-slip do both axles build lateral force within 0.1 s.
    assert 8.0 <= np.abs(complete[:, 1]).max() <= 11.0
    assert np.abs(sweeps[0][1].accel[:, 1]).max() < 8.0


def test_each_row_keeps_the_claimed_fraction(fit, sweeps):
    A, b = np.asarray(fit.approximation.A), np.asarray(fit.approximation.b)
    for s in sweeps[0] + sweeps[1]:
        kept = (s.accel @ A.T <= b).mean(axis=0)
        assert np.all(kept >= ROW_COVERAGE)
    # The quality the fit reports is what approximation_quality measures on the same samples.
    again = approximation_quality(fit.approximation, sweeps[0] + sweeps[1], n_mc=5000)
    per_condition, complete = fit.quality[:-1], fit.quality[-1]
    assert complete["vy_mps"] == "complete"  # the last row is the union over v_y0, the paper's complete set
    for q, r in zip(per_condition, again, strict=True):
        assert q["coverage"] == pytest.approx(r["coverage"]) and q["false_feasible"] == pytest.approx(
            r["false_feasible"]
        )


def test_claimed_coverage_holds_on_fresh_samples(fit):
    fresh = sweep(CAR, [(20.0, 4.0, 1.0)], N, seed=7, workers=1)[0]
    A, b = np.asarray(fit.approximation.A), np.asarray(fit.approximation.b)
    kept = (fresh.accel @ A.T <= b).mean(axis=0)
    sigma = math.sqrt(ROW_COVERAGE * (1 - ROW_COVERAGE) / N)
    assert np.all(kept >= ROW_COVERAGE - 4 * sigma)


def test_fitted_numbers_are_near_the_papers(fit):
    ap = fit.approximation
    assert 8.5 <= ap.alpha_mps2 <= 10.5 and 8.0 <= ap.beta_mps2 <= 10.0
    assert -10.5 <= ap.ax_min(20.0) <= -8.5 and 3.5 <= ap.ax_max(20.0) <= 4.8
    # a_X^max falls with speed (drag); the (a_Y, a_psi) parallelogram is of the paper's size.
    assert ap.ax_max(30.0) < ap.ax_max(10.0)
    assert 8.0 <= ap.b[2] <= 12.0 and 4.0 <= ap.b[4] <= 7.0


def test_ellipse_fit_recovers_a_known_ellipse():
    rng = np.random.default_rng(0)
    r, t = np.sqrt(rng.random(20000)), rng.uniform(0, 2 * np.pi, 20000)
    p = np.stack([9.4 * r * np.cos(t), 9.0 * r * np.sin(t)], axis=1)
    alpha, beta = fit_ellipse(p)
    assert alpha == pytest.approx(9.4, rel=0.01) and beta == pytest.approx(9.0, rel=0.01)


def test_ax_bounds_recover_known_polynomials():
    v = np.array([5.0, 10.0, 20.0, 30.0, 40.0])
    samples = []
    for vx in v:
        a = np.zeros((3, 3))
        a[:, 0] = [-9.3 - 0.013 * vx + 0.00072 * vx**2, 0.0, 4.3 - 0.009 * vx]
        samples.append(EnvelopeSamples(a, np.zeros((3, 3)), vx, 0.0, 1.0, 0, 0.1, 1e-3, "synthetic"))
    out = fit_ax_bounds(samples)
    np.testing.assert_allclose(out["ax_min_coeffs"], (-9.3, -0.013, 0.00072), atol=1e-9)
    np.testing.assert_allclose(out["ax_max_coeffs"], (4.3, -0.009), atol=1e-9)


def test_false_feasibility_of_a_known_box():
    # Samples fill the cube [-1, 1]^3 (corners included); the approximation is the cube [-2, 2]^3.
    rng = np.random.default_rng(0)
    corners = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    cloud = np.vstack([corners, rng.uniform(-1, 1, (500, 3))])
    box = ConvexApproximation(
        100.0,
        100.0,
        A=((0, 1, 0), (0, -1, 0), (0, 0, 1), (0, 0, -1)),
        b=(2, 2, 2, 2),
        ax_min_coeffs=(-2.0,),
        ax_max_coeffs=(2.0,),
    )
    q = cloud_quality(box, cloud, 20.0, n_mc=20000, seed=1)
    assert q["coverage"] == 1.0
    assert q["false_feasible"] == pytest.approx(1 - 8 / 64, abs=0.01)
    assert q["approx_volume"] == pytest.approx(64.0, rel=0.02) and q["hull_volume"] == pytest.approx(8.0, rel=1e-6)


def test_paper_constants_cover_most_of_our_zero_slip_envelope(sweeps):
    q = approximation_quality(paper_approximation(), sweeps[0], n_mc=2000)
    assert all(0.9 <= r["coverage"] <= 1.0 for r in q)


def test_ggv_export_in_tum_format(fit):
    text = ggv_csv(fit.approximation)
    lines = text.strip().splitlines()
    assert lines[0] == "# v_mps, ax_max_mps2, ay_max_mps2"
    rows = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    # the table reaches 90 m/s (TUM refuses one below the car's v_max), held beyond the fitted range
    assert rows[0, 0] == 0.0 and rows[-1, 0] == pytest.approx(90.0)
    ap = fit.approximation
    for v, ax, ay in rows:
        vc = min(max(v, ap.v_range_mps[0]), ap.v_range_mps[1])
        assert ax == pytest.approx(min(ap.alpha_mps2, -ap.ax_min(vc)), abs=1e-4) and ay == pytest.approx(
            ap.beta_mps2, abs=1e-4
        )


def test_dask_and_process_backends_give_the_same_samples(sweeps):
    distributed = pytest.importorskip("distributed")
    conditions = [(20.0, 0.0, 1.0), (20.0, 4.0, 1.0)]
    local = sweep(CAR, conditions, 64, seed=0, workers=1)
    with distributed.LocalCluster(
        n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        remote = sweep(CAR, conditions, 64, seed=0, dask_address=cluster.scheduler_address)
    for a, b in zip(local, remote, strict=True):
        np.testing.assert_array_equal(a.accel, b.accel)
        assert (a.vx_mps, a.vy_mps) == (b.vx_mps, b.vy_mps)


@pytest.mark.slow
def test_local_process_backend_gives_the_same_samples():
    # Spawns two workers that import JAX and compile: ~20 s idle, more on a loaded machine.
    conditions = [(20.0, 0.0, 1.0), (20.0, 4.0, 1.0)]
    local = sweep(CAR, conditions, 64, seed=0, workers=1)
    spawned = sweep(CAR, conditions, 64, seed=0, workers=2)
    for a, c in zip(local, spawned, strict=True):
        # Another process compiles its own program: float32 reassociation only (~1e-5 m/s^2).
        np.testing.assert_allclose(a.accel, c.accel, atol=1e-4)
        assert (a.vx_mps, a.vy_mps) == (c.vx_mps, c.vy_mps)
