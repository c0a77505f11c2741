"""The viser application: one server, and for every browser tab its own controls and scene.

Everything a tab sees lives in ``client.gui`` / ``client.scene`` (built in on_client_connect), so
two tabs keep their own slider state and their own cloud or replay. What is shared across tabs,
and with the API, is the :class:`~nearlimits.services.Runtime` handed in: its envelope cache, its
job manager (the Drive button), its track store and its replay registry.
"""

from __future__ import annotations

import logging
import threading
from typing import Any

import numpy as np

from nearlimits.core import PRESETS, preset
from nearlimits.core.envelope import compile_key, substep_speeds
from nearlimits.services import COARSE_SAMPLES, DEFAULT_SAMPLES, EnvelopeQuery, Runtime

from .circuit_view import CircuitPanel
from .envelope_view import VX_SLIDER_MPS, EnvelopePanel
from .replays import ReplayStore

log = logging.getLogger("nearlimits.viewer")

VIEWS = ("Envelope", "Circuit")


class ViewerApp:
    """A running viser server with the envelope and circuit views.

    ``port`` is the port viser actually bound: viser silently tries the next port when the one
    asked for is taken, so compare it with ``requested_port`` (``moved``).
    """

    def __init__(
        self,
        runtime: Runtime,
        host: str = "127.0.0.1",
        port: int = 8080,
        *,
        vehicles: tuple[str, ...] | None = None,
        coarse_samples: int = COARSE_SAMPLES,
        label: str = "nearlimits",
    ):
        import viser  # heavy and optional: only when a viewer starts

        self.runtime = runtime
        self.vehicles = vehicles if vehicles is not None else tuple(PRESETS)
        self.replays = ReplayStore(runtime.replays, track_loader=self._track)
        self.coarse_samples = coarse_samples
        self.requested_port = int(port)
        self.server = viser.ViserServer(host=host, port=port, label=label, verbose=False)
        self.host = host
        self.port = int(self.server.get_port())
        self.moved = self.requested_port not in (0, self.port)
        if self.moved:
            log.warning("viser port %d was taken; the 3D viewer listens on %d instead", self.requested_port, self.port)
        self.sessions: dict[int, dict[str, Any]] = {}
        self._warmup: threading.Thread | None = None
        self._stopping = threading.Event()
        self._lock = threading.Lock()
        self.server.on_client_connect(self._connect)
        self.server.on_client_disconnect(self._disconnect)

    def _track(self, name: str | None):
        """The Track a replay names (a shipped name, an id or a file), through the runtime's store."""
        return self.runtime.tracks.resolve(name)

    def vehicle_choices(self) -> dict[str, str]:
        """Dropdown label -> vehicle id: the offered presets, then the runtime store's uploaded
        vehicles (labelled 'name (id)'), as they are when a tab opens."""
        choices = {name: name for name in self.vehicles}
        store = getattr(self.runtime, "vehicles", None)
        if store is not None:
            for entry in store.entries("vehicle"):
                if entry.source != "preset":
                    choices[f"{entry.name} ({entry.id})"] = entry.id
        return choices

    def _vehicle(self, vehicle_id: str):
        """The VehicleParams of a preset name or an uploaded vehicle's id (through the store)."""
        store = getattr(self.runtime, "vehicles", None)
        return preset(vehicle_id) if store is None or vehicle_id in PRESETS else store.vehicle(vehicle_id)

    def warm_up(self, vehicle: str | None = None, vx_mps: float = 20.0) -> threading.Thread:
        """In the background, compile every program a slider move can ask for, so that no move
        compiles: one chunk at a speed of each sub-step count over the v_x slider's range (1, 2
        and 4 sub-steps for the berline), for each vehicle offered (or ``vehicle``), then the
        default condition in full. With the persistent cache a later start only loads them."""
        names = (vehicle,) if vehicle else self.vehicles
        lo, hi, step = VX_SLIDER_MPS
        speeds = np.arange(lo, hi + 0.5 * step, step)
        chunk = self.coarse_samples

        def run() -> None:
            warmed: set[tuple] = set()
            try:
                for name in names:
                    car = preset(name)
                    for substeps, v in substep_speeds(car, speeds).items():
                        # A program depends on the car's structure and sub-steps only: another car
                        # of the same structure already compiled it.
                        key = (compile_key(car), substeps)
                        if self._stopping.is_set():
                            return
                        if key not in warmed:
                            warmed.add(key)
                            self.runtime.envelopes.get(EnvelopeQuery(car, v, 0.0, 1.0, chunk))
                if self._stopping.is_set():
                    return
                query = EnvelopeQuery(preset(names[0]), vx_mps, 0.0, 1.0, DEFAULT_SAMPLES)
                self.runtime.envelopes.progressive(query, chunk)
            except Exception as exc:  # noqa: BLE001 - a warm-up failure must not stop the server
                log.warning("envelope warm-up failed: %s", exc)

        t = threading.Thread(target=run, name="nearlimits-warmup", daemon=True)
        t.start()
        self._warmup = t
        return t

    def _connect(self, client) -> None:
        client.scene.set_up_direction("+z")
        gui = client.gui
        gui.add_markdown("**nearlimits**: feasible accelerations of the 9-DoF car and the planners driving it.")
        view = gui.add_dropdown("View", options=VIEWS, initial_value=VIEWS[0])
        env_folder = gui.add_folder("Envelope")
        with env_folder:
            choices = self.vehicle_choices()
            envelope = EnvelopePanel(
                gui,
                client.scene,
                self.runtime.envelopes,
                tuple(choices),
                coarse_samples=self.coarse_samples,
                vehicle_lookup=lambda label: self._vehicle(choices[label]),
            )
        circ_folder = gui.add_folder("Circuit", visible=False)
        circuit = CircuitPanel(
            gui, client.scene, self.replays, visible=False, container=circ_folder, runtime=self.runtime
        )
        session = {"client": client, "view": view, "envelope": envelope, "circuit": circuit}

        def show(_event=None) -> None:
            is_env = view.value == "Envelope"
            env_folder.visible = is_env
            circ_folder.visible = not is_env
            envelope.view.set_visible(is_env)
            circuit.set_visible(not is_env)
            if is_env:
                client.camera.position = (1.5, -1.7, 1.1)
                client.camera.look_at = (-0.2, 0.0, 0.0)
            else:
                circuit.frame_camera(client.camera)

        view.on_update(show)
        show()
        with self._lock:
            self.sessions[client.client_id] = session

    def _disconnect(self, client) -> None:
        with self._lock:
            session = self.sessions.pop(client.client_id, None)
        if session is not None:
            session["envelope"].close()
            session["circuit"].close()

    def stop(self) -> None:
        with self._lock:
            sessions = list(self.sessions.values())
            self.sessions.clear()
        for s in sessions:
            s["envelope"].close()
            s["circuit"].close()
        for s in sessions:
            s["envelope"].join(5.0)
            s["circuit"].join(2.0)
        # An XLA compile cannot be interrupted, and the interpreter aborts ("exception not
        # rethrown") if it exits while one runs in a daemon thread: the warm-up stops after the
        # step under way, and that step is waited for.
        self._stopping.set()
        if self._warmup is not None:
            self._warmup.join(180.0)
        self.replays.close()
        self.server.stop()
