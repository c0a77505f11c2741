"""The circuit view: a closed-loop run replayed in real time on its track.

Input is the ``replay`` dict of nearlimits.core.closed_loop.DriveResult (t_s, X, Y, psi, vx, vy,
yaw_rate, ..., plans [{t0_s, X, Y, vx}], obstacles, track). Scene coordinates are the track's
metres (X east, Y north, z up). Up to two replays play side by side on the same track (say, the
2DI planner against the kinematic bicycle) with one clock.
"""

from __future__ import annotations

import dataclasses
import math
import threading
import time
from contextlib import nullcontext as _nullcontext
from typing import Any, Callable, Mapping

import numpy as np

from . import _scene

CAR_LENGTH_M = 4.7
"""Body length drawn for the car, m (a sedan; the model itself has no body length)."""
CAR_WIDTH_M = 1.8
CAR_HEIGHT_M = 1.4
CAR_COLORS = ((40, 110, 230), (240, 120, 30))
"""Car A (blue) and car B (orange)."""
PLAYBACK_HZ = 30.0
SPEEDS = ("0.25x", "0.5x", "1x", "2x", "4x", "8x")
NONE = "(none)"
_PLAIN_X = {"x": {"time": False}}  # uPlot reads x as Unix time unless told otherwise


def _err(field: str, msg: str):
    from nearlimits.core import ParameterError

    return ParameterError(field, msg)


@dataclasses.dataclass(frozen=True)
class ReplayData:
    """A validated replay as arrays (SI: s, m, rad, m/s, m/s^2)."""

    name: str
    t_s: np.ndarray
    x_m: np.ndarray
    y_m: np.ndarray
    psi_rad: np.ndarray
    vx_mps: np.ndarray
    ay_mps2: np.ndarray
    """Lateral CoM acceleration in the body frame, v_y_dot + yaw_rate v_x (from the log)."""
    plans: tuple[tuple[float, np.ndarray, np.ndarray, np.ndarray], ...]
    """(t0_s, X m, Y m, vx m/s) of each replanned horizon, in time order."""
    obstacles: tuple[tuple[float, float, float], ...]
    """(X m, Y m, radius m)."""
    track: str | None

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])

    @classmethod
    def from_dict(cls, replay: Mapping[str, Any], name: str = "replay", track=None) -> "ReplayData":
        """Check and convert a replay dict; a malformed field raises ParameterError naming it.

        ``track`` (a nearlimits.core.track.Track) converts obstacles given in Frenet (s_m, n_m).
        """
        if not isinstance(replay, Mapping):
            raise _err("replay", "must be a mapping with t_s, X, Y, psi, vx")
        arrays = {}
        for key in ("t_s", "X", "Y", "psi", "vx"):
            if key not in replay:
                raise _err(f"replay.{key}", "missing")
            a = np.asarray(replay[key], dtype=float).reshape(-1)
            if not np.all(np.isfinite(a)):
                raise _err(f"replay.{key}", "must be finite numbers")
            arrays[key] = a
        n = len(arrays["t_s"])
        if n < 2:
            raise _err("replay.t_s", "needs at least 2 samples")
        for key, a in arrays.items():
            if len(a) != n:
                raise _err(f"replay.{key}", f"has {len(a)} entries, t_s has {n}")
        t = arrays["t_s"]
        if np.any(np.diff(t) <= 0.0):
            raise _err("replay.t_s", "must be strictly increasing")
        vx = arrays["vx"]
        if "ay_mps2" in replay:
            ay = np.asarray(replay["ay_mps2"], dtype=float).reshape(-1)
        elif "vy" in replay and "yaw_rate" in replay:
            vy = np.asarray(replay["vy"], dtype=float).reshape(-1)
            r = np.asarray(replay["yaw_rate"], dtype=float).reshape(-1)
            ay = np.gradient(vy, t) + r * vx
        else:
            # Without the body velocities: the path's curvature times speed squared.
            psi_u = np.unwrap(arrays["psi"])
            ay = np.gradient(psi_u, t) * vx
        plans = []
        for k, p in enumerate(replay.get("plans") or ()):
            try:
                plans.append((float(p["t0_s"]), np.asarray(p["X"], float), np.asarray(p["Y"], float), np.asarray(p.get("vx", np.zeros(len(p["X"]))), float)))
            except (KeyError, TypeError, ValueError):
                raise _err(f"replay.plans[{k}]", "must have t0_s, X, Y (and vx)") from None
        plans.sort(key=lambda p: p[0])
        obstacles = []
        for k, o in enumerate(replay.get("obstacles") or ()):
            obstacles.append(_obstacle_xy(o, track, k))
        track_name = replay.get("track") or replay.get("track_name")
        return cls(name, t, arrays["X"], arrays["Y"], np.unwrap(arrays["psi"]), vx, np.nan_to_num(ay), tuple(plans), tuple(obstacles), track_name)

    def pose(self, t: float) -> tuple[float, float, float, float]:
        """(X m, Y m, psi rad, vx m/s) at time t, linearly interpolated and held at the ends."""
        t = float(np.clip(t, self.t_s[0], self.t_s[-1]))
        return tuple(float(np.interp(t, self.t_s, a)) for a in (self.x_m, self.y_m, self.psi_rad, self.vx_mps))  # type: ignore[return-value]

    def plan_index(self, t: float) -> int | None:
        """Index of the horizon in force at time t (the latest with t0_s <= t), None before the first."""
        if not self.plans:
            return None
        starts = np.array([p[0] for p in self.plans])
        k = int(np.searchsorted(starts, t, side="right")) - 1
        return k if k >= 0 else None

    def index(self, t: float) -> int:
        """Index of the last log sample at or before t."""
        return max(0, int(np.searchsorted(self.t_s, t, side="right")) - 1)


