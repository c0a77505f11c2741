"""The envelope view: the sampled (a_X, a_Y, a_psi) cloud, its hull and the convex approximation.

Scene axes: x = a_X (m/s^2), y = a_Y (m/s^2), z = a_psi (rad/s^2), all drawn at SCENE_SCALE scene
units per data unit so the cloud spans about +-1 (viser's default camera frames that).

Per browser tab an :class:`EnvelopePanel` owns its sliders (client.gui) and its scene nodes
(client.scene); sampling runs on the panel's own worker thread, never on viser's callback
thread, so the page stays live while 2x10^4 rollouts run. A slider move is debounced, then a
coarse cloud (COARSE_SAMPLES) is drawn first and the full one replaces it; each says how long it
took. Sampling goes through the Runtime's :class:`~nearlimits.services.Envelopes` (one cache with
the API, and chunks of the same seed's stream, so the cloud is the API's for the same query).
"""

from __future__ import annotations

import os
import threading
import time
from collections.abc import Callable

import numpy as np

from nearlimits.core import VehicleParams, preset
from nearlimits.core.approximation import paper_approximation
from nearlimits.services import COARSE_SAMPLES, DEFAULT_SAMPLES, EnvelopeQuery, EnvelopeResult, Envelopes

from . import _scene
from ._scene import COLOR_MODES, point_colors
from .envelope_geometry import approximation_mesh, projection_image

SCENE_SCALE = 0.1
"""Scene units per m/s^2 (and per rad/s^2 along a_psi)."""
DEBOUNCE_S = 0.12
"""Quiet time after the last slider event before sampling starts, s."""
VX_SLIDER_MPS = (5.0, 40.0, 0.5)
"""v_x slider: min, max, step, m/s (the warm-up compiles every sub-step count this range reaches)."""
PLOT_NICE = 10
"""Nice value of the 2D-projection thread: below the sampler's priority."""
# --------------------------------------------------------------------------------------------
# Scene and per-tab panel


class EnvelopeScene:
    """The envelope's scene nodes under one root of a (client's) scene."""

    def __init__(self, scene, root: str = "/envelope"):
        self.scene = scene
        self.root = root
        self.frame = scene.add_frame(root, show_axes=False)
        _scene.add_axes(
            scene,
            f"{root}/axes",
            12.0,
            SCENE_SCALE,
            ("a_X [m/s²]", "a_Y [m/s²]", "a_ψ [rad/s²]"),
            ticks=(-10.0, -5.0, 5.0, 10.0),
        )
        self.cloud = None
        self.hull = None
        self.hull_wire = None
        self.approx = None
        self.approx_vertices: np.ndarray | None = None
        """Vertices (k, 3) of the approximation's solid last drawn, data units (for tests)."""

    def set_visible(self, visible: bool) -> None:
        self.frame.visible = visible

    def draw(
        self,
        accel: np.ndarray,
        colors: np.ndarray,
        hull_v,
        hull_f,
        approx_mesh,
        show_hull: bool,
        show_approx: bool,
        point_size: float,
    ) -> None:
        s = SCENE_SCALE
        self.cloud = self.scene.add_point_cloud(
            f"{self.root}/cloud",
            points=(accel * s).astype(np.float32),
            colors=colors,
            point_size=point_size,
            point_shape="circle",
        )
        if hull_v is not None and len(hull_f):
            edges = _scene.mesh_edges(hull_f)
            seg = (hull_v[edges] * s).astype(np.float32)
            self.hull_wire = self.scene.add_line_segments(
                f"{self.root}/hull_wire",
                points=seg,
                colors=(90, 90, 90),
                thickness=1.0,
                thickness_units="screen",
                visible=show_hull,
            )
            self.hull = self.scene.add_mesh_simple(
                f"{self.root}/hull",
                vertices=(hull_v * s).astype(np.float32),
                faces=np.asarray(hull_f, np.uint32),
                color=(160, 160, 170),
                opacity=0.12,
                side="double",
                flat_shading=True,
                cast_shadow=False,
                receive_shadow=False,
                visible=show_hull,
            )
        self.approx_vertices = None if approx_mesh is None else approx_mesh[0]
        if approx_mesh is not None:
            v, f = approx_mesh
            self.approx = self.scene.add_mesh_simple(
                f"{self.root}/approximation",
                vertices=(v * s).astype(np.float32),
                faces=f,
                color=(255, 150, 40),
                opacity=0.28,
                side="double",
                flat_shading=True,
                cast_shadow=False,
                receive_shadow=False,
                visible=show_approx,
            )
        elif self.approx is not None:
            self.approx.visible = False


