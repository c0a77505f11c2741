"""Figures of the closed-loop comparison (the paper's Figs. 8 and 9), drawn with matplotlib (Agg).

Drawing only: the inputs are the metrics dicts written by ``nearlimits drive`` / ``compare``
(``nearlimits.core.closed_loop.drive``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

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


__all__ = ["speed_figure", "compute_time_figure", "table1_markdown"]
