"""Envelope view: the drawn convex approximation is the paper's set, colours mean what they say,
the panel answers coarse then full off viser's thread and debounces slider storms.

Cost: about 5 s (one in-process viser server on a free port, no browser; a stand-in sampler).
"""

from __future__ import annotations

import threading
import time

import numpy as np
import pytest
from _web_fakes import fake_sampler, wait_until

from nearlimits.core import berline
from nearlimits.core.approximation import paper_approximation
from nearlimits.services import EnvelopeQuery, Envelopes, ResultCache
from nearlimits.web import _scene
from nearlimits.web.envelope_view import EnvelopePanel, approximation_mesh, point_colors, projection_image


def wait_for_panel(predicate, timeout_s=15.0):
    """wait_until with the 15 s the panel's full answers (20,000 samples) may need on a loaded machine."""
    return wait_until(predicate, timeout_s)


CAR = berline()


def envelopes(sampler=fake_sampler) -> Envelopes:
    return Envelopes(ResultCache(256), sampler)


@pytest.fixture(scope="module")
def paper():
    return paper_approximation()


def _volume(v, f):
    a, b, c = v[f[:, 0]], v[f[:, 1]], v[f[:, 2]]
    return float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0)


@pytest.mark.parametrize("vx", [5.0, 20.0, 40.0])
def test_approximation_mesh_is_the_constraint_set_at_this_speed(paper, vx):
    v, f = approximation_mesh(paper, vx)
    # Every corner satisfies every constraint of eqs. (8)-(10) at this v_x ...
    assert paper.contains(v, vx, tol=1e-6).all()
    # ... and the solid reaches the speed-dependent a_X bounds (the ellipse is wider: alpha = 9.4).
    assert v[:, 0].max() == pytest.approx(paper.ax_max(vx), abs=1e-6)
    assert v[:, 0].min() == pytest.approx(max(paper.ax_min(vx), -paper.alpha_mps2), abs=1e-6)
    # |a_Y| is capped not by beta = 9.0 but by the polytope: a_psi <= 9.9 - 1.1 a_Y and
    # a_psi >= 0.57 a_Y - 5.1 leave no a_psi beyond a_Y = (9.9 + 5.1) / (1.1 + 0.57) = 8.98.
    assert np.abs(v[:, 1]).max() == pytest.approx((9.9 + 5.1) / (1.1 + 0.57), abs=1e-6)
    # Largest a_psi: where a_psi <= 9.9 - 1.1 a_Y meets a_psi <= 5.1 + 0.57 a_Y.
    ay = (9.9 - 5.1) / (1.1 + 0.57)
    assert v[:, 2].max() == pytest.approx(5.1 + 0.57 * ay, abs=1e-6)


def test_approximation_mesh_is_closed_and_outward(paper):
    from scipy.spatial import ConvexHull

    v, f = approximation_mesh(paper, 20.0)
    # Outward winding gives a positive divergence-theorem volume equal to the hull's volume.
    assert _volume(v, f) == pytest.approx(ConvexHull(v).volume, rel=1e-9)
    # Closed: every edge is shared by exactly two triangles.
    e = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    assert np.all(counts == 2)


def test_faster_means_a_thinner_slice(paper):
    v5, f5 = approximation_mesh(paper, 5.0)
    v40, f40 = approximation_mesh(paper, 40.0)
    assert _volume(v40, f40) < _volume(v5, f5)


def test_empty_approximation_draws_nothing(paper):
    # Far outside the fitted speeds the quadratic a_X^min rises above a_X^max: the set is empty.
    assert paper.ax_min(200.0) > paper.ax_max(200.0)
    assert approximation_mesh(paper, 200.0) is None


def test_colours_follow_the_chosen_control():
    s = fake_sampler(None, 20.0, n_samples=3000, seed=1)
    rgb, legend = point_colors(s, "steering angle")
    d = s.controls[:, 2]
    left, right = int(np.argmin(d)), int(np.argmax(d))
    assert rgb[left, 2] > rgb[left, 0]  # full right-hand lock (negative delta) is blue
    assert rgb[right, 0] > rgb[right, 2]  # full left lock is red
    assert "deg" in legend
    rgb_t, legend_t = point_colors(s, "front torque")
    assert rgb_t[int(np.argmin(s.controls[:, 0])), 2] > rgb_t[int(np.argmin(s.controls[:, 0])), 0]
    assert "N m" in legend_t


def test_density_colouring_marks_the_pile_up():
    rng = np.random.default_rng(0)
    cluster = rng.normal(0.0, 0.05, size=(2000, 3))
    sparse = rng.uniform(-5, 5, size=(200, 3))
    pts = np.vstack([cluster, sparse])
    dens = _scene.local_density(pts)
    assert dens[:2000].mean() > 20 * dens[2000:].mean()

    class S:
        accel = pts
        controls = np.zeros_like(pts)

    rgb, _ = point_colors(S, "density")
    # viridis: dense = yellow (high red+green), sparse = purple
    assert rgb[:2000, 1].mean() > rgb[2000:, 1].mean() + 50


