"""Circuit replay: the 2DI planner and the kinematic bicycle driving Spielberg side by side.

Runs a short closed loop for each planner (nearlimits.core.closed_loop.drive, the 9-DoF plant
following each planner's plans), then replays both in real time on the track: the cars as
body-shaped boxes, the plan in force as a thick line, the driven path coloured by speed, the
obstacle as a yellow cylinder, and speed and lateral-acceleration plots. Play/pause, scrub, change
playback speed, or press "Drive (closed loop)" to compute new runs from the page.

    .venv/bin/python examples/02_circuit_replay.py [--seconds 20] [--track Monza] [--port 8080]

Choose "Circuit" in the View dropdown. Ctrl-C stops it.
"""

from __future__ import annotations

import argparse
import time

from nearlimits.core.closed_loop import drive
from nearlimits.core.planners.base import Obstacle
from nearlimits.server.io import load_track
from nearlimits.web import ViewerApp


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated time per planner, s")
    parser.add_argument("--track", default=None, help="shipped circuit name or TUM CSV path (default Spielberg)")
    parser.add_argument("--port", type=int, default=8080)
    args = parser.parse_args()
    track = load_track(args.track)
    viewer = ViewerApp(host="127.0.0.1", port=args.port, track_loader=load_track)
    obstacle = Obstacle(s_m=180.0, n_m=0.5, radius_m=1.0)
    for planner, label in (("2di", "2DI"), ("kinematic", "kinematic")):
        t0 = time.perf_counter()
        result = drive(track, planner=planner, max_time_s=args.seconds, obstacles=(obstacle,))
        print(f"{label}: {args.seconds:g} s driven in {time.perf_counter() - t0:.1f} s of compute")
        viewer.replays.add(f"{label}, {track.name}", result.replay)
    print(f"circuit view: http://127.0.0.1:{viewer.port}  (View -> Circuit)")
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        viewer.stop()


if __name__ == "__main__":
    main()
