"""The circuit view: a closed-loop run replayed in real time on its track.

Replays come from a :class:`~nearlimits.web.replays.ReplayStore` (every drive the Runtime ran,
from any front end, plus replay files); race lines and checked trajectories from the Runtime's
registry are drawn over the track, and replay A's g-g plot in the plot area (``LineOverlay``).
Scene coordinates are the track's metres (X east, Y north, z up). Up to two replays play side by
side on the same track (say, the 2DI planner against the kinematic bicycle) with one clock. The
Drive button submits a job to the Runtime's job manager: the API lists it (``GET /api/jobs``), it
can be cancelled, and a full queue is refused with the API's 429 message.
"""

from __future__ import annotations

import math
import threading
import time
from contextlib import nullcontext as _nullcontext

import numpy as np

from nearlimits.core import NearLimitsError
from nearlimits.services import DriveInputs, Job, QueueFull, Runtime

from .circuit_scene import CAR_COLORS, CAR_HEIGHT_M, CircuitScene, LineOverlay
from .replays import ReplayData, ReplayStore, polyline_segments, speed_trail, yaw_quaternion

PLAYBACK_HZ = 30.0
SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x", "8x")
NONE = "(none)"
_PLAIN_X = {"x": {"time": False}}  # uPlot reads x as Unix time unless told otherwise
PLANNER_CHOICES = {"2DI": ("2di",), "kinematic": ("kinematic",), "both": ("2di", "kinematic")}
DEFAULT_TRACK_ID = "spielberg"
JOB_POLL_S = 0.1
"""How often the panel reads its drive job's progress, s."""


def track_choices(runtime: Runtime | None) -> dict[str, str]:
    """Dropdown label -> track id of every shipped and uploaded circuit of the runtime's store."""
    if runtime is None:
        return {}
    return {
        (name if source == "shipped" else f"{name} (uploaded, {tid})"): tid
        for tid, name, source, _ in runtime.tracks.entries()
    }