def _obstacle_xy(o: Any, track, k: int) -> tuple[float, float, float]:
    field = f"replay.obstacles[{k}]"
    if hasattr(o, "s_m"):  # a planners.base.Obstacle
        o = {"s_m": o.s_m, "n_m": o.n_m, "radius_m": o.radius_m}
    if not isinstance(o, Mapping):
        raise _err(field, "must be a mapping with X, Y, radius_m (or s_m, n_m, radius_m)")
    r = float(o.get("radius_m", o.get("r_m", 1.0)))
    if "X" in o or "x_m" in o:
        return float(o.get("X", o.get("x_m"))), float(o.get("Y", o.get("y_m"))), r
    if "s_m" in o and track is not None:
        x, y = track.from_frenet(np.asarray([float(o["s_m"])]), np.asarray([float(o.get("n_m", 0.0))]))
        return float(np.asarray(x).reshape(-1)[0]), float(np.asarray(y).reshape(-1)[0]), r
    raise _err(field, "needs X and Y, or s_m and n_m with a known track")


def yaw_quaternion(psi_rad: float) -> tuple[float, float, float, float]:
    """wxyz quaternion of a rotation by psi about +z."""
    return (math.cos(psi_rad / 2.0), 0.0, 0.0, math.sin(psi_rad / 2.0))


