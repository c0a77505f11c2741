"""Drive metrics on scripted runs (no plant, no planner solve): the car's states are written down, so
each metric has a known answer.

- ``qss_lap_time_s`` is the QSS lap of the planner's viability race line when it has one, else the
  minimum-curvature line's at full limits; on a ring that line hugs the outer edge and its QSS
  lap is 2 pi R / sqrt(a_lat R) with a_lat the approximation's steady lateral limit, and friction
  mu lengthens it by 1 / sqrt(mu);
- ``lap_time_gap`` = the flying lap (the last of two or more, else the first) / QSS - 1;
- a car crossing the bridge of a figure-eight on its own level has no track violation and a
  continuous distance along the run: arc lengths follow the car, not the nearest centreline sample.

Cost: about 5 s (two small QPs).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from nearlimits.core.approximation import paper_approximation
from nearlimits.core.drive_loop import DriveConfig, LoopState, Recording
from nearlimits.core.drive_metrics import continued_arc_length, drive_metrics, track_violations
from nearlimits.core.model import IPSI, IVX, IX, IY, STATE_SIZE
from nearlimits.core.raceline import line_half_width, min_curvature_line
from nearlimits.core.speed_profile import grip_limits
from nearlimits.core.track import Track
from nearlimits.core.tracking import TrackingGains
from nearlimits.core.vehicle import berline

CHECK_DT_S = 0.01


class Stub:
    """A planner that never plans (the run is scripted); ``viability_line``: its race line or None."""

    name = "scripted"

    def __init__(self, viability_line=None):
        self.viability_line = viability_line


def ring(radius_m=60.0, width_m=5.0, n=240):
    t = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    x, y = radius_m * np.cos(t), radius_m * np.sin(t)
    return Track.from_arrays(x, y, np.full(n, width_m), np.full(n, width_m), name="ring", smoothing_m=0.0)


def figure_eight(width_m=4.0):
    t = np.linspace(0, 2 * np.pi, 300, endpoint=False)
    x, y = 200 * np.sin(t), 100 * np.sin(2 * t)
    return Track.from_arrays(x, y, np.full_like(x, width_m), np.full_like(x, width_m), name="eight")


def scripted_run(track, planner, speed_mps, n_m, laps=1, lap_marks_s=None, mu=1.0, s0_m=0.0):
    """A car at constant speed and lateral offset n_m (m), parallel to the centreline, for ``laps``
    laps from s0_m; ``lap_marks_s``: the lap times the loop would have noted (default: exact)."""
    L = track.length_m
    duration = laps * L / speed_mps
    t = CHECK_DT_S * np.arange(1, int(duration / CHECK_DT_S) + 1)
    s = (s0_m + speed_mps * t) % L
    X, Y = track.from_frenet(s, np.full_like(s, n_m))
    C = np.zeros((len(t), STATE_SIZE))
    C[:, IX], C[:, IY], C[:, IPSI], C[:, IVX] = X, Y, track.heading(s), speed_mps
    rec = Recording(C[::2].copy(), np.zeros((len(C[::2]), 3)), t[::2].copy(), C, np.zeros(len(t)))
    config = DriveConfig(
        track=track, vehicle=berline(), planner=planner, planner_name="scripted", laps=laps, distance_m=None,
        goal_m=laps * L, start_s_m=s0_m, start_speed_mps=speed_mps, mu=mu, max_time_s=1e5, replan_hz=10.0,
        n_steps=100, replay_every=20, obstacles=(), gains=TrackingGains(), wait_for_planner=True, k_us=0.0,
        brake_cap_mps2=7.0, drive_cap_mps2=4.0,
    )  # fmt: skip
    marks = tuple(lap_marks_s) if lap_marks_s is not None else tuple(L * (k + 1) / speed_mps for k in range(laps))
    state = LoopState(
        plant=C[-1].copy(), integral=0.0, t_s=float(t[-1]), distance_m=laps * L, lap_marks_s=marks,
        finish_t_s=marks[-1] if marks else None, end_reason="completed" if marks else "max_time",
    )  # fmt: skip
    return drive_metrics(config, state, rec, wall_s=1.0)


def steady_lateral_limit(approx) -> float:
    """Largest |a_y| with a_x = a_psi = 0 inside the approximation, from its numbers, m/s^2."""
    rows = zip(approx.A, approx.b, strict=True)
    return min([approx.beta_mps2] + [bi / abs(row[1]) for row, bi in rows if row[1] != 0.0])


def test_qss_lap_is_the_planner_s_race_line_and_the_gap_uses_the_flying_lap():
    track, car = ring(), berline()
    line = min_curvature_line(track, car, grip_limits(paper_approximation(), car, 0.9))
    # two laps: the first slower (rolling start), the flying lap 4 % over the line's QSS lap
    first, flying = 1.2 * line.lap_time_s, 1.04 * line.lap_time_s
    m = scripted_run(track, Stub(line), 15.0, 0.0, laps=2, lap_marks_s=(first, first + flying))
    assert m["lap_times_s"] == pytest.approx([first, flying])
    assert m["qss_lap_time_s"] == line.lap_time_s and "viability line" in m["qss_line"]
    assert m["flying_lap_time_s"] == pytest.approx(flying)
    assert m["lap_time_gap"] == pytest.approx(0.04, abs=1e-12)
    # one lap: the gap is the first lap's
    m1 = scripted_run(track, Stub(line), 15.0, 0.0, laps=1, lap_marks_s=(first,))
    assert m1["lap_time_gap"] == pytest.approx(0.2, abs=1e-12)


def test_without_a_planner_line_the_qss_lap_is_the_min_curvature_line_at_full_limits():
    track, car, approx = ring(), berline(), paper_approximation()
    r_line = 60.0 + 5.0 - line_half_width(car)  # the line hugs the outer edge of a ring
    a_lat = steady_lateral_limit(approx)
    laps = {}
    for mu in (1.0, 0.6):
        m = scripted_run(track, Stub(None), 15.0, 0.0, mu=mu)
        assert "minimum-curvature line at full limits" in m["qss_line"]
        laps[mu] = m["qss_lap_time_s"]
        assert m["lap_time_gap"] == pytest.approx(m["lap_time_s"] / laps[mu] - 1.0, abs=1e-12)
    assert laps[1.0] == pytest.approx(2 * math.pi * r_line / math.sqrt(a_lat * r_line), rel=2e-3)
    assert laps[0.6] / laps[1.0] == pytest.approx(1.0 / math.sqrt(0.6), rel=1e-3)


def test_a_car_crossing_the_bridge_of_a_figure_eight_has_no_violation():
    track = figure_eight(width_m=4.0)
    car = berline()
    n_m = 2.6  # footprint corners at 2.6 + 0.91 = 3.51 m: inside the 4 m half width on its own level
    m = scripted_run(track, Stub(None), 20.0, n_m, s0_m=track.length_m - 100.0)  # the bridge at s = 0 and L/2
    assert m["track_violations"] == 0 and m["max_track_violation_m"] == 0.0
    # the distance along the run grows steadily through both passes of the bridge
    s_run = np.asarray(m["speed_profile"]["s_m"])
    assert np.all(np.diff(s_run) > 0.0) and s_run[-1] == pytest.approx(track.length_m, abs=1.0)
    # the case is a real one: from the nearest centreline sample the crossing level is taken for
    # the car's own and its corners stick out of it
    C = np.zeros((2001, STATE_SIZE))
    s = np.linspace(-10.0, 10.0, 2001) % track.length_m
    C[:, IX], C[:, IY] = track.from_frenet(s, np.full_like(s, n_m))
    C[:, IPSI] = track.heading(s)
    assert track_violations(car, track, C)[0] >= 1
    s_cont = continued_arc_length(track, C[:, IX], C[:, IY], float(s[0]))
    assert track_violations(car, track, C, s_cont)[0] == 0


def test_a_run_without_a_lap_has_no_gap():
    track = ring()
    m = scripted_run(track, Stub(None), 15.0, 0.0, laps=1, lap_marks_s=())
    assert m["lap_times_s"] == [] and m["flying_lap_time_s"] is None and m["lap_time_gap"] is None
    assert m["qss_lap_time_s"] is None and "no lap completed" in m["qss_line"]
