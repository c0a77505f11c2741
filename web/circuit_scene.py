"""The circuit view's scene nodes: the track (surface, edges, centre line), the cars, the obstacles and
the race-line / check overlay, under one root of a tab's scene (track metres: X east, Y north, z up).

:class:`LineOverlay` is the overlay's own small panel: a choice among the Runtime's race lines and
checked trajectories (``services.racelines.RaceLineRegistry``), a toggle, the drawn line (a race
line coloured by its QSS speed; a checked trajectory coloured by its envelope usage, the pieces
over 100 % raised in red and labelled with their arc length), planned against achieved speed over
s, and the g-g plot of the tab's replay over the approximation (``web.drive_figures``).
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from nearlimits.core import NearLimitsError
from nearlimits.core.approximation import paper_approximation
from nearlimits.core.vehicle import berline
from nearlimits.services import QueueFull, racelines

from .replays import ReplayData, coloured_path, marked_runs, polyline_segments, track_surface

NONE = "(none)"
USAGE_COLOUR_MAX = 1.0
"""Usage at the top of the check's colour scale (purple 0 ... yellow 100 %; above it: red marks)."""
MAX_LABELS = 20
"""Infeasible pieces labelled one by one (all are drawn)."""
_PLAIN_X = {"x": {"time": False}}

CAR_LENGTH_M = 4.7
"""Body length drawn for the car, m (a sedan; the model itself has no body length)."""
CAR_WIDTH_M = 1.8
CAR_HEIGHT_M = 1.4
CAR_COLORS = ((40, 110, 230), (240, 120, 30))
"""Car A (blue) and car B (orange)."""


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
        self.overlay: dict[str, Any] = {}
        """The race line or checked trajectory's nodes (by name)."""
        self.extent = (0.0, 0.0, 100.0)

    def draw_overlay(self, kind: str | None, result: Mapping[str, Any] | None) -> None:
        """Draw a race line ('raceline': coloured by QSS speed) or a checked trajectory ('check':
        coloured by usage, pieces over 100 % raised in red and labelled), replacing the last one;
        None removes it."""
        for h in self.overlay.values():
            h.remove()
        self.overlay = {}
        if result is None:
            return
        r, p = self.root, result["points"]
        if kind == "raceline":
            v = np.asarray(p["v_mps"], float)
            seg, col = coloured_path(p["x_m"], p["y_m"], v, float(v.min()), float(v.max()), closed=True)
        else:
            usage = np.asarray([np.nan if u is None else u for u in p["usage"]], float)
            closed = bool(result["trajectory"]["closed"])
            seg, col = coloured_path(p["x_m"], p["y_m"], usage, 0.0, USAGE_COLOUR_MAX, closed=closed)
            marks = marked_runs(p["x_m"], p["y_m"], usage > 1.0)
            if len(marks):
                self.overlay["over"] = self.scene.add_line_segments(
                    f"{r}/overlay/over", points=marks, colors=(230, 30, 30), thickness=7.0, thickness_units="screen"
                )
            for k, sg in enumerate(result["segments"][:MAX_LABELS]):
                i = int(np.argmin(np.abs(np.asarray(p["s_m"], float) - sg["peak_s_m"])))
                text = f"s = {sg['peak_s_m']:.0f} m: {100 * sg['peak_usage']:.0f} % {sg['constraint']}"
                self.overlay[f"label{k}"] = self.scene.add_label(
                    f"{r}/overlay/label{k}", text, position=(float(p["x_m"][i]), float(p["y_m"][i]), 2.5)
                )
        self.overlay["line"] = self.scene.add_line_segments(
            f"{r}/overlay/line", points=seg, colors=col, thickness=3.0, thickness_units="screen"
        )

    def draw_track(self, track, replays: list[ReplayData]) -> None:
        r = self.root
        if track is not None:
            v, f = track_surface(track)
            self.scene.add_mesh_simple(
                f"{r}/track/surface",
                vertices=v.astype(np.float32),
                faces=f,
                color=(70, 72, 78),
                side="double",
                cast_shadow=False,
                receive_shadow=False,
            )
            for name, edge, color in (
                ("left", track.left_edge, (235, 235, 235)),
                ("right", track.right_edge, (220, 60, 60)),
            ):
                self.scene.add_line_segments(
                    f"{r}/track/{name}",
                    points=polyline_segments(np.asarray(edge), 0.03, True),
                    colors=color,
                    thickness=2.0,
                    thickness_units="screen",
                )
            centre = np.column_stack([track.x_m, track.y_m])
            self.scene.add_line_segments(
                f"{r}/track/centre",
                points=polyline_segments(centre, 0.02, True)[::2],
                colors=(150, 150, 150),
                thickness=1.0,
                thickness_units="screen",
            )
            xy = np.vstack([track.left_edge, track.right_edge])
        else:
            xy = np.vstack([np.column_stack([rp.x_m, rp.y_m]) for rp in replays]) if replays else np.zeros((1, 2))
            self.scene.add_grid(
                f"{r}/track/grid",
                width=float(np.ptp(xy[:, 0]) + 40),
                height=float(np.ptp(xy[:, 1]) + 40),
                position=(float(xy[:, 0].mean()), float(xy[:, 1].mean()), 0.0),
            )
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
            car = self.scene.add_box(
                f"{r}/car{k}",
                color=color,
                dimensions=(CAR_LENGTH_M, CAR_WIDTH_M, CAR_HEIGHT_M),
                position=(rp.x_m[0], rp.y_m[0], CAR_HEIGHT_M / 2),
            )
            # The cabin: a smaller box on top makes the body read as a car and shows the heading.
            self.scene.add_box(
                f"{r}/car{k}/cabin",
                color=(200, 220, 240),
                dimensions=(CAR_LENGTH_M * 0.45, CAR_WIDTH_M * 0.85, CAR_HEIGHT_M * 0.5),
                position=(-0.3, 0.0, CAR_HEIGHT_M * 0.55),
            )
            label = self.scene.add_label(f"{r}/car{k}/label", rp.name, position=(0.0, 0.0, 3.0))
            self.cars.append(car)
            self.labels.append(label)
            for j, (ox, oy, orad) in enumerate(rp.obstacles):
                # viser turns its cylinder so the axis is local z: it stands upright on the track.
                self.extras.append(
                    self.scene.add_cylinder(
                        f"{r}/obstacles{k}/{j}", radius=orad, height=1.5, color=(230, 200, 40), position=(ox, oy, 0.75)
                    )
                )


