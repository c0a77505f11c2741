"""Circuit view: a replay is read back as the motion it logs (a circle at v gives a_y = v^2/R),
the car is posed on its path with its heading, trails are coloured by speed, and the panel's
clock, scrubbing and side-by-side replays work without a browser.

Cost: about 5 s (one in-process viser server on a free port, synthetic replays).
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from _web_fakes import CircleTrack, circle_replay, wait_until

from nearlimits.core import ParameterError
from nearlimits.web import _scene
from nearlimits.web.circuit_view import CircuitPanel
from nearlimits.web.replays import ReplayData, ReplayStore, speed_trail, track_surface, yaw_quaternion

R, V = 50.0, 15.0


@pytest.fixture(scope="module")
def replay():
    return ReplayData.from_dict(circle_replay(R, V), "circle")


def test_lateral_acceleration_of_a_circle_is_v_squared_over_r(replay):
    assert np.median(replay.ay_mps2) == pytest.approx(V**2 / R, rel=1e-6)
    # Without vy / yaw_rate in the log, curvature x speed^2 gives the same answer.
    d = circle_replay(R, V)
    del d["vy"], d["yaw_rate"]
    assert np.median(ReplayData.from_dict(d).ay_mps2) == pytest.approx(V**2 / R, rel=1e-3)


def test_pose_interpolates_on_the_path_with_its_heading(replay):
    for t in (0.0, 3.33, 7.1, replay.duration_s, replay.duration_s + 5.0):
        x, y, psi, vx = replay.pose(t)
        assert math.hypot(x, y - R) == pytest.approx(R, rel=2e-3)  # on the circle
        tt = min(t, replay.duration_s)
        assert psi == pytest.approx(V / R * tt, abs=1e-9)
        assert vx == pytest.approx(V)


def test_yaw_quaternion_turns_the_body_x_axis_to_the_heading():
    for psi in (0.0, 0.7, -2.0, 3.0):
        w, x, y, z = yaw_quaternion(psi)
        # Rotate (1, 0, 0) by the quaternion.
        rx = 1 - 2 * (y * y + z * z)
        ry = 2 * (x * y + w * z)
        assert (rx, ry) == pytest.approx((math.cos(psi), math.sin(psi)), abs=1e-12)


def test_plan_in_force_is_the_latest_started(replay):
    assert replay.plan_index(0.0) == 0
    assert replay.plan_index(0.49) == 0
    assert replay.plan_index(0.5) == 1
    assert replay.plans[replay.plan_index(7.3)][0] == pytest.approx(7.0)


def test_trail_stops_at_the_car_and_is_coloured_by_speed():
    d = circle_replay(R, V)
    d["vx"] = list(np.linspace(5.0, 30.0, len(d["t_s"])))
    rp = ReplayData.from_dict(d)
    seg, col = speed_trail(rp, 5.0, vmax_mps=30.0)
    assert seg[-1, 1, 0] == pytest.approx(rp.x_m[rp.index(5.0)], abs=1e-4)
    assert len(seg) == rp.index(5.0)
    slow, fast = col[0, 0], col[-1, 1]
    assert tuple(slow) == tuple(_scene.colormap(np.array([rp.vx_mps[0]]), 0.0, 30.0)[0])
    assert fast[1] > slow[1]  # viridis: faster is greener/yellower


def test_obstacles_from_the_log_and_from_frenet():
    rp = ReplayData.from_dict(circle_replay(R, V))
    assert rp.obstacles == ((0.0, 2 * R, 1.5),)

    class Line:
        def from_frenet(self, s, n):
            return np.asarray(s), np.asarray(n)

    d = circle_replay(R, V)
    d["obstacles"] = [{"s_m": 12.0, "n_m": -2.0, "radius_m": 0.8}]
    assert ReplayData.from_dict(d, track=Line()).obstacles == ((12.0, -2.0, 0.8),)
    with pytest.raises(ParameterError, match=r"obstacles\[0\]"):
        ReplayData.from_dict(d)


@pytest.mark.parametrize(
    "mutate, field",
    [
        (lambda d: d.pop("psi"), "replay.psi"),
        (lambda d: d.__setitem__("t_s", d["t_s"][::-1]), "replay.t_s"),
        (lambda d: d.__setitem__("X", d["X"][:-3]), "replay.X"),
        (lambda d: d.__setitem__("vx", [float("nan")] * len(d["vx"])), "replay.vx"),
        (lambda d: d.__setitem__("plans", [{"X": [0, 1]}]), r"replay.plans\[0\]"),
    ],
)
def test_malformed_replays_name_the_field(mutate, field):
    d = circle_replay(R, V)
    mutate(d)
    with pytest.raises(ParameterError, match=field):
        ReplayData.from_dict(d)


def test_track_surface_spans_the_edges():
    tr = CircleTrack(R, 5.0, k=120)
    v, f = track_surface(tr)
    assert len(f) == 2 * 120 and f.max() == len(v) - 1
    radius = np.hypot(v[:, 0], v[:, 1] - R)
    assert radius.min() == pytest.approx(R - 5.0) and radius.max() == pytest.approx(R + 5.0)


def test_panel_plays_scrubs_and_shows_two_cars(viser_server):
    track = CircleTrack(R)
    store = ReplayStore(track_loader=lambda name: track)
    store.add("2DI", circle_replay(R, V, planner="2di"))
    store.add("kinematic", circle_replay(R, 12.0, planner="kinematic"))
    panel = CircuitPanel(viser_server.gui, viser_server.scene, store, visible=True, root="/test_circuit")
    try:
        assert len(panel._replays) == 2 and len(panel.view.cars) == 2  # side by side by default
        t0 = panel._t
        assert wait_until(lambda: panel._t > t0 + 0.3)  # the clock runs at real time
        panel.play.value = False
        time.sleep(0.1)
        frozen = panel._t
        time.sleep(0.3)
        assert panel._t == frozen  # paused
        panel.time.value = 10.0  # scrub, as the slider would
        assert wait_until(lambda: abs(panel._t - 10.0) < 1e-9)
        x, y, psi, _ = store.get("kinematic").pose(10.0)
        assert tuple(panel.view.cars[1].position[:2]) == pytest.approx((x, y), abs=1e-4)
        assert tuple(panel.view.cars[1].wxyz) == pytest.approx(yaw_quaternion(psi), abs=1e-6)
        panel.replay_b.value = "(none)"
        assert wait_until(lambda: len(panel.view.cars) == 1)
    finally:
        panel.close()
        panel.join()