def test_colormap_marks_bad_values_grey():
    rgb = _scene.colormap(np.array([0.0, np.nan, 1.0]))
    assert tuple(rgb[1]) == (128, 128, 128)
    assert tuple(rgb[0]) != tuple(rgb[2])


def test_projection_image_shows_points_and_outline(paper):
    s = fake_sampler(None, 20.0, n_samples=2000)
    rgb, _ = point_colors(s, "steering angle")
    v, _f = approximation_mesh(paper, 20.0)
    img = projection_image(s.accel, rgb, v, "test")
    assert img.ndim == 3 and img.shape[2] == 3
    non_white = np.mean(np.any(img < 200, axis=2))
    assert 0.05 < non_white < 0.8


def test_chunks_stack_into_the_one_draw_with_the_union_hull():
    from scipy.spatial import ConvexHull

    envs = envelopes()
    seen = []
    q = EnvelopeQuery(CAR, 20.0, 0.0, 1.0, 2_000)
    r = envs.progressive(q, 500, lambda k, n, m: seen.append((k, n, len(m.accel))))
    assert seen == [(0, 4, 500), (1, 4, 1000), (2, 4, 1500), (3, 4, 2000)]
    assert r.query == q and envs.cached(q) is r
    # Chunk k is samples [500 k, 500 (k + 1)) of the same seed: the stack is the single draw.
    assert r.samples.first_samples == (0, 500, 1000, 1500)
    np.testing.assert_array_equal(r.accel, envs.compute(q).accel)
    direct = ConvexHull(r.accel)
    assert ConvexHull(r.hull_vertices).volume == pytest.approx(direct.volume, rel=1e-9)
    # Stopping early caches nothing under the full query.
    q2 = EnvelopeQuery(CAR, 25.0, 0.0, 1.0, 2_000)
    assert envs.progressive(q2, 500, lambda k, n, m: False) is None
    assert envs.cached(q2) is None


def test_cache_computes_each_condition_once_and_finds_the_nearest():
    calls = []

    def counting(*a, **k):
        calls.append((a[1], k["mu"], k["n_samples"]))
        return fake_sampler(*a, **k)

    envs = envelopes(counting)
    q = EnvelopeQuery(CAR, 20.0, 0.0, 1.0, 500)
    r1 = envs.get(q)
    r2 = envs.get(q)
    assert r1 is r2 and len(calls) == 1
    envs.get(EnvelopeQuery(CAR, 30.0, 0.0, 0.5, 500))
    near = envs.nearest(EnvelopeQuery(CAR, 21.0, 0.0, 1.0, 20_000))
    assert near.query.vx_mps == 20.0
    # The hull encloses the cloud: every point lies behind every (outward-wound) face.
    hv, hf = r1.hull_vertices, r1.hull_faces.astype(int)
    normal = np.cross(hv[hf[:, 1]] - hv[hf[:, 0]], hv[hf[:, 2]] - hv[hf[:, 0]])
    normal /= np.linalg.norm(normal, axis=1, keepdims=True)
    height = np.einsum("fk,nfk->nf", normal, r1.accel[:, None, :] - hv[hf[:, 0]][None])
    assert height.max() < 1e-9


def test_panel_answers_coarse_then_full_off_the_callback_thread(viser_server):
    threads = []

    def recording(*a, **k):
        threads.append((threading.current_thread().name, k["n_samples"], k["first_sample"]))
        return fake_sampler(*a, **k)

    panel = EnvelopePanel(
        viser_server.gui, viser_server.scene, envelopes(recording), coarse_samples=500, root="/test_env_a"
    )
    try:
        assert wait_for_panel(lambda: "full" in panel.last_timings)
        # 20,000 samples as 40 chunks of the coarse size: one compiled shape, nothing sampled twice.
        assert [n for _, n, _ in threads] == [500] * 40
        assert len(panel._current.accel) == 20_000
        assert [first for _, _, first in threads] == list(range(0, 20_000, 500))  # one seed's stream, in order
        assert all(name == "nearlimits-envelope" for name, _, _ in threads)
        assert panel.last_timings["coarse"] <= panel.last_timings["full"]
        assert "20,000 samples" in panel.status.content and " s after the request" in panel.status.content
        assert wait_for_panel(lambda: panel.plot_updates >= 1)
    finally:
        panel.close()
        panel.join()


