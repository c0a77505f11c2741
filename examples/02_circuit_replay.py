"""Circuit replay: the 2DI planner and the kinematic bicycle driving Spielberg side by side.

Runs a short closed loop for each planner as jobs of a services.Runtime (the 9-DoF plant following
each planner's plans; the same compare job as POST /api/jobs/compare), then replays both in real
time on the track: the cars as
body-shaped boxes, the plan in force as a thick line, the driven path coloured by speed, the
obstacle as a yellow cylinder, and speed and lateral-acceleration plots. Play/pause, scrub, change
playback speed, or press "Drive (closed loop)" to compute new runs from the page.

    .venv/bin/python examples/02_circuit_replay.py [--seconds 20] [--track Monza] [--port 8080]

Choose "Circuit" in the View dropdown. Ctrl-C stops it.
"""

from __future__ import annotations

import argparse
import time

from nearlimits.core.planners import Obstacle
from nearlimits.services import DriveInputs, Runtime
from nearlimits.storage import load_track
from nearlimits.web import ViewerApp


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20.0, help="simulated time per planner, s")
    parser.add_argument("--track", default=None, help="shipped circuit name or TUM CSV path (default Spielberg)")
    parser.add_argument("--port", type=int, default=8080)
    args = parser.parse_args()
    track = load_track(args.track)
    runtime = Runtime.create()
    viewer = ViewerApp(runtime, host="127.0.0.1", port=args.port)
    obstacle = Obstacle(s_m=180.0, n_m=0.5, radius_m=1.0)
    t0 = time.perf_counter()
    job = runtime.submit_compare(DriveInputs(track, max_time_s=args.seconds, obstacles=(obstacle,)))
    while job.status in ("queued", "running"):
        time.sleep(0.5)
    if job.status != "succeeded":
        raise SystemExit(f"compare job {job.status}: {job.error}")
    # The job's replays are in the runtime's registry, so the viewer already lists them.
    print(
        f"both planners: {args.seconds:g} s driven each in {time.perf_counter() - t0:.1f} s of compute: "
        + ", ".join(e.name for e in runtime.replays.for_job(job.id))
    )
    print(f"circuit view: http://127.0.0.1:{viewer.port}  (View -> Circuit)")
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        viewer.stop()
        runtime.close()


if __name__ == "__main__":
    main()