def speed_trail(replay: ReplayData, t: float, vmax_mps: float, max_points: int = 1500) -> tuple[np.ndarray, np.ndarray] | None:
    """Line segments (k, 2, 3) of the path driven up to t and their colours by speed (viridis)."""
    end = replay.index(t) + 1
    if end < 2:
        return None
    step = max(1, end // max_points)
    idx = np.arange(0, end, step)
    if idx[-1] != end - 1:
        idx = np.append(idx, end - 1)
    pts = np.column_stack([replay.x_m[idx], replay.y_m[idx], np.full(len(idx), 0.05)])
    seg = np.stack([pts[:-1], pts[1:]], axis=1).astype(np.float32)
    col = _scene.colormap(replay.vx_mps[idx], 0.0, vmax_mps, "viridis")
    colors = np.stack([col[:-1], col[1:]], axis=1)
    return seg, colors


def track_surface(track) -> tuple[np.ndarray, np.ndarray]:
    """A triangle strip (vertices, faces) between the track's left and right edges, at z = 0."""
    left = np.asarray(track.left_edge, dtype=float)
    right = np.asarray(track.right_edge, dtype=float)
    k = min(len(left), len(right))
    v = np.zeros((2 * k, 3))
    v[0::2, :2] = left[:k]
    v[1::2, :2] = right[:k]
    faces = []
    for i in range(k):
        j = (i + 1) % k  # closed circuit
        a, b, c, d = 2 * i, 2 * i + 1, 2 * j, 2 * j + 1
        faces.append((a, b, c))
        faces.append((c, b, d))
    return v, np.asarray(faces, dtype=np.uint32)


def _polyline_segments(xy: np.ndarray, z: float, closed: bool) -> np.ndarray:
    p = np.column_stack([np.asarray(xy, float), np.full(len(xy), z)])
    if closed:
        p = np.vstack([p, p[:1]])
    return np.stack([p[:-1], p[1:]], axis=1).astype(np.float32)


class ReplayStore:
    """Named replays and tracks shared by every tab, plus background drives for new replays."""

    def __init__(self, track_loader: Callable[[str | None], Any] | None = None, drive: Callable[..., Any] | None = None):
        self._track_loader = track_loader
        self._drive = drive
        self._lock = threading.Lock()
        self._replays: dict[str, ReplayData] = {}
        self._tracks: dict[str | None, Any] = {}
        self.listeners: list[Callable[[], None]] = []

    def track(self, name: str | None):
        """The Track for a name (None: the default circuit), or None when no loader is available."""
        if self._track_loader is None:
            return None
        with self._lock:
            if name in self._tracks:
                return self._tracks[name]
        try:
            tr = self._track_loader(name)
        except Exception:
            tr = None
        with self._lock:
            self._tracks[name] = tr
        return tr

    def add(self, name: str, replay: Mapping[str, Any] | ReplayData) -> ReplayData:
        """Validate and store a replay under name (replacing one of the same name)."""
        if not isinstance(replay, ReplayData):
            track = self.track(replay.get("track")) if isinstance(replay, Mapping) else None
            replay = ReplayData.from_dict(replay, name, track)
        with self._lock:
            self._replays[name] = replay
            listeners = list(self.listeners)
        for cb in listeners:
            try:
                cb()
            except Exception:
                pass
        return replay

    def names(self) -> tuple[str, ...]:
        with self._lock:
            return tuple(self._replays)

    def get(self, name: str) -> ReplayData | None:
        with self._lock:
            return self._replays.get(name)

    @property
    def can_drive(self) -> bool:
        return self._drive is not None or _closed_loop_drive() is not None

    def drive(self, planner: str, track_name: str | None, max_time_s: float, progress: Callable[[float], None] | None = None, cancel=None) -> ReplayData:
        """Run the closed loop (nearlimits.core.closed_loop.drive) and store its replay."""
        drive = self._drive or _closed_loop_drive()
        if drive is None:
            raise RuntimeError("closed-loop driving is not available in this installation")
        track = self.track(track_name)
        if track is None:
            raise RuntimeError(f"track {track_name or '(default)'} could not be loaded")
        result = drive(track, planner=planner, max_time_s=max_time_s, progress=progress, cancel=cancel)
        replay = getattr(result, "replay", result)
        label = f"{planner} on {getattr(track, 'name', track_name or 'track')}, {max_time_s:g} s"
        return self.add(label, replay)


def _closed_loop_drive():
    try:
        from nearlimits.core.closed_loop import drive
    except ImportError:
        return None
    return drive


class CircuitScene:
    """Scene nodes of the circuit view under one root."""

    def __init__(self, scene, root: str = "/circuit", visible: bool = True):
        self.scene = scene
        self.root = root
        self.frame = scene.add_frame(root, show_axes=False, visible=visible)
        self.track_name: Any = object()
        self.cars: list[Any] = []
        self.labels: list[Any] = []
        self.extras: list[Any] = []
        self.dynamic: dict[str, Any] = {}
        """Trail and horizon nodes, replaced as the replay plays (by name)."""
        self.extent = (0.0, 0.0, 100.0)

    def draw_track(self, track, replays: list[ReplayData]) -> None:
        r = self.root
        if track is not None:
            v, f = track_surface(track)
            self.scene.add_mesh_simple(f"{r}/track/surface", vertices=v.astype(np.float32), faces=f, color=(70, 72, 78), side="double", cast_shadow=False, receive_shadow=False)
            for name, edge, color in (("left", track.left_edge, (235, 235, 235)), ("right", track.right_edge, (220, 60, 60))):
                self.scene.add_line_segments(f"{r}/track/{name}", points=_polyline_segments(np.asarray(edge), 0.03, True), colors=color, thickness=2.0, thickness_units="screen")
            centre = np.column_stack([track.x_m, track.y_m])
            self.scene.add_line_segments(f"{r}/track/centre", points=_polyline_segments(centre, 0.02, True)[::2], colors=(150, 150, 150), thickness=1.0, thickness_units="screen")
            xy = np.vstack([track.left_edge, track.right_edge])
        else:
            xy = np.vstack([np.column_stack([rp.x_m, rp.y_m]) for rp in replays]) if replays else np.zeros((1, 2))
            self.scene.add_grid(f"{r}/track/grid", width=float(np.ptp(xy[:, 0]) + 40), height=float(np.ptp(xy[:, 1]) + 40), position=(float(xy[:, 0].mean()), float(xy[:, 1].mean()), 0.0))
        lo, hi = xy.min(axis=0), xy.max(axis=0)
        self.extent = (float((lo[0] + hi[0]) / 2), float((lo[1] + hi[1]) / 2), float(max(hi - lo)))

    def draw_replays(self, replays: list[ReplayData]) -> None:
        r = self.root
        for h in self.cars + self.extras + list(self.dynamic.values()):
            h.remove()
        self.dynamic = {}
        self.cars, self.labels, self.extras = [], [], []
        for k, rp in enumerate(replays):
            color = CAR_COLORS[k % 2]
            car = self.scene.add_box(f"{r}/car{k}", color=color, dimensions=(CAR_LENGTH_M, CAR_WIDTH_M, CAR_HEIGHT_M), position=(rp.x_m[0], rp.y_m[0], CAR_HEIGHT_M / 2))
            # The cabin: a smaller box on top makes the body read as a car and shows the heading.
            self.scene.add_box(f"{r}/car{k}/cabin", color=(200, 220, 240), dimensions=(CAR_LENGTH_M * 0.45, CAR_WIDTH_M * 0.85, CAR_HEIGHT_M * 0.5), position=(-0.3, 0.0, CAR_HEIGHT_M * 0.55))
            label = self.scene.add_label(f"{r}/car{k}/label", rp.name, position=(0.0, 0.0, 3.0))
            self.cars.append(car)
            self.labels.append(label)
            for j, (ox, oy, orad) in enumerate(rp.obstacles):
                # viser turns its cylinder so the axis is local z: it stands upright on the track.
                self.extras.append(self.scene.add_cylinder(f"{r}/obstacles{k}/{j}", radius=orad, height=1.5, color=(230, 200, 40), position=(ox, oy, 0.75)))



class CircuitPanel:
    """One tab's circuit controls, its playback clock and its scene."""

    def __init__(self, gui, scene, store: ReplayStore, visible: bool = True, root: str = "/circuit", container=None):
        self.store = store
        self.container = container
        self.view = CircuitScene(scene, root, visible)
        self.scene = scene
        self.root = root
        # Build the controls inside the tab's folder; later rebuilds (the charts) re-enter it.
        with self._context():
            names = store.names()
            opts = names or (NONE,)
            self.replay_a = gui.add_dropdown("Replay", options=opts, initial_value=opts[0])
            self.replay_b = gui.add_dropdown("Side by side with", options=(NONE,) + names, initial_value=names[1] if len(names) > 1 else NONE)
            self.play = gui.add_checkbox("Playing", initial_value=True)
            self.speed = gui.add_dropdown("Playback speed", options=SPEEDS, initial_value="1x")
            self.time = gui.add_slider("Time [s]", min=0.0, max=1.0, step=0.05, initial_value=0.0)
            self.follow = gui.add_checkbox("Follow car", initial_value=True)
            self.info = gui.add_markdown("")
            self.plot_speed = gui.add_uplot((np.zeros(2), np.zeros(2)), ({"label": "t [s]"}, {"label": "-"}), title="speed v_x [m/s]", aspect=1.6, scales=_PLAIN_X)
            self.plot_ay = gui.add_uplot((np.zeros(2), np.zeros(2)), ({"label": "t [s]"}, {"label": "-"}), title="lateral acceleration a_y [m/s²]", aspect=1.6, scales=_PLAIN_X)
            self.planner = gui.add_dropdown("Planner", options=("2DI", "kinematic", "both"), initial_value="both")
            self.drive_time = gui.add_slider("Simulated time [s]", min=5.0, max=120.0, step=5.0, initial_value=20.0)
            self.drive_button = gui.add_button("Drive (closed loop)", disabled=not store.can_drive)
            self.progress = gui.add_progress_bar(0.0, visible=False)
        self.gui = gui
        self._lock = threading.Lock()
        self._t = 0.0
        self._closed = False
        self._visible = visible
        self._camera = None
        self._replays: list[ReplayData] = []
        self._plan_shown: list[int | None] = []
        self._last_trail = 0.0
        self._last_slider = 0.0
        self._cancel = threading.Event()
        self.frames_drawn = 0
        """Car pose updates sent (for tests)."""
        self.replay_a.on_update(lambda _e: self._load())
        self.replay_b.on_update(lambda _e: self._load())
        self.time.on_update(self._scrub)
        self.drive_button.on_click(lambda _e: threading.Thread(target=self._drive, daemon=True).start())
        store.listeners.append(self._store_changed)
        self._load()
        self._thread = threading.Thread(target=self._clock, name="nearlimits-replay", daemon=True)
        self._thread.start()

    # -- state changes -----------------------------------------------------------------------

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
        """Wait for the playback clock to stop (after close())."""
        self._thread.join(timeout_s)

    def close(self) -> None:
        self._closed = True
        self._cancel.set()
        try:
            self.store.listeners.remove(self._store_changed)
        except ValueError:
            pass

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
            track = self.store.track(replays[0].track) if replays else self.store.track(None)
            self.view.draw_track(track, replays)
            self.view.draw_replays(replays)
            duration = max((rp.duration_s for rp in replays), default=1.0)
            self.time.max = max(duration, 0.1)
            self._t = 0.0
            self._set_slider(0.0)
            self._draw_plots(replays)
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
        series = ({"label": "t [s]"},) + tuple({"label": rp.name[:24], "stroke": colors[k % 2], "width": 1.5} for k, rp in enumerate(replays))
        # Series count changes with the number of replays, so the charts are rebuilt in place
        # (same folder, same order); elements added from this thread need the folder's context.
        orders = (self.plot_speed.order, self.plot_ay.order)
        self.plot_speed.remove()
        self.plot_ay.remove()
        with self._context():
            self.plot_speed = self.gui.add_uplot((t, *speeds), series, title="speed v_x [m/s]", aspect=1.6, order=orders[0], scales=_PLAIN_X)
            self.plot_ay = self.gui.add_uplot((t, *ays), series, title="lateral acceleration a_y [m/s²]", aspect=1.6, order=orders[1], scales=_PLAIN_X)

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

    def _drive(self) -> None:
        planners = {"2DI": ("2di",), "kinematic": ("kinematic",), "both": ("2di", "kinematic")}[str(self.planner.value)]
        track_name = self._replays[0].track if self._replays else None
        self.drive_button.disabled = True
        self.progress.visible = True
        made = []
        try:
            for k, name in enumerate(planners):
                def progress(f: float, k=k) -> None:
                    self.progress.value = 100.0 * (k + float(f)) / len(planners)

                t0 = time.perf_counter()
                rp = self.store.drive(name, track_name, float(self.drive_time.value), progress=progress, cancel=self._cancel.is_set)
                made.append((rp, time.perf_counter() - t0))
            self.replay_a.value = made[0][0].name
            self.replay_b.value = made[1][0].name if len(made) > 1 else NONE
            self.info.content = "Drove " + "; ".join(f"{rp.name} in {dt:.1f} s of compute" for rp, dt in made)
        except Exception as exc:
            self.info.content = f"**Drive failed:** {exc}"
        finally:
            self.drive_button.disabled = False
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
            texts.append(f"**{rp.name}**: t = {t - rp.t_s[0]:.1f} s, v_x = {vx:.1f} m/s, a_y = {rp.ay_mps2[i]:+.1f} m/s²")
            if refresh_trail:
                trail = speed_trail(rp, t, vmax)
                if trail is not None:
                    self.view.dynamic[f"trail{k}"] = self.scene.add_line_segments(f"{self.root}/trail{k}", points=trail[0], colors=trail[1], thickness=3.0, thickness_units="screen")
            p = rp.plan_index(t)
            if p is not None and (force or p != self._plan_shown[k]):
                self._plan_shown[k] = p
                _, px, py, _pv = rp.plans[p]
                if len(px) >= 2:
                    pts = np.column_stack([px, py]).astype(float)
                    self.view.dynamic[f"plan{k}"] = self.scene.add_line_segments(f"{self.root}/plan{k}", points=_polyline_segments(pts, 0.3, False), colors=CAR_COLORS[k % 2], thickness=4.0, thickness_units="screen")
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
