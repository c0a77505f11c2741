"""Figures of the closed-loop comparison (the paper's Figs. 8 and 9) and the g-g plot of a lap over
the convex approximation, drawn with matplotlib (Agg).

Drawing only: the inputs are the metrics and replay dicts written by ``nearlimits drive`` /
``compare`` (``nearlimits.core.closed_loop.drive``). The g-g plot's usage is the trajectory
check's (``core.trajectory_check.usage_matrix``: the ellipse, the a_X bounds, the polytope rows
with the yaw acceleration, the car's braking), so a point counted outside here is one the check
would flag.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from nearlimits.core import VehicleParams  # noqa: E402
from nearlimits.core.approximation import ConvexApproximation, paper_approximation  # noqa: E402
from nearlimits.core.tracking import braking_capability  # noqa: E402
from nearlimits.core.trajectory_check import usage_matrix  # noqa: E402
from nearlimits.core.vehicle import GRAVITY_MPS2, berline  # noqa: E402

from .replays import body_accelerations  # noqa: E402

_COLOURS = {"2di": "#d62728", "kinematic": "#1f77b4"}
_LABELS = {"2di": "proposed (constrained double integrator)", "kinematic": "kinematic bicycle"}


def _save(fig, path: str | Path) -> Path:
    """Write a figure as PNG (creating the folder) and free it."""
    fig.tight_layout()
    p = Path(path)
    p.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(p)
    plt.close(fig)
    return p


def speed_figure(runs: Mapping[str, Mapping], path: str | Path, title: str = "") -> Path:
    """Fig. 8: plant speed against distance for each planner, with the 1 g curve speed sqrt(g/|kappa|).

    ``runs`` maps a planner name to its metrics dict (``speed_profile`` with s_m, v_mps, track_s_m,
    v_1g_mps). The 1 g curve is drawn over the distance the runs covered.
    """
    fig, ax = plt.subplots(figsize=(9.0, 3.6), dpi=110)
    s_max = 0.0
    v_top = 0.0
    ref = None
    for name, m in runs.items():
        sp = m["speed_profile"]
        s, v = np.asarray(sp["s_m"]), np.asarray(sp["v_mps"])
        if s.size:
            s_max = max(s_max, float(s.max()))
            v_top = max(v_top, float(v.max()))
        ax.plot(s, v, color=_COLOURS.get(name, None), lw=1.3, label=_LABELS.get(name, name))
        ref = ref or sp
    if ref is not None and s_max > 0:
        ts, v1 = np.asarray(ref["track_s_m"]), np.asarray(ref["v_1g_mps"])
        length = float(ts[-1] + (ts[1] - ts[0])) if ts.size > 1 else 1.0
        start = float(runs[next(iter(runs))].get("start_s_m", 0.0))
        d = np.arange(0.0, s_max, max(0.5, length / len(ts)))
        v1d = np.interp((d + start) % length, ts, v1, period=length)
        ax.plot(d, v1d, color="0.35", lw=1.0, ls="--", label=r"1 g curve speed $\sqrt{g/|\kappa|}$")
    ax.set_ylim(0.0, max(10.0, 1.25 * v_top))
    ax.set_xlim(0.0, max(1.0, s_max))
    ax.set_xlabel("distance along the centreline (m)")
    ax.set_ylabel("speed (m/s)")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    ax.set_title(title or "Fig. 8: achieved speed, both planners", fontsize=10)
    return _save(fig, path)


def compute_time_figure(
    runs: Mapping[str, Mapping], path: str | Path, deadline_ms: float = 100.0, title: str = ""
) -> Path:
    """Fig. 9: compute time of every replan (with obstacles) against time, deadline as a line.

    ``runs`` maps a planner name to its metrics dict (``compute_time`` with t_s, compute_ms,
    success, missed). Failed solves are marked with crosses.
    """
    fig, ax = plt.subplots(figsize=(9.0, 3.2), dpi=110)
    top = deadline_ms
    for name, m in runs.items():
        ct = m["compute_time"]
        t, c = np.asarray(ct["t_s"]), np.asarray(ct["compute_ms"])
        ok = np.asarray(ct["success"], bool)
        if c.size:
            top = max(top, float(c.max()))
        colour = _COLOURS.get(name, None)
        ax.plot(
            t,
            c,
            color=colour,
            lw=0.9,
            label=f"{_LABELS.get(name, name)} (median {np.median(c) if c.size else 0:.1f} ms)",
        )
        if np.any(~ok):
            ax.plot(t[~ok], c[~ok], "x", color=colour, ms=5, label=f"{name}: solver failure")
    ax.axhline(deadline_ms, color="k", lw=1.0, ls="--", label=f"deadline ({deadline_ms:g} ms)")
    ax.set_ylim(0.0, 1.1 * top)
    ax.set_xlabel("time (s)")
    ax.set_ylabel("compute time per replan (ms)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper right", fontsize=8)
    ax.set_title(title or "Fig. 9: MPC compute time with obstacles", fontsize=10)
    return _save(fig, path)


def table1_markdown(rows: Sequence[Mapping]) -> str:
    """Table I as Markdown from rows of {planner, obstacles, metrics}; the paper's values beside."""
    paper = {"2di": ("59.8", "0.25", "0.70"), "kinematic": ("57.8", "0.16", "0.95")}
    lines = [
        "| model | obstacles | mean comp. time (ms) | median / p95 / max (ms) | missed deadlines "
        "| RMS lat. error (m) | max lat. error (m) | lap/segment time (s) | max a_y (g) | violations | collisions "
        "| paper: time / RMS / max |",
        "| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |",
    ]
    for r in rows:
        m = r["metrics"]
        st = m["solve_time_ms"]
        p = paper.get(r["planner"], ("-", "-", "-"))
        t = m.get("lap_time_s") or (m["sim_time_s"] if m["completed"] else None)
        lines.append(
            f"| {_LABELS.get(r['planner'], r['planner'])} | {'yes' if r['obstacles'] else 'no'} | {st['mean']:.1f} | "
            f"{st['median']:.1f} / {st['p95']:.1f} / {st['max']:.1f} | {m['missed_deadlines']} / {m['replans']} | "
            f"{m['rms_lateral_error_m']:.3f} | {m['max_lateral_error_m']:.3f} | "
            f"{f'{t:.2f}' if t is not None else 'not completed'} | {m['max_lateral_accel_g']:.2f} | "
            f"{m['track_violations']} | {m['collisions']} | {p[0]} ms / {p[1]} m / {p[2]} m |"
        )
    return "\n".join(lines) + "\n"


