"""Replay file: show a saved closed-loop replay (JSON) in the circuit view.

``nearlimits drive --out run.json`` writes the replay log next to it as run.replay.json (the
API's drive job returns the same ``replay`` object); this plays one or two such files side by side.

    .venv/bin/python examples/03_replay_file.py run.replay.json [other.replay.json]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

from nearlimits.services import Runtime
from nearlimits.storage import read_json
from nearlimits.web import ViewerApp


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("files", nargs="+", type=Path)
    parser.add_argument("--port", type=int, default=8080)
    args = parser.parse_args()
    runtime = Runtime.create()
    viewer = ViewerApp(runtime, host="127.0.0.1", port=args.port)  # finds each replay's track by name
    for path in args.files[:2]:
        data = read_json(path, "replay")
        runtime.replays.add(path.stem, data.get("replay", data))
    print(f"circuit view: http://127.0.0.1:{viewer.port}  (View -> Circuit)")
    try:
        while True:
            time.sleep(1.0)
    except KeyboardInterrupt:
        viewer.stop()


if __name__ == "__main__":
    main()
