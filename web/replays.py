"""Closed-loop replays as the circuit view reads them, and the store every tab shares.

Input is the ``replay`` dict of nearlimits.core.closed_loop.DriveResult (t_s, X, Y, psi, vx, vy,
yaw_rate, ..., plans [{t0_s, X, Y, vx}], obstacles, track). Coordinates are the track's metres
(X east, Y north). The pure geometry of the view (poses, trails, the track surface) lives here
too, so it is tested without a browser.
"""

from __future__ import annotations

import dataclasses
import math
import threading
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from nearlimits.core import NearLimitsError, ParameterError
from nearlimits.services import ReplayEntry, ReplayRegistry

from . import _scene


def _err(field: str, msg: str) -> ParameterError:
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
    ax_mps2: np.ndarray | None = None
    """Longitudinal CoM acceleration in the body frame, v_x_dot - yaw_rate v_y (from the log), m/s^2."""
    apsi_radps2: np.ndarray | None = None
    """Yaw acceleration, rad/s^2 (from the log's yaw rate)."""

    @property
    def duration_s(self) -> float:
        return float(self.t_s[-1] - self.t_s[0])

    @classmethod
    def from_dict(cls, replay: Mapping[str, Any], name: str = "replay", track=None) -> ReplayData:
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
        vy = replay.get("vy")
        r = replay.get("yaw_rate")
        ok = vy is not None and r is not None and len(vy) == n and len(r) == n
        ax, ay, apsi = body_accelerations(t, vx, vy if ok else None, r if ok else None, arrays["psi"])
        if "ay_mps2" in replay:
            ay = np.asarray(replay["ay_mps2"], dtype=float).reshape(-1)
        plans = []
        for k, p in enumerate(replay.get("plans") or ()):
            try:
                plans.append(
                    (
                        float(p["t0_s"]),
                        np.asarray(p["X"], float),
                        np.asarray(p["Y"], float),
                        np.asarray(p.get("vx", np.zeros(len(p["X"]))), float),
                    )
                )
            except (KeyError, TypeError, ValueError):
                raise _err(f"replay.plans[{k}]", "must have t0_s, X, Y (and vx)") from None
        plans.sort(key=lambda p: p[0])
        obstacles = []
        for k, o in enumerate(replay.get("obstacles") or ()):
            obstacles.append(_obstacle_xy(o, track, k))
        track_name = replay.get("track") or replay.get("track_name")
        return cls(
            name,
            t,
            arrays["X"],
            arrays["Y"],
            np.unwrap(arrays["psi"]),
            vx,
            np.nan_to_num(ay),
            tuple(plans),
            tuple(obstacles),
            track_name,
            np.nan_to_num(ax),
            np.nan_to_num(apsi),
        )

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


def body_accelerations(t_s, vx_mps, vy_mps=None, yaw_rate_radps=None, psi_rad=None):
    """(a_x, a_y m/s^2, a_psi rad/s^2) of the CoM in the body frame from a log: a_x = v_x_dot - r v_y,
    a_y = v_y_dot + r v_x, a_psi = r_dot (time derivatives by central differences). Without v_y and
    the yaw rate r: r from the heading psi (rad) and v_y = 0."""
    t, vx = np.asarray(t_s, dtype=float), np.asarray(vx_mps, dtype=float)
    if vy_mps is None or yaw_rate_radps is None:
        r = np.gradient(np.unwrap(np.asarray(psi_rad, dtype=float)), t)
        vy = np.zeros_like(vx)
    else:
        vy, r = np.asarray(vy_mps, dtype=float), np.asarray(yaw_rate_radps, dtype=float)
    return np.gradient(vx, t) - r * vy, np.gradient(vy, t) + r * vx, np.gradient(r, t)


def coloured_path(x_m, y_m, values, lo: float, hi: float, closed: bool, z_m: float = 0.08, cmap: str = "viridis"):
    """Line segments (k, 2, 3) along the points (x, y) at height z_m and their colours (k, 2, 3) by
    ``values`` mapped from [lo, hi] through ``cmap`` (a closed path joins its last point to the first)."""
    xy = np.column_stack([np.asarray(x_m, float), np.asarray(y_m, float)])
    col = _scene.colormap(np.asarray(values, dtype=float), lo, hi, cmap)
    if closed:
        col = np.vstack([col, col[:1]])
    return polyline_segments(xy, z_m, closed), np.stack([col[:-1], col[1:]], axis=1)