def test_slider_storm_is_debounced_to_the_last_value(viser_server):
    seen = []

    def recording(*a, **k):
        seen.append((k["mu"], k["n_samples"]))
        return fake_sampler(*a, **k)

    panel = EnvelopePanel(
        viser_server.gui, viser_server.scene, envelopes(recording), coarse_samples=500, root="/test_env_b"
    )
    try:
        assert wait_for_panel(lambda: "full" in panel.last_timings)
        seen.clear()
        for mu in np.linspace(1.0, 0.3, 15):  # a drag: 15 events in ~0.1 s
            panel.mu.value = float(round(mu, 2))
            panel.request()
            time.sleep(0.005)
        assert wait_for_panel(
            lambda: (
                panel._current is not None
                and abs(panel._current.query.mu - 0.3) < 1e-9
                and panel._current.query.n_samples == 20_000
            )
        )
        assert {m for m, _ in seen} == {0.3}
    finally:
        panel.close()
        panel.join()


def test_two_panels_keep_their_own_state(viser_server):
    envs = envelopes()
    a = EnvelopePanel(viser_server.gui, viser_server.scene, envs, coarse_samples=500, root="/test_env_c")
    b = EnvelopePanel(viser_server.gui, viser_server.scene, envs, coarse_samples=500, root="/test_env_d")
    try:
        a.vx.value = 35.0
        a.request()
        assert wait_for_panel(
            lambda: a._current is not None and a._current.query.vx_mps == 35.0 and a._current.query.n_samples == 20_000
        )
        assert wait_for_panel(lambda: b._current is not None and b._current.query.n_samples == 20_000)
        assert b._current.query.vx_mps == 20.0 and b.vx.value == 20.0
    finally:
        a.close()
        b.close()
        a.join()
        b.join()


def test_colour_change_right_after_a_slider_move_still_samples(viser_server):
    panel = EnvelopePanel(viser_server.gui, viser_server.scene, envelopes(), coarse_samples=500, root="/test_env_e")
    try:
        assert wait_for_panel(lambda: "full" in panel.last_timings)
        panel.vx.value = 30.0
        panel.request()
        panel.color.value = "density"
        panel.request(recolour_only=True)  # within the debounce window
        assert wait_for_panel(lambda: panel._current.query.vx_mps == 30.0 and panel._current.query.n_samples == 20_000)
        assert "density" in panel.legend.content
    finally:
        panel.close()
        panel.join()


def test_idle_panel_threads_block_without_waking(viser_server):
    panel = EnvelopePanel(viser_server.gui, viser_server.scene, envelopes(), coarse_samples=500, root="/test_env_f")
    try:
        assert wait_for_panel(lambda: "full" in panel.last_timings and panel.plot_updates >= 1)
        time.sleep(0.3)  # let the plotter finish its last image
        woke, drawn = panel.wakeups, panel.updates
        time.sleep(2.0)
        # An idle tab: neither its sampling worker nor its plotter woke once in 2 s (no polling).
        assert panel.wakeups == woke and panel.updates == drawn
        panel.mu.value = 0.5
        panel.request()
        assert wait_for_panel(lambda: panel._current.query.mu == 0.5 and panel._current.query.n_samples == 20_000)
        assert panel.wakeups > woke  # and a request does wake it
    finally:
        panel.close()
        panel.join()
    assert not panel._thread.is_alive() and not panel._plot_thread.is_alive()


def test_orange_solid_is_drawn_at_the_chosen_friction(viser_server):
    panel = EnvelopePanel(viser_server.gui, viser_server.scene, envelopes(), coarse_samples=500, root="/test_env_g")
    try:
        assert wait_for_panel(lambda: panel._current is not None and panel._current.query.n_samples == 20_000)
        full = panel.view.approx_vertices
        panel.mu.value = 0.5
        panel.request()
        assert wait_for_panel(lambda: panel._current.query.mu == 0.5 and panel._current.query.n_samples == 20_000)
        half = panel.view.approx_vertices
        # The one friction rule (at_friction) scales every bound by mu: the solid's extent halves
        # along a_X, a_Y and a_psi.
        np.testing.assert_allclose(np.ptp(half, axis=0), 0.5 * np.ptp(full, axis=0), rtol=1e-6)
        assert abs(np.abs(half[:, 1]).max() - 0.5 * np.abs(full[:, 1]).max()) < 1e-6
        assert "scaled to mu = 0.5" in panel.legend.content
    finally:
        panel.close()
        panel.join()


def test_uploaded_vehicles_are_offered_in_the_envelope_dropdown(tmp_path):
    import json

    from nearlimits.services import Runtime
    from nearlimits.web.viewer_app import ViewerApp

    runtime = Runtime.create(tmp_path, sampler=fake_sampler)
    entry, heavy = runtime.vehicles.add_vehicle(json.dumps({"mass_kg": 2400.0}).encode(), "heavy berline.json")
    app = ViewerApp(runtime, port=0)
    try:
        choices = app.vehicle_choices()
        label = f"heavy berline ({entry.id})"
        assert list(choices)[:2] == ["berline", "bmw_320i"] and choices[label] == entry.id
        # The panel's lookup resolves the label to the stored vehicle, so its query samples that car.
        assert app._vehicle(choices[label]) == heavy and heavy.mass_kg == 2400.0
        assert app._vehicle(choices["berline"]) == berline()
    finally:
        app.stop()