def clamped(slider) -> float:
    """A slider's value as the server allows it: a browser may send any number, so it is clamped to
    the slider's range and rounded to its step here (the sample count stays a whole chunk)."""
    lo, hi, step = float(slider.min), float(slider.max), float(slider.step or 0.0)
    try:
        v = float(slider.value)
    except (TypeError, ValueError):
        v = lo
    v = min(max(v if v == v else lo, lo), hi)
    # Rounded to 1e-9: lo + k step in binary floats gives 0.30000000000000004 for mu = 0.3, which
    # would miss the API's cached query for 0.3.
    return min(round(lo + round((v - lo) / step) * step, 9), hi) if step > 0 else v


class EnvelopePanel:
    """One tab's envelope controls, worker thread and scene."""

    def __init__(
        self,
        gui,
        scene,
        envelopes: Envelopes,
        vehicles: tuple[str, ...] = ("berline",),
        approximation=None,
        coarse_samples: int = COARSE_SAMPLES,
        root: str = "/envelope",
        vehicle_lookup: Callable[[str], VehicleParams] = preset,
    ):
        self.envelopes = envelopes
        self.vehicle_lookup = vehicle_lookup
        """The VehicleParams of a dropdown entry (presets by default; the viewer passes the
        runtime's vehicle store, so uploaded vehicles are offered too)."""
        self.approximation = approximation or paper_approximation()
        self.coarse_samples = coarse_samples
        self.view = EnvelopeScene(scene, root)
        self.gui = gui
        self.vehicle = gui.add_dropdown("Vehicle", options=vehicles, initial_value=vehicles[0])
        lo, hi, step = VX_SLIDER_MPS
        self.vx = gui.add_slider("v_x [m/s]", min=lo, max=hi, step=step, initial_value=20.0)
        self.vy = gui.add_slider("v_y [m/s]", min=-4.0, max=4.0, step=0.1, initial_value=0.0)
        self.mu = gui.add_slider("μ (friction)", min=0.2, max=1.2, step=0.05, initial_value=1.0)
        # Steps of the chunk size: every chunk has the same compiled shape (no JIT on a new count).
        self.n = gui.add_slider(
            "Samples", min=coarse_samples, max=50 * coarse_samples, step=coarse_samples, initial_value=DEFAULT_SAMPLES
        )
        self.color = gui.add_dropdown("Colour by", options=COLOR_MODES, initial_value=COLOR_MODES[0])
        self.show_hull = gui.add_checkbox("Sampled hull", initial_value=True)
        self.show_approx = gui.add_checkbox("Convex approximation", initial_value=True)
        self.status = gui.add_markdown("Waiting for the first sample…")
        self.progress_note = gui.add_markdown("")
        self.legend = gui.add_markdown("")
        self.plots = gui.add_image(np.full((760, 330, 3), 255, np.uint8), label="Projections", format="png")
        self._cond = threading.Condition()
        self._generation = 0
        self._last_event = 0.0
        self._closed = False
        self.last_timings: dict[str, float] = {}
        """Wall-clock seconds of the latest coarse and full answers (for tests and the status line)."""
        self.updates = 0
        """How many clouds were drawn (coarse and full), for tests."""
        self.wakeups = 0
        """How many times the worker or plotter thread woke from an idle wait (for tests: an idle
        tab's threads block on the condition, they do not poll)."""
        self._meshes: dict[tuple[float, float], tuple[np.ndarray, np.ndarray] | None] = {}
        for h in (self.vehicle, self.vx, self.vy, self.mu, self.n):
            h.on_update(lambda _e: self.request())
        self.color.on_update(lambda _e: self.request(recolour_only=True))
        self.show_hull.on_update(lambda _e: self._toggle())
        self.show_approx.on_update(lambda _e: self._toggle())
        self._needs_sampling = True
        self._current: EnvelopeResult | None = None
        self._plot_job = None
        self.plot_updates = 0
        """How many projection images were drawn, for tests."""
        self._thread = threading.Thread(target=self._worker, name="nearlimits-envelope", daemon=True)
        self._thread.start()
        self._plot_thread = threading.Thread(target=self._plotter, name="nearlimits-envelope-plots", daemon=True)
        self._plot_thread.start()
        self.request()

    def query(self, n_samples: int) -> EnvelopeQuery:
        """What the sliders say, for ``n_samples`` samples of seed 0 (the API's default seed)."""
        return EnvelopeQuery(
            self.vehicle_lookup(str(self.vehicle.value)),
            clamped(self.vx),
            clamped(self.vy),
            clamped(self.mu),
            int(n_samples),
        )

    def request(self, recolour_only: bool = False) -> None:
        """Called from viser's callback thread: just note the request; the worker does the work."""
        with self._cond:
            self._generation += 1
            self._last_event = time.monotonic()
            # A colour change alone only recolours; any other change since the last answer
            # (even one followed by a colour change within the debounce) samples anew.
            if not recolour_only:
                self._needs_sampling = True
            self._cond.notify_all()

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()

    def join(self, timeout_s: float = 10.0) -> None:
        """Wait for the worker threads to finish their current step (after close())."""
        for t in (self._thread, self._plot_thread):
            t.join(timeout_s)

    def approximation_mesh(self, vx_mps: float, mu: float) -> tuple[np.ndarray, np.ndarray] | None:
        """The orange solid at (v_x m/s, mu): the approximation scaled to mu by the one friction rule
        (``ConvexApproximation.at_friction``), cached per condition (a redraw costs no linprog)."""
        key = (float(vx_mps), float(mu))
        if key not in self._meshes:
            if len(self._meshes) > 256:
                self._meshes.clear()
            self._meshes[key] = approximation_mesh(self.approximation.at_friction(mu), vx_mps)
        return self._meshes[key]

    def _toggle(self) -> None:
        v = self.view
        for h in (v.hull, v.hull_wire):
            if h is not None:
                h.visible = bool(self.show_hull.value)
        if v.approx is not None:
            v.approx.visible = bool(self.show_approx.value)

    def _wait_for_request(self, seen: int) -> int | None:
        with self._cond:
            # Idle: block until request() or close() notifies (no timeout, so an idle tab's
            # thread never wakes and costs no CPU).
            while not self._closed and self._generation == seen:
                self._cond.wait()
                self.wakeups += 1
            if self._closed:
                return None
            # Debounce: a dragged slider fires many events; start once it has been quiet.
            while not self._closed and (quiet := time.monotonic() - self._last_event) < DEBOUNCE_S:
                self._cond.wait(timeout=DEBOUNCE_S - quiet)
            return None if self._closed else self._generation

    def _stale(self, generation: int) -> bool:
        with self._cond:
            return self._closed or self._generation != generation

    def _worker(self) -> None:
        seen = 0
        while True:
            generation = self._wait_for_request(seen)
            if generation is None:
                return
            seen = generation
            try:
                self._serve(generation)
            except Exception as exc:  # shown in the panel, never kills the tab's worker
                self.status.content = f"**Error:** {exc}"

    def _serve(self, generation: int) -> None:
        with self._cond:
            needs_sampling, self._needs_sampling = self._needs_sampling, False
        if not needs_sampling and self._current is not None:
            self._show(self._current, "recoloured", time.perf_counter(), cached=True)
            return
        n_full = int(clamped(self.n))
        t_start = time.perf_counter()
        full_query = self.query(n_full)
        done = self.envelopes.cached(full_query)
        if done is not None:
            self._show(done, "full", t_start, cached=True)
            return
        # Nothing exact yet: the nearest condition already computed shows at once (labelled as
        # such) while this one is sampled.
        near = self.envelopes.nearest(full_query)
        if near is not None and near is not self._current:
            self._show(near, "nearest computed condition (preview)", t_start, cached=True)

        # The full cloud is sampled in chunks of the seed's stream (Envelopes.progressive): the first
        # chunk is the coarse answer, later chunks thicken the cloud on screen, nothing is sampled twice, and
        # a slider move is picked up after at most one chunk (~1 s on 2 CPU cores).
        def on_chunk(k: int, n_chunks: int, merged: EnvelopeResult) -> bool:
            if self._stale(generation):
                return False
            stage = "coarse" if k == 0 and n_chunks > 1 else ("full" if k == n_chunks - 1 else "partial")
            # Redraw when the cloud has doubled (2x, 4x, 8x the coarse one) and at the end: the
            # cloud visibly thickens without resending 10^4 points after every chunk.
            if stage != "partial" or (k + 1) & k == 0:
                self._show(merged, stage, t_start)
            return True

        def progress(stage: str) -> Callable[[float], None]:
            return self._progress(stage, generation)

        if self.envelopes.progressive(full_query, self.coarse_samples, on_chunk, progress) is None:
            with self._cond:
                self._needs_sampling = True  # interrupted: whatever comes next must finish the job

    def _progress(self, stage: str, generation: int) -> Callable[[float], None]:
        def report(fraction: float) -> None:
            if not self._stale(generation):
                self.progress_note.content = f"sampling the {stage} cloud: {100.0 * float(fraction):.0f} %"

        return report

    def _show(self, result: EnvelopeResult, stage: str, t_start: float, cached: bool = False) -> None:
        self.progress_note.content = ""
        accel = result.accel
        colors, legend = point_colors(result.samples, str(self.color.value))
        mesh = self.approximation_mesh(result.query.vx_mps, result.query.mu)
        n = len(accel)
        self.view.draw(
            accel,
            colors,
            result.hull_vertices,
            result.hull_faces,
            mesh,
            bool(self.show_hull.value),
            bool(self.show_approx.value),
            point_size=0.012 if n <= 5000 else 0.008,
        )
        t_scene = time.perf_counter() - t_start
        self.last_timings[stage] = t_scene
        self.updates += 1
        q = result.query
        self.status.content = (
            f"**{stage}**: {n:,} samples at v_x = {q.vx_mps:g} m/s, v_y = {q.vy_mps:g} m/s, μ = {q.mu:g}, "
            f"on screen {t_scene:.2f} s after the request"
            + (
                f" (from the cache; first sampled in {result.sample_time_s:.2f} s)"
                if cached
                else f" (sampling {result.sample_time_s:.2f} s, hull {result.hull_time_s:.2f} s)"
            )
        )
        approx_note = "" if mesh is not None else " The approximation is empty at this speed."
        source = self.approximation.at_friction(q.mu).source
        self.legend.content = f"Colour: {legend}. Orange: {source} at this v_x.{approx_note}"
        self._current = result
        # The 2D plots (about 0.3 s of matplotlib) go to their own thread: neither the 3D answer
        # nor the full sampling after a coarse one waits for them. Intermediate clouds and the
        # nearest-condition preview get none: each would take CPU from the sampling still to do.
        if stage == "partial" or stage.startswith("nearest"):
            return
        title = f"{n:,} samples, v_x {q.vx_mps:g} m/s, μ {q.mu:g}"
        with self._cond:
            self._plot_job = (accel, colors, mesh[0] if mesh is not None else None, title)
            self._cond.notify_all()

    def _plotter(self) -> None:
        try:
            # Linux: a thread id is a valid PRIO_PROCESS target and sets that thread's nice
            # value alone; the plots then take only CPU the sampler leaves.
            os.setpriority(os.PRIO_PROCESS, threading.get_native_id(), PLOT_NICE)
        except (AttributeError, OSError):
            pass
        while True:
            with self._cond:
                while not self._closed and self._plot_job is None:
                    self._cond.wait()
                    self.wakeups += 1
                if self._closed:
                    return
                job, self._plot_job = self._plot_job, None
            try:
                self.plots.image = projection_image(*job)
                self.plot_updates += 1
            except Exception as exc:
                self.status.content = f"**Plot error:** {exc}"
