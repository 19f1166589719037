"""Sketch-navigation figures: believed paths over the sketch, true paths over the world, scales over time."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from toponav.maps.grid import OccupancyGrid  # noqa: E402
from toponav.viz.maps import crop_to, known_bounds, plot_grid, save_figure  # noqa: E402


def _names(ax, places: dict[str, np.ndarray]) -> None:
    for name, xy in places.items():
        ax.plot(xy[0], xy[1], "*", color="tab:purple", ms=8, zorder=5)
        ax.annotate(name, (xy[0], xy[1]), fontsize=7, xytext=(4, 4), textcoords="offset points", zorder=6)


def plot_sketch_runs(
    path: str | Path,
    *,
    world: OccupancyGrid,
    sketch: OccupancyGrid,
    places_world: dict[str, np.ndarray],
    places_sketch: dict[str, np.ndarray],
    truths: Sequence[np.ndarray],
    estimates: Sequence[np.ndarray],
    success: Sequence[bool],
    title: str = "",
) -> None:
    """Two panels: the sketch with the estimated trajectories, the world with the true ones.

    Parameters
    ----------
    truths
        ``(K, 3)`` true poses ``T_world_base`` per run.
    estimates
        ``(K, 3)`` estimated poses ``T_map_base`` (sketch frame) per run, NaN where none.
    success
        Whether each run reached its goal: green when it did, red when not.
    """
    wb, sb = known_bounds(world), known_bounds(sketch)
    aspect = max((wb[3] - wb[2]) / max(wb[1] - wb[0], 1e-9), (sb[3] - sb[2]) / max(sb[1] - sb[0], 1e-9))
    fig, (ax_s, ax_w) = plt.subplots(1, 2, figsize=(14, min(7 * aspect, 14) + 1.0), layout="constrained")
    plot_grid(ax_s, sketch)
    plot_grid(ax_w, world)
    ax_s.set_title("sketch: estimated trajectories")
    ax_w.set_title("world: true trajectories")
    for est, tru, ok in zip(estimates, truths, success, strict=True):
        color = "tab:green" if ok else "tab:red"
        if len(est):
            ax_s.plot(est[:, 0], est[:, 1], "-", color=color, lw=0.8, alpha=0.6)
        if len(tru):
            ax_w.plot(tru[:, 0], tru[:, 1], "-", color=color, lw=0.8, alpha=0.6)
    _names(ax_s, places_sketch)
    _names(ax_w, places_world)
    n_ok = int(sum(bool(s) for s in success))
    for ax in (ax_s, ax_w):
        ax.plot([], [], "-", color="tab:green", label=f"reached ({n_ok})")
        ax.plot([], [], "-", color="tab:red", label=f"failed ({len(success) - n_ok})")
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=2, fontsize=8, frameon=False)
    crop_to(ax_s, sb)
    crop_to(ax_w, wb)
    if title:
        fig.suptitle(title)
    save_figure(fig, path)


def plot_scale_trace(
    path: str | Path, *, t: np.ndarray, estimate: np.ndarray, truth: np.ndarray, title: str = ""
) -> None:
    """Estimated local scales ``(K, 2)`` (a, b) against the true ones ``(K, 2)`` over time ``(K,)`` [s]."""
    fig, axes = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True, layout="constrained")
    for i, (ax, name) in enumerate(zip(axes, ("a", "b"), strict=True)):
        ax.plot(t, truth[:, i], "-", color="black", lw=1.2, label=f"true {name}")
        ax.plot(t, estimate[:, i], "-", color="tab:orange", lw=1.0, label=f"estimated {name}")
        ax.set_ylabel(f"scale {name} [sketch m / m]")
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(True, lw=0.3)
    axes[-1].set_xlabel("time [s] (paths back to back)")
    if title:
        fig.suptitle(title)
    save_figure(fig, path)