__all__ = [
    "GGPoints",
    "compute_time_figure",
    "gg_figure",
    "gg_image",
    "gg_lap_figure",
    "lap_window",
    "speed_figure",
    "table1_markdown",
]


# ------------------------------------------------------------------------------------------- g-g
GG_SPEEDS_MPS = (10.0, 25.0, 40.0)
"""Speeds at which the approximation's a_X bounds are drawn, m/s."""


def lap_window(metrics: Mapping) -> tuple[float, float] | None:
    """(start, end) time in s of the run's flying lap (the last of two or more laps, else the first),
    from ``lap_times_s``; None when no lap was completed (then the whole run is plotted)."""
    laps = list(metrics.get("lap_times_s") or ())
    if not laps:
        return None
    ends = np.cumsum(laps)
    return (float(ends[-2]), float(ends[-1])) if len(laps) >= 2 else (0.0, float(ends[0]))


@dataclasses.dataclass(frozen=True, eq=False)
class GGPoints:
    """Body-frame CoM accelerations of a lap and where they stand against the approximation."""

    ax_mps2: np.ndarray
    ay_mps2: np.ndarray
    apsi_radps2: np.ndarray
    v_mps: np.ndarray
    """Speed, m/s."""
    usage: np.ndarray
    """Worst usage of the approximation's constraints (and the car's braking) at each point."""
    friction_usage: np.ndarray
    """Friction-circle usage hypot(a_x, a_y) / (mu g)."""
    mu: float

    @classmethod
    def from_arrays(cls, ax, ay, apsi, v, approximation: ConvexApproximation, vehicle: VehicleParams, mu: float):
        """Points (m/s^2, rad/s^2, m/s) judged against ``approximation`` scaled to ``mu``."""
        ax, ay, apsi, v = (np.nan_to_num(np.asarray(a, dtype=float)) for a in (ax, ay, apsi, v))
        approx = approximation.at_friction(mu)
        use = usage_matrix(np.column_stack([ax, ay, apsi]), v, approx, braking_capability(vehicle, mu), vehicle)
        return cls(ax, ay, apsi, v, use.max(axis=1), np.hypot(ax, ay) / (mu * GRAVITY_MPS2), float(mu))

    @classmethod
    def from_replay(cls, replay: Mapping, approximation, vehicle, mu: float, window=None) -> GGPoints:
        """The points of a replay dict (``t_s, vx, vy, yaw_rate, psi``) inside ``window`` (s, or all)."""
        t = np.asarray(replay["t_s"], dtype=float)
        ax, ay, apsi = body_accelerations(t, replay["vx"], replay.get("vy"), replay.get("yaw_rate"), replay["psi"])
        vy = replay.get("vy")
        v = np.hypot(np.asarray(replay["vx"], float), np.zeros(len(t)) if vy is None else np.asarray(vy, float))
        sel = slice(None) if window is None else (t >= window[0]) & (t <= window[1])
        return cls.from_arrays(ax[sel], ay[sel], apsi[sel], v[sel], approximation, vehicle, mu)

    def summary(self) -> dict:
        """Counts inside / outside the approximation and the friction-circle usage (mean, p95, max, time share
        above 0.9)."""
        f = self.friction_usage
        return {
            "points": int(len(f)),
            "inside": int(np.sum(self.usage <= 1.0)),
            "outside": int(np.sum(self.usage > 1.0)),
            "friction_usage_mean": float(f.mean()) if f.size else 0.0,
            "friction_usage_p95": float(np.percentile(f, 95)) if f.size else 0.0,
            "friction_usage_max": float(f.max()) if f.size else 0.0,
            "share_above_0_9": float(np.mean(f > 0.9)) if f.size else 0.0,
        }