class CircuitPanel:
    """One tab's circuit controls, its playback clock and its scene.

    ``runtime`` (a :class:`~nearlimits.services.Runtime`) enables the Drive button and the track
    list (shipped and uploaded circuits); without one the panel only plays the store's replays.
    """

    def __init__(
        self,
        gui,
        scene,
        store: ReplayStore,
        visible: bool = True,
        root: str = "/circuit",
        container=None,
        runtime: Runtime | None = None,
    ):
        self.store = store
        self.runtime = runtime
        self.container = container
        self.view = CircuitScene(scene, root, visible)
        self.scene = scene
        self.root = root
        self.gui = gui
        self._build_controls(gui)
        self.overlay = LineOverlay(gui, self.view, runtime, self._context, self._chosen_track)
        """Race lines and checked trajectories of the Runtime, and the g-g plot of replay A."""
        self._lock = threading.Lock()
        self._t = 0.0
        self._closed = False
        self._visible = visible
        self._camera = None
        self._replays: list[ReplayData] = []
        self._plan_shown: list[int | None] = []
        self._last_trail = 0.0
        self._last_slider = 0.0
        self.job: Job | None = None
        """The drive job this tab submitted last (a Runtime job: GET /api/jobs lists it)."""
        self._drive_thread: threading.Thread | None = None
        self.frames_drawn = 0
        """Car pose updates sent (for tests)."""
        self.replay_a.on_update(lambda _e: self._load())
        self.replay_b.on_update(lambda _e: self._load())
        self.time.on_update(self._scrub)
        # A browser may send a click on a disabled button: the server ignores it.
        self.drive_button.on_click(lambda _e: None if self.drive_button.disabled else self.drive())
        self.cancel_button.on_click(lambda _e: None if self.cancel_button.disabled else self.cancel_drive())
        store.listeners.append(self._store_changed)
        if runtime is not None:
            runtime.tracks.listeners.append(self._tracks_changed)
        self._load()
        self._thread = threading.Thread(target=self._clock, name="nearlimits-replay", daemon=True)
        self._thread.start()

    def _build_controls(self, gui) -> None:
        # Build the controls inside the tab's folder; later rebuilds (the charts) re-enter it.
        names = self.store.names()
        opts = names or (NONE,)
        tracks = track_choices(self.runtime) or {NONE: ""}
        first_track = next((label for label, tid in tracks.items() if tid == DEFAULT_TRACK_ID), next(iter(tracks)))
        blank = (np.zeros(2), np.zeros(2))
        axes = ({"label": "t [s]"}, {"label": "-"})
        with self._context():
            self.replay_a = gui.add_dropdown("Replay", options=opts, initial_value=opts[0])
            self.replay_b = gui.add_dropdown(
                "Side by side with", options=(NONE,) + names, initial_value=names[1] if len(names) > 1 else NONE
            )
            self.play = gui.add_checkbox("Playing", initial_value=True)
            self.speed = gui.add_dropdown("Playback speed", options=SPEEDS, initial_value="1x")
            self.time = gui.add_slider("Time [s]", min=0.0, max=1.0, step=0.05, initial_value=0.0)
            self.follow = gui.add_checkbox("Follow car", initial_value=True)
            self.info = gui.add_markdown("")
            self.plot_speed = gui.add_uplot(blank, axes, title="speed v_x [m/s]", aspect=1.6, scales=_PLAIN_X)
            self.plot_ay = gui.add_uplot(
                blank, axes, title="lateral acceleration a_y [m/s²]", aspect=1.6, scales=_PLAIN_X
            )
            self.track = gui.add_dropdown("Track", options=tuple(tracks), initial_value=first_track)
            self.planner = gui.add_dropdown("Planner", options=tuple(PLANNER_CHOICES), initial_value="both")
            self.drive_time = gui.add_slider("Simulated time [s]", min=5.0, max=120.0, step=5.0, initial_value=20.0)
            self.drive_button = gui.add_button("Drive (closed loop)", disabled=self.runtime is None)
            self.cancel_button = gui.add_button("Cancel drive", disabled=True)
            self.progress = gui.add_progress_bar(0.0, visible=False)
            self.drive_status = gui.add_markdown("")

    def _context(self):
        return self.container if self.container is not None else _nullcontext()

    def set_visible(self, visible: bool) -> None:
        self._visible = visible
        self.view.frame.visible = visible

    def frame_camera(self, camera) -> None:
        self._camera = camera
        cx, cy, size = self.view.extent
        if not self.follow.value or not self._replays:
            camera.far = max(1000.0, 4.0 * size)
            camera.position = (cx, cy - 0.55 * size, 0.75 * size)
            camera.look_at = (cx, cy, 0.0)

    def join(self, timeout_s: float = 5.0) -> None:
        """Wait for the playback clock and the drive follower to stop (after close())."""
        self._thread.join(timeout_s)
        if self._drive_thread is not None:
            self._drive_thread.join(timeout_s)

    def close(self) -> None:
        """Stop the clock, cancel this tab's drive job and stop following the stores."""
        self._closed = True
        self.cancel_drive()
        self.overlay.close()
        for listeners, cb in (
            (self.store.listeners, self._store_changed),
            (self.runtime.tracks.listeners if self.runtime else [], self._tracks_changed),
        ):
            try:
                listeners.remove(cb)
            except ValueError:
                pass

    def _tracks_changed(self) -> None:
        """An upload: offer it in the track list (keeping the current choice)."""
        current = self.track.value
        tracks = track_choices(self.runtime)
        self.track.options = tuple(tracks)
        if current in tracks:
            self.track.value = current

    def _store_changed(self) -> None:
        names = self.store.names()
        if not names:
            return
        current_a = self.replay_a.value
        self.replay_a.options = names
        self.replay_b.options = (NONE,) + names
        if current_a not in names:
            self.replay_a.value = names[-1]

    def _selected(self) -> list[ReplayData]:
        out = []
        for dd in (self.replay_a, self.replay_b):
            rp = self.store.get(str(dd.value)) if dd.value != NONE else None
            if rp is not None and all(rp is not o for o in out):
                out.append(rp)
        return out

    def _load(self) -> None:
        with self._lock:
            replays = self._selected()
            self._replays = replays
            self._plan_shown = [None] * len(replays)
            track = self.store.track_of(replays[0] if replays else None)
            self.view.draw_track(track, replays)
            self.view.draw_replays(replays)
            duration = max((rp.duration_s for rp in replays), default=1.0)
            self.time.max = max(duration, 0.1)
            self._t = 0.0
            self._set_slider(0.0)
            self._draw_plots(replays)
            self.overlay.show_gg(replays[0] if replays else None)
            self._draw_frame(force=True)
            if self._camera is not None and self._visible:
                self.frame_camera(self._camera)

    def _draw_plots(self, replays: list[ReplayData]) -> None:
        if not replays:
            return
        # uPlot wants one shared x: resample every replay on the first one's clock.
        t = replays[0].t_s - replays[0].t_s[0]
        step = max(1, len(t) // 1500)
        t = t[::step]
        speeds = [np.interp(t, rp.t_s - rp.t_s[0], rp.vx_mps) for rp in replays]
        ays = [np.interp(t, rp.t_s - rp.t_s[0], rp.ay_mps2) for rp in replays]
        colors = ["#2f6ee6", "#f0781e"]
        series = ({"label": "t [s]"},) + tuple(
            {"label": rp.name[:24], "stroke": colors[k % 2], "width": 1.5} for k, rp in enumerate(replays)
        )
        # Series count changes with the number of replays, so the charts are rebuilt in place
        # (same folder, same order); elements added from this thread need the folder's context.
        orders = (self.plot_speed.order, self.plot_ay.order)
        self.plot_speed.remove()
        self.plot_ay.remove()
        with self._context():
            self.plot_speed = self.gui.add_uplot(
                (t, *speeds), series, title="speed v_x [m/s]", aspect=1.6, order=orders[0], scales=_PLAIN_X
            )
            self.plot_ay = self.gui.add_uplot(
                (t, *ays), series, title="lateral acceleration a_y [m/s²]", aspect=1.6, order=orders[1], scales=_PLAIN_X
            )

    def _set_slider(self, t: float) -> None:
        self._slider_value = round(t / 0.05) * 0.05
        self.time.value = min(self._slider_value, self.time.max)

    def _scrub(self, _event) -> None:
        v = float(self.time.value)
        if abs(v - getattr(self, "_slider_value", -1.0)) < 1e-6:
            return  # our own update echoed back
        with self._lock:
            self._t = v
            self._draw_frame(force=True)

    # -- driving (a Runtime job) --------------------------------------------------------------

    def drive(self) -> Job | None:
        """Submit a drive job for the chosen track, planner(s) and simulated time, then follow it on
        a thread of this tab. Returns the job, or None when it was refused (the panel says why)."""
        if self.runtime is None or self._closed:
            return None
        planners = PLANNER_CHOICES.get(str(self.planner.value), PLANNER_CHOICES["both"])
        # GUI values come from the browser: clamp them to the slider's own range server-side.
        seconds = min(max(float(self.drive_time.value), self.drive_time.min), self.drive_time.max)
        client = self._client()
        try:
            track = self.runtime.tracks.load(track_choices(self.runtime)[str(self.track.value)])
            inputs = DriveInputs(track=track, planner=planners[0], max_time_s=seconds)
            submit = self.runtime.submit_compare if len(planners) > 1 else self.runtime.submit_drive
            job = submit(inputs, client)
        except QueueFull as exc:  # the API's 429, in the panel
            self.drive_status.content = f"**Drive refused:** jobs: {exc}"
            return None
        except (NearLimitsError, KeyError) as exc:
            self.drive_status.content = f"**Drive refused:** {exc}"
            return None
        self.job = job
        self.drive_button.disabled = True
        self.cancel_button.disabled = False
        self.progress.value = 0.0
        self.progress.visible = True
        self.drive_status.content = f"Drive job {job.id[:8]} queued ({job.kind}, {', '.join(planners)})"
        self._drive_thread = threading.Thread(
            target=self._follow, args=(job,), name="nearlimits-drive-job", daemon=True
        )
        self._drive_thread.start()
        return job

    def _client(self) -> str:
        """This tab's client id for the per-client job bound: 'viewer:<viser client id>'."""
        return f"viewer:{getattr(getattr(self.gui, '_owner', None), 'client_id', id(self))}"

    def _chosen_track(self):
        """(Track, track id, client) of the Track dropdown (a race-line job's inputs)."""
        track_id = track_choices(self.runtime)[str(self.track.value)]
        return self.runtime.tracks.load(track_id), track_id, self._client()

    def cancel_drive(self) -> None:
        """Cancel this tab's drive job (queued or running), as DELETE /api/jobs/{id} would."""
        job = self.job
        if job is not None and self.runtime is not None:
            self.runtime.jobs.cancel(job.id)

    def _follow(self, job: Job) -> None:
        t0 = time.perf_counter()
        while job.status in ("queued", "running") and not self._closed:
            self.progress.value = 100.0 * job.progress
            time.sleep(JOB_POLL_S)
        while job.status in ("queued", "running"):  # tab closed: the job was cancelled, let it stop
            time.sleep(JOB_POLL_S)
        try:
            if job.status == "succeeded":
                made = [e.name for e in self.runtime.replays.for_job(job.id)]
                if made and not self._closed:
                    self.replay_a.value = made[0]
                    self.replay_b.value = made[1] if len(made) > 1 else NONE
                self.drive_status.content = f"Drove {'; '.join(made)} in {time.perf_counter() - t0:.1f} s of compute"
            elif job.status == "failed":
                self.drive_status.content = f"**Drive failed:** {job.error}"
            else:
                self.drive_status.content = "Drive cancelled."
        finally:
            self.drive_button.disabled = False
            self.cancel_button.disabled = True
            self.progress.visible = False

    # -- the clock ----------------------------------------------------------------------------

    def _clock(self) -> None:
        period = 1.0 / PLAYBACK_HZ
        last = time.perf_counter()
        while not self._closed:
            time.sleep(period)
            now = time.perf_counter()
            dt, last = now - last, now
            if not self._visible or not self._replays or not self.play.value:
                continue
            with self._lock:
                speed = float(str(self.speed.value).rstrip("x"))
                self._t += dt * speed
                if self._t > self.time.max:
                    self._t = 0.0  # loop the replay
                self._draw_frame()
                if now - self._last_slider > 0.25:
                    self._last_slider = now
                    self._set_slider(self._t)

    def _draw_frame(self, force: bool = False) -> None:
        """Move the cars to the current time; refresh trails and horizons when they change."""
        if not self._replays:
            return
        now = time.perf_counter()
        refresh_trail = force or now - self._last_trail > 0.2
        vmax = max(float(rp.vx_mps.max()) for rp in self._replays)
        texts = []
        for k, rp in enumerate(self._replays):
            t = rp.t_s[0] + self._t
            x, y, psi, vx = rp.pose(t)
            if k < len(self.view.cars):
                car = self.view.cars[k]
                car.position = (x, y, CAR_HEIGHT_M / 2)
                car.wxyz = yaw_quaternion(psi)
            i = rp.index(t)
            texts.append(
                f"**{rp.name}**: t = {t - rp.t_s[0]:.1f} s, v_x = {vx:.1f} m/s, a_y = {rp.ay_mps2[i]:+.1f} m/s²"
            )
            if refresh_trail:
                trail = speed_trail(rp, t, vmax)
                if trail is not None:
                    self.view.dynamic[f"trail{k}"] = self.scene.add_line_segments(
                        f"{self.root}/trail{k}",
                        points=trail[0],
                        colors=trail[1],
                        thickness=3.0,
                        thickness_units="screen",
                    )
            p = rp.plan_index(t)
            if p is not None and (force or p != self._plan_shown[k]):
                self._plan_shown[k] = p
                _, px, py, _pv = rp.plans[p]
                if len(px) >= 2:
                    pts = np.column_stack([px, py]).astype(float)
                    self.view.dynamic[f"plan{k}"] = self.scene.add_line_segments(
                        f"{self.root}/plan{k}",
                        points=polyline_segments(pts, 0.3, False),
                        colors=CAR_COLORS[k % 2],
                        thickness=4.0,
                        thickness_units="screen",
                    )
        if refresh_trail:
            self._last_trail = now
            texts.append(f"Trail colour: speed, purple 0 … yellow {vmax:.0f} m/s. Thick line: the plan in force.")
            self.info.content = "  \n".join(texts)
        self.frames_drawn += 1
        cam = self._camera
        if cam is not None and self._visible and self.follow.value:
            x, y, psi, _ = self._replays[0].pose(self._replays[0].t_s[0] + self._t)
            back = np.array([math.cos(psi), math.sin(psi)])
            cam.position = (x - 22.0 * back[0], y - 22.0 * back[1], 11.0)
            cam.look_at = (x + 8.0 * back[0], y + 8.0 * back[1], 0.0)