def marked_runs(x_m, y_m, mask, z_m: float = 0.25) -> np.ndarray:
    """Line segments (k, 2, 3) joining consecutive points that are both flagged in ``mask``."""
    m = np.asarray(mask, dtype=bool)
    both = m[:-1] & m[1:]
    seg = polyline_segments(np.column_stack([np.asarray(x_m, float), np.asarray(y_m, float)]), z_m, False)
    return seg[both]


def yaw_quaternion(psi_rad: float) -> tuple[float, float, float, float]:
    """wxyz quaternion of a rotation by psi about +z."""
    return (math.cos(psi_rad / 2.0), 0.0, 0.0, math.sin(psi_rad / 2.0))


def speed_trail(
    replay: ReplayData, t: float, vmax_mps: float, max_points: int = 1500
) -> tuple[np.ndarray, np.ndarray] | None:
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


def polyline_segments(xy: np.ndarray, z: float, closed: bool) -> np.ndarray:
    p = np.column_stack([np.asarray(xy, float), np.full(len(xy), z)])
    if closed:
        p = np.vstack([p, p[:1]])
    return np.stack([p[:-1], p[1:]], axis=1).astype(np.float32)


class ReplayStore:
    """Named replays and their tracks, shared by every tab.

    With a :class:`~nearlimits.services.ReplayRegistry` (the Runtime's), every replay a front end
    registers (an API drive job, the viewer's Drive button, a script) is added here as it arrives.
    ``track_loader(name)`` finds the Track of a replay that did not bring its own (a replay file
    naming 'Spielberg'); ``listeners`` are called with no argument after each addition.
    """

    def __init__(self, registry: ReplayRegistry | None = None, track_loader: Callable[[str | None], Any] | None = None):
        self._track_loader = track_loader
        self._lock = threading.Lock()
        self._replays: dict[str, ReplayData] = {}
        self._replay_tracks: dict[str, Any] = {}
        self._tracks: dict[str | None, Any] = {}
        self.listeners: list[Callable[[], None]] = []
        self.registry = registry
        if registry is not None:
            registry.listeners.append(self._registered)
            for entry in registry.entries():
                self._registered(entry)

    def _registered(self, entry: ReplayEntry) -> None:
        try:
            self.add(entry.name, entry.replay, track=entry.track)
        except ParameterError:
            pass  # a malformed replay from elsewhere is not the viewer's to show

    def close(self) -> None:
        """Stop following the registry."""
        if self.registry is not None:
            try:
                self.registry.listeners.remove(self._registered)
            except ValueError:
                pass

    def track(self, name: str | None):
        """The Track for a name (None: the default circuit), or None when it cannot be loaded."""
        if self._track_loader is None:
            return None
        with self._lock:
            if name in self._tracks:
                return self._tracks[name]
        try:
            tr = self._track_loader(name)
        except (NearLimitsError, OSError):  # a missing track only means the replay is drawn on a grid
            tr = None
        with self._lock:
            self._tracks[name] = tr
        return tr

    def track_of(self, replay: ReplayData | None):
        """The Track a replay was driven on (the one it came with, else by its track name)."""
        if replay is None:
            return self.track(None)
        with self._lock:
            if replay.name in self._replay_tracks:
                return self._replay_tracks[replay.name]
        return self.track(replay.track)

    def add(self, name: str, replay: Mapping[str, Any] | ReplayData, track=None) -> ReplayData:
        """Validate and store a replay under name (replacing one of the same name)."""
        if not isinstance(replay, ReplayData):
            if track is None and isinstance(replay, Mapping):
                track = self.track(replay.get("track"))
            replay = ReplayData.from_dict(replay, name, track)
        with self._lock:
            self._replays[name] = replay
            if track is not None:
                self._replay_tracks[name] = track
            listeners = list(self.listeners)
        for cb in listeners:
            try:
                cb()
            except Exception:  # noqa: BLE001 - one tab's failure must not stop the others' updates (a closed tab)
                pass
        return replay

    def names(self) -> tuple[str, ...]:
        with self._lock:
            return tuple(self._replays)

    def get(self, name: str) -> ReplayData | None:
        with self._lock:
            return self._replays.get(name)