def _draw_gg(ax, pts: GGPoints, approximation: ConvexApproximation, speeds_mps, title: str) -> None:
    """The g-g picture on ``ax``: points by speed, outside ones ringed, the ellipse with each speed's
    a_X bounds, the friction circle mu g."""
    a = approximation.at_friction(pts.mu)
    sc = ax.scatter(pts.ay_mps2, pts.ax_mps2, c=pts.v_mps, s=4, cmap="viridis", lw=0, zorder=3)
    out = pts.usage > 1.0
    if np.any(out):
        ax.scatter(pts.ay_mps2[out], pts.ax_mps2[out], s=18, facecolors="none", edgecolors="#d62728", lw=0.7,
                   zorder=4, label="outside the approximation")  # fmt: skip
    ay = np.linspace(-a.beta_mps2, a.beta_mps2, 201)
    root = np.sqrt(np.clip(1.0 - (ay / a.beta_mps2) ** 2, 0.0, None))
    for k, v in enumerate(speeds_mps):
        vf = float(np.clip(v, *a.v_range_mps))
        hi = np.minimum(a.alpha_mps2 * root, float(a.ax_max(vf)))
        lo = np.maximum(-a.alpha_mps2 * root, float(a.ax_min(vf)))
        style = dict(color=f"{0.15 + 0.25 * k:.2f}", lw=1.0, ls=("-", "--", ":")[k % 3])
        ax.plot(ay, hi, label=f"approximation at {v:g} m/s", **style)
        ax.plot(ay, lo, **style)
    th = np.linspace(0.0, 2 * np.pi, 241)
    g = pts.mu * GRAVITY_MPS2
    ax.plot(g * np.cos(th), g * np.sin(th), color="#1f77b4", lw=0.8, alpha=0.6, label=f"friction circle {pts.mu:g} g")
    s = pts.summary()
    ax.set_title(
        f"{title or 'g-g'}\n{s['inside']} of {s['points']} points inside the approximation at mu {pts.mu:g}; "
        f"friction circle used {100 * s['friction_usage_mean']:.0f} % on average, "
        f"{100 * s['share_above_0_9']:.0f} % of the time above 90 %",
        fontsize=8,
    )
    ax.set_xlabel("lateral acceleration a_y (m/s²)")
    ax.set_ylabel("longitudinal acceleration a_x (m/s²)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=7)
    ax.figure.colorbar(sc, ax=ax, label="speed (m/s)", shrink=0.8)


def gg_figure(pts: GGPoints, approximation, path: str | Path, title: str = "", speeds_mps=GG_SPEEDS_MPS):
    """Write the g-g plot of ``pts`` over ``approximation`` as PNG; returns (path, :meth:`GGPoints.summary`)."""
    fig, ax = plt.subplots(figsize=(7.0, 6.0), dpi=110)
    _draw_gg(ax, pts, approximation, speeds_mps, title)
    return _save(fig, path), pts.summary()


def gg_image(pts: GGPoints, approximation, width_px: int = 640, speeds_mps=GG_SPEEDS_MPS) -> np.ndarray:
    """The g-g plot as an RGB image (h, w, 3) uint8, for the circuit view's plot area."""
    fig, ax = plt.subplots(figsize=(6.4, 5.6), dpi=width_px / 6.4)
    _draw_gg(ax, pts, approximation, speeds_mps, "")
    fig.tight_layout()
    fig.canvas.draw()
    rgb = np.asarray(fig.canvas.buffer_rgba())[:, :, :3].copy()
    plt.close(fig)
    return rgb


def gg_lap_figure(run: Mapping, inputs, path: str | Path) -> dict:
    """The g-g plot (PNG at ``path``) of one run (``{"planner", "metrics", "replay"}`` of the drive
    service) driven with ``inputs`` (``services.DriveInputs``: its approximation, vehicle and mu):
    its flying lap (:func:`lap_window`), or the whole run without a lap. Returns the counts."""
    approx = inputs.approximation if inputs.approximation is not None else paper_approximation()
    vehicle = inputs.vehicle if inputs.vehicle is not None else berline()
    window = lap_window(run["metrics"])
    laps = len(run["metrics"].get("lap_times_s") or ())
    part = "whole run" if window is None else ("flying lap" if laps >= 2 else "first lap")
    pts = GGPoints.from_replay(run["replay"], approx, vehicle, inputs.mu, window)
    title = f"g-g: {run.get('planner', 'closed loop')} planner, {part} on {inputs.track.name}"
    return gg_figure(pts, approx, path, title)[1]
