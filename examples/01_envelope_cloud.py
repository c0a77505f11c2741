"""Envelope cloud: the (a_X, a_Y, a_psi) accelerations the 9-DoF car reaches in 0.1 s.

Runs the viser viewer on its own (no FastAPI). Open the printed URL, move the v_x, v_y, mu and
sample-count sliders: a coarse cloud (2,000 samples) appears first, then the full one; the panel
says how long each took. The orange solid is the paper's convex approximation at that v_x (the
ellipse cylinder cut by the a_X bounds and the (a_Y, a_psi) polytope), the grey wireframe the
sampled cloud's hull; the three 2D projections are plotted below the controls.

    .venv/bin/python examples/01_envelope_cloud.py [--port 8080]

Every browser tab keeps its own sliders. Ctrl-C stops it.
"""

from __future__ import annotations

import argparse
import time

from nearlimits.services import Runtime
from nearlimits.web import ViewerApp


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--port", type=int, default=8080, help="port asked of viser (it moves up when taken)")
    args = parser.parse_args()
    viewer = ViewerApp(Runtime.create(), host="127.0.0.1", port=args.port)  # no data folder: nothing on disk
    viewer.warm_up()  # compile the sampler for the default condition before the first tab asks
    note = f" (port {args.port} was taken)" if viewer.moved else ""
    print(f"envelope view: http://127.0.0.1:{viewer.port}{note}")
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        viewer.stop()


if __name__ == "__main__":
    main()