class LineOverlay:
    """The overlay's controls in a circuit tab (see the module doc). ``runtime``: the Runtime whose
    race-line registry it shows (None: nothing to choose); ``context()``: the tab folder's context,
    entered to add elements from another thread; ``track_of()``: (Track, track id, client) of the
    tab's chosen circuit, for the race-line button (None: no button)."""

    def __init__(
        self, gui, view: CircuitScene, runtime=None, context: Callable[[], Any] = contextlib.nullcontext, track_of=None
    ):
        self.gui, self.view, self.runtime, self._context = gui, view, runtime, context
        self.registry = registry = runtime.racelines if runtime is not None else None
        self._track_of = track_of
        names = tuple(e.name for e in registry.entries()) if registry is not None else ()
        with self._context():
            self.choice = gui.add_dropdown("Race line / check", options=(NONE, *names), initial_value=NONE)
            self.show = gui.add_checkbox("Show race line / check", initial_value=True)
            self.compute_button = gui.add_button(
                "Race line of the track (min-curvature)", disabled=runtime is None or track_of is None
            )
            self.legend = gui.add_markdown("")
            self.plot = gui.add_uplot(
                (np.zeros(2), np.zeros(2)), ({"label": "s [m]"}, {"label": "-"}), title="speed [m/s] over s [m]",
                aspect=1.6, scales=_PLAIN_X,
            )  # fmt: skip
            blank = np.full((8, 8, 3), 255, np.uint8)
            self.gg = gui.add_image(blank, label="g-g of replay A (paper approximation, mu 1)")
        self.gg_summary: dict | None = None
        """Counts inside / outside the approximation of the last g-g drawn (``GGPoints.summary``)."""
        self.choice.on_update(lambda _e: self.draw())
        self.show.on_update(lambda _e: self.draw())
        self.compute_button.on_click(lambda _e: self.compute())
        if registry is not None:
            registry.listeners.append(self._registered)

    def compute(self):
        """Submit a race-line job (min-curvature, the berline, the paper's approximation, mu 1) for
        the tab's circuit; the finished line is offered and drawn. Returns the job, or None when it
        was refused (the legend says why)."""
        if self.runtime is None or self._track_of is None or self.compute_button.disabled:
            return None
        try:
            track, track_id, client = self._track_of()
            inputs = racelines.RaceLineInputs(track, berline(), paper_approximation(), track_id=track_id)
            job = racelines.submit(self.runtime, inputs, client)
        except QueueFull as exc:  # the API's 429, in the panel
            self.legend.content = f"**Race line refused:** jobs: {exc}"
            return None
        except (NearLimitsError, KeyError) as exc:
            self.legend.content = f"**Race line refused:** {exc}"
            return None
        self.legend.content = f"Race-line job {job.id[:8]} queued for {track.name}: drawn when it finishes"
        return job

    def close(self) -> None:
        if self.registry is not None:
            with contextlib.suppress(ValueError):
                self.registry.listeners.remove(self._registered)

    def _registered(self, entry) -> None:
        """A new race line or check: offer it and show it."""
        self.choice.options = (NONE, *(e.name for e in self.registry.entries()))
        self.choice.value = entry.name
        self.draw()

    def selected(self):
        """The chosen registry entry, or None."""
        name = str(self.choice.value)
        return self.registry.get(name) if self.registry is not None and name != NONE else None

    def draw(self) -> None:
        """Draw the chosen entry (or nothing when the toggle is off) and its speed plot."""
        entry = self.selected()
        shown = entry if entry is not None and self.show.value else None
        self.view.draw_overlay(None if shown is None else shown.kind, None if shown is None else shown.result)
        if entry is None:
            self.legend.content = ""
            return
        res, p = entry.result, entry.result["points"]
        if entry.kind == "raceline":
            v = np.asarray(p["v_mps"], float)
            self.legend.content = (
                f"**{entry.name}**: QSS lap {res['lap_time_s']:.2f} s "
                f"(centreline {res['centreline_lap_time_s']:.2f} s); "
                f"colour: QSS speed, purple {v.min():.0f} … yellow {v.max():.0f} m/s"
            )
            series = [("QSS speed", p["v_mps"], "#2f6ee6")]
        else:
            n_over = len(res["segments"])
            self.legend.content = (
                f"**{entry.name}**: colour: usage of the limits, purple 0 … yellow 100 %; red: {n_over} piece(s) "
                f"over 100 % ({100 * res['over_limit_share']:.1f} % of the length)"
            )
            series = [("planned", p["v_mps"], "#2f6ee6")]
            if "v_achieved_mps" in p:
                series.append(("achieved", [np.nan if v is None else v for v in p["v_achieved_mps"]], "#f0781e"))
        self._plot(np.asarray(p["s_m"], float), series)

    def _plot(self, s_m: np.ndarray, series) -> None:
        """Rebuild the speed plot in place (its series count changes)."""
        step = max(1, len(s_m) // 1500)
        data = (s_m[::step], *(np.asarray(v, float)[::step] for _, v, _ in series))
        spec = ({"label": "s [m]"}, *({"label": name, "stroke": c, "width": 1.5} for name, _, c in series))
        order = self.plot.order
        self.plot.remove()
        with self._context():
            self.plot = self.gui.add_uplot(
                data, spec, title="speed [m/s] over s [m]", aspect=1.6, order=order, scales=_PLAIN_X
            )

    def show_gg(self, replay: ReplayData | None) -> None:
        """Draw the g-g plot of ``replay`` (the paper's approximation, the berline, mu 1: what the
        viewer's Drive button uses) in the plot area; nothing without a replay."""
        if replay is None or replay.ax_mps2 is None:
            return
        from .drive_figures import GGPoints, gg_image  # matplotlib only when a figure is drawn

        approx = paper_approximation()
        pts = GGPoints.from_arrays(
            replay.ax_mps2, replay.ay_mps2, replay.apsi_radps2, replay.vx_mps, approx, berline(), 1.0
        )
        self.gg.image = gg_image(pts, approx)
        self.gg_summary = pts.summary()
