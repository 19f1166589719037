"""Trajectory figures: the true path over the world, the belief over the prior."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from toponav.maps.grid import OccupancyGrid  # noqa: E402
from toponav.viz.maps import crop_to, known_bounds, plot_grid, save_figure  # noqa: E402


def _places(ax, places: dict[str, np.ndarray], goals: Sequence[str]) -> None:
    for name, xy in places.items():
        is_goal = name in goals
        ax.plot(
            xy[0],
            xy[1],
            "*" if is_goal else "o",
            color="tab:red" if is_goal else "tab:blue",
            ms=9 if is_goal else 4,
            zorder=5,
        )
        ax.annotate(name, (xy[0], xy[1]), fontsize=7, xytext=(4, 4), textcoords="offset points", zorder=6)


def plot_trial(
    path: str | Path,
    *,
    world: OccupancyGrid,
    prior: OccupancyGrid | None,
    places_world: dict[str, np.ndarray],
    places_prior: dict[str, np.ndarray],
    goals: Sequence[str],
    truth: np.ndarray,
    estimate: np.ndarray,
    snapshots: Sequence[tuple[float, np.ndarray]] = (),
    collisions: Sequence[tuple[float, float, float]] = (),
    title: str = "",
    same_frame: bool = False,
) -> None:
    """Write a trajectory PNG for one trial.

    Parameters
    ----------
    truth
        ``(K, 3)`` true poses ``T_world_base``.
    estimate
        ``(K, 3)`` believed poses ``T_map_base`` (NaN rows where none).
    snapshots
        ``(t [s], particles (M, 3))`` beliefs at a few instants, in the map frame.
    same_frame
        When the prior is the world map, draw everything on one panel.
    """
    panels = 1 if (same_frame or prior is None) else 2
    wb = known_bounds(world)
    aspect = (wb[3] - wb[2]) / max(wb[1] - wb[0], 1e-9)
    fig, axes = plt.subplots(
        1, panels, figsize=(7 * panels, min(7 * aspect, 14) + 1.0), squeeze=False, layout="constrained"
    )
    ax_w = axes[0, 0]
    plot_grid(ax_w, world)
    ax_w.set_title("world (truth)" if panels == 2 else "world: truth (blue), estimate (orange)")
    _places(ax_w, places_world, goals)
    if len(truth):
        ax_w.plot(truth[:, 0], truth[:, 1], "-", color="tab:blue", lw=1.4, label="true path")
        ax_w.plot(truth[0, 0], truth[0, 1], "s", color="tab:green", ms=7, label="start")
    if collisions:
        c = np.asarray(collisions)
        ax_w.plot(c[:, 1], c[:, 2], "x", color="red", ms=9, mew=2, label="collision")
    ax_b = ax_w if panels == 1 else axes[0, 1]
    if panels == 2:
        plot_grid(ax_b, prior)
        ax_b.set_title("prior map (belief)")
        _places(ax_b, places_prior, goals)
    cmap = plt.get_cmap("viridis")
    for i, (t, parts) in enumerate(snapshots):
        if len(parts):
            ax_b.scatter(
                parts[:, 0],
                parts[:, 1],
                s=2,
                color=cmap(i / max(len(snapshots) - 1, 1)),
                alpha=0.5,
                zorder=3,
                label=f"particles t={t:.0f}s" if i in (0, len(snapshots) - 1) else None,
            )
    ok = np.isfinite(estimate[:, 0]) if len(estimate) else np.zeros(0, bool)
    if ok.any():
        e = np.where(ok[:, None], estimate, np.nan)
        ax_b.plot(e[:, 0], e[:, 1], "-", color="tab:orange", lw=1.0, label="estimate")
    crop_to(ax_w, wb, truth[:, :2] if len(truth) else None)
    if panels == 2:
        crop_to(ax_b, known_bounds(prior), estimate[:, :2] if len(estimate) else None)
    for ax in {id(ax_w): ax_w, id(ax_b): ax_b}.values():
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=3, fontsize=7, frameon=False)
    if title:
        fig.suptitle(title)
    save_figure(fig, path)
