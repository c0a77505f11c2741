"""The race line and checked trajectories in the circuit view, and the g-g plot of a lap.

- A race line finished on the Runtime (services.racelines) is drawn by every circuit panel as one
  closed path, its colour the QSS speed: the slowest point purple, the fastest yellow; the toggle
  removes it.
- A checked trajectory (services.checks) is drawn coloured by usage, the pieces over 100 % raised
  in red and labelled with their arc length.
- The panel's race-line button computes the chosen (uploaded) circuit's line as a Runtime job and
  draws it when it finishes.
- The g-g plot counts a lap's points inside and outside the approximation: a car circling R = 50 m
  at 15 m/s asks a_y = v^2/R = 4.5 m/s^2 (inside, 46 % of the friction circle at mu = 1), at 25 m/s
  12.5 m/s^2 (outside the paper's 9 m/s^2); the figure is written as a PNG, and the panel draws the
  same plot for its replay.

Cost: about 10 s (an in-process viser server, one small QP).
"""

from __future__ import annotations

import numpy as np
import pytest
from _web_fakes import CircleTrack, circle_replay, wait_until
from test_api_checks import braking_straight_csv

from nearlimits.core.approximation import paper_approximation
from nearlimits.core.track import Track
from nearlimits.core.vehicle import GRAVITY_MPS2, berline
from nearlimits.services import Runtime, WorkContext, checks, racelines
from nearlimits.web import _scene
from nearlimits.web.circuit_view import CircuitPanel
from nearlimits.web.drive_figures import GGPoints, gg_figure, lap_window
from nearlimits.web.replays import ReplayStore


def egg():
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    x, y = 150 * np.cos(t), 80 * np.sin(t) * (1 + 0.3 * np.cos(2 * t))
    return Track.from_arrays(x, y, np.full(400, 5.0), np.full(400, 5.0), name="egg")


def test_the_circuit_panel_draws_race_lines_and_checks_of_the_runtime(viser_server):
    runtime = Runtime.create()
    store = ReplayStore(track_loader=lambda name: CircleTrack(50.0))
    store.add("circle", circle_replay(50.0, 15.0))
    panel = CircuitPanel(viser_server.gui, viser_server.scene, store, runtime=runtime, root="/test_rl")
    try:
        track = egg()
        inputs = racelines.RaceLineInputs(track, berline(), paper_approximation(), "mincurv", 0.9)
        result = racelines.compute(inputs, WorkContext())
        runtime.racelines.add(racelines.entry_name(result), "raceline", result, track, "job1")
        assert wait_until(lambda: "line" in panel.view.overlay)
        node = panel.view.overlay["line"]
        v = np.asarray(result["points"]["v_mps"])
        assert node.points.shape == (len(v), 2, 3)  # one closed path through every point of the line
        assert np.array_equal(node.colors[int(np.argmin(v)), 0], _scene.colormap(np.array([0.0]), 0.0, 1.0)[0])
        assert np.array_equal(node.colors[int(np.argmax(v)), 0], _scene.colormap(np.array([1.0]), 0.0, 1.0)[0])
        assert "QSS lap" in panel.overlay.legend.content
        panel.overlay.show.value = False
        assert wait_until(lambda: "line" not in panel.view.overlay)
        panel.overlay.show.value = True

        # a checked trajectory: usage colours and the infeasible piece marked at its arc length
        ci = checks.CheckInputs(braking_straight_csv(12.0), berline(), paper_approximation(), "s.csv", simulate=False)
        rep = checks.check(ci, WorkContext())
        runtime.racelines.add(checks.entry_name(rep), "check", rep, None, "job2")
        assert wait_until(lambda: "over" in panel.view.overlay)
        usage = np.asarray(rep["points"]["usage"])
        over = usage > 1.0
        assert len(panel.view.overlay["over"].points) == int(np.sum(over[:-1] & over[1:]))
        (seg,) = rep["segments"]
        assert panel.view.overlay["label0"].text.startswith(f"s = {seg['peak_s_m']:.0f} m")
        assert "1 piece(s) over 100 %" in panel.overlay.legend.content

        # the g-g plot of the replay, in the panel's plot area: a_y = 4.5 m/s^2, all inside
        assert panel.overlay.gg_summary["outside"] == 0 and panel.overlay.gg_summary["points"] > 100
    finally:
        panel.close()
        panel.join()
    assert panel.overlay._registered not in runtime.racelines.listeners


@pytest.mark.parametrize(("speed_mps", "inside"), [(15.0, True), (25.0, False)])
def test_gg_counts_a_lap_s_points_inside_and_outside_the_approximation(tmp_path, speed_mps, inside):
    approx, car, R = paper_approximation(), berline(), 50.0
    replay = circle_replay(R, speed_mps, duration_s=20.0)
    pts = GGPoints.from_replay(replay, approx, car, 1.0)
    assert np.allclose(pts.ay_mps2, speed_mps**2 / R, rtol=1e-9) and np.allclose(pts.ax_mps2, 0.0, atol=1e-9)
    s = pts.summary()
    assert s["points"] == len(replay["t_s"])
    assert (s["inside"], s["outside"]) == ((s["points"], 0) if inside else (0, s["points"]))
    assert s["friction_usage_mean"] == pytest.approx(speed_mps**2 / R / GRAVITY_MPS2, rel=1e-9)
    # on wet roads (mu 0.5) the 15 m/s circle leaves the scaled approximation (4.5 m/s^2)
    assert GGPoints.from_replay(replay, approx, car, 0.5).summary()["outside"] == s["points"]
    path, summary = gg_figure(pts, approx, tmp_path / "fig_gg.png")
    assert path.stat().st_size > 10_000 and summary == s


def test_the_g_g_lap_window_is_the_flying_lap():
    assert lap_window({"lap_times_s": []}) is None
    assert lap_window({"lap_times_s": [60.0]}) == (0.0, 60.0)
    assert lap_window({"lap_times_s": [60.0, 55.0, 54.0]}) == (115.0, 169.0)


def test_the_race_line_button_computes_the_chosen_track_s_line_as_a_job(viser_server, tmp_path):
    runtime = Runtime.create(tmp_path)
    t = np.linspace(0, 2 * np.pi, 400, endpoint=False)
    x, y = 150 * np.cos(t), 80 * np.sin(t) * (1 + 0.3 * np.cos(2 * t))
    rows = "".join(f"{a:.6f},{b:.6f},5.0,5.0\n" for a, b in zip(x, y, strict=True))
    track_id, _ = runtime.tracks.add("# x_m,y_m,w_tr_right_m,w_tr_left_m\n" + rows, "egg")
    store = ReplayStore(runtime.replays, track_loader=runtime.tracks.resolve)
    panel = CircuitPanel(viser_server.gui, viser_server.scene, store, runtime=runtime, root="/test_rl_button")
    try:
        panel.track.value = next(label for label in panel.track.options if track_id in label)
        job = panel.overlay.compute()
        assert job is not None and job.kind == "raceline"
        assert wait_until(lambda: "line" in panel.view.overlay, 60.0), job.error
        entry = panel.overlay.selected()
        assert entry.job_id == job.id and entry.result["track_id"] == track_id
        assert entry.result["lap_time_s"] < entry.result["centreline_lap_time_s"]  # a race line, not the centre
        assert [j.id for j in runtime.jobs.list()] == [job.id]  # a job of the Runtime (GET /api/jobs lists it)
    finally:
        panel.close()
        panel.join()
        runtime.close()
