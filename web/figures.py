"""The paper's Figs. 2-7 drawn with matplotlib (Agg, no display): drawing only, data comes in.

Each function takes arrays (accelerations a_X, a_Y in m/s^2, a_psi in rad/s^2) and returns a
matplotlib Figure; :func:`save` writes a compact PNG.
"""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from nearlimits.core.geometry import boundary_2d  # noqa: E402

_PLANES = (
    ((0, 1), "$a_X$ (m/s$^2$)", "$a_Y$ (m/s$^2$)", "Lateral vs. longitudinal"),
    ((0, 2), "$a_X$ (m/s$^2$)", r"$a_\psi$ (rad/s$^2$)", "Yaw vs. longitudinal"),
    ((1, 2), "$a_Y$ (m/s$^2$)", r"$a_\psi$ (rad/s$^2$)", "Yaw vs. lateral"),
)


def envelope_figure(
    groups: Sequence[tuple[str, np.ndarray]],
    title: str,
    ellipse: tuple[float, float] | None = None,
    kind: str = "concave",
):
    """Three stacked panels (the paper's (a), (b), (c)) with one boundary per labelled cloud.

    ``kind`` is the boundary (see :func:`nearlimits.core.geometry.boundary_2d`); ``ellipse``
    (alpha, beta) in m/s^2 is overlaid in red on the (a_X, a_Y) panel, as in the paper's Fig. 6.
    """
    fig, axes = plt.subplots(3, 1, figsize=(6.0, 9.0), constrained_layout=True)
    colours = plt.cm.viridis(np.linspace(0.0, 0.85, max(1, len(groups))))
    for (cols, xlabel, ylabel, name), ax in zip(_PLANES, axes, strict=True):
        for (label, accel), colour in zip(groups, colours, strict=True):
            poly = boundary_2d(np.asarray(accel)[:, list(cols)], kind)
            ax.plot(poly[:, 0], poly[:, 1], color=colour, lw=1.4, label=label)
        if ellipse is not None and cols == (0, 1):
            t = np.linspace(0, 2 * np.pi, 200)
            ax.plot(
                ellipse[0] * np.cos(t),
                ellipse[1] * np.sin(t),
                "r--",
                lw=1.2,
                label=f"ellipse fit ({ellipse[0]:.2f}, {ellipse[1]:.2f})",
            )
        ax.set_xlabel(xlabel)
        ax.set_ylabel(ylabel)
        ax.set_title(name, fontsize=10)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="upper left", ncol=2)
    fig.suptitle(title, fontsize=11)
    return fig


def density_figure(accel_dry: np.ndarray, accel_icy: np.ndarray, mu_dry: float = 1.0, mu_icy: float = 0.3):
    """The paper's Fig. 5: the sampled points in the (a_X, a_Y) plane on dry and icy road."""
    fig, axes = plt.subplots(1, 2, figsize=(9.0, 4.0), constrained_layout=True)
    for ax, accel, mu in zip(axes, (accel_dry, accel_icy), (mu_dry, mu_icy), strict=True):
        a = np.asarray(accel)
        ax.scatter(a[:, 0], a[:, 1], s=1.0, alpha=0.35, color="tab:blue", rasterized=True, linewidths=0)
        ax.set_xlabel("$a_X$ (m/s$^2$)")
        ax.set_ylabel("$a_Y$ (m/s$^2$)")
        ax.set_title(f"$\\mu$ = {mu:g}, {a.shape[0]} samples", fontsize=10)
        ax.grid(alpha=0.3)
    fig.suptitle("Accelerations of uniformly sampled controls (different scales)", fontsize=11)
    return fig


def ax_bounds_figure(v_mps, ax_min_sampled, ax_max_sampled, ours, paper):
    """The paper's Fig. 7: sampled a_X^min / a_X^max against v_x0 with both polynomial fits.

    ``ours`` and ``paper`` are ConvexApproximation objects (anything with ax_min(v), ax_max(v)).
    """
    v = np.asarray(v_mps, dtype=float)
    grid = np.linspace(v.min(), v.max(), 100)
    fig, axes = plt.subplots(2, 1, figsize=(6.0, 5.0), sharex=True, constrained_layout=True)
    for ax, sampled, fn, name in (
        (axes[0], ax_max_sampled, "ax_max", "$a_X^{max}$"),
        (axes[1], ax_min_sampled, "ax_min", "$a_X^{min}$"),
    ):
        ax.plot(v, sampled, "o", color="k", ms=4, label=f"sampled {name}")
        ax.plot(grid, getattr(ours, fn)(grid), "--", color="tab:blue", label="our fit")
        ax.plot(grid, getattr(paper, fn)(grid), ":", color="tab:red", lw=1.6, label="paper's fit")
        ax.set_ylabel(f"{name} (m/s$^2$)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[1].set_xlabel("$v_{x,0}$ (m/s)")
    fig.suptitle("Longitudinal acceleration bounds against initial speed", fontsize=11)
    return fig


def save(fig, path, dpi: int = 90) -> None:
    """Write a PNG (small: the docs keep each under 300 KB) and free the figure."""
    fig.savefig(path, dpi=dpi)
    plt.close(fig)


__all__ = ["envelope_figure", "density_figure", "ax_bounds_figure", "save"]
