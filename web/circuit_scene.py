"""The circuit view's scene nodes: the track (surface, edges, centre line), the cars and the obstacles,
under one root of a tab's scene (track metres: X east, Y north, z up)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .replays import ReplayData, polyline_segments, track_surface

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
        self.extent = (0.0, 0.0, 100.0)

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
