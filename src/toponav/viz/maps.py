"""Drawing occupancy grids in their map frame."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from toponav.core.fileio import atomic_path  # noqa: E402
from toponav.maps.grid import OccupancyGrid  # noqa: E402


def grid_image(grid: OccupancyGrid) -> np.ndarray:
    """Grey image ``(rows, cols)`` in [0, 1]: free white, occupied black, unknown grey."""
    img = np.full(grid.shape, 0.78)
    img[grid.free] = 1.0
    img[grid.occupied] = 0.1
    return img


def plot_grid(ax, grid: OccupancyGrid, alpha: float = 1.0) -> None:
    """Draw ``grid`` on ``ax`` in map-frame metres (row 0 at the bottom)."""
    g = grid.geometry
    if g.rotated:
        # Cell centres are drawn as a rotated mesh; rare for real maps, so exactness beats speed.
        rr, cc = np.meshgrid(np.arange(g.rows + 1) - 0.5, np.arange(g.cols + 1) - 0.5, indexing="ij")
        xy = g.cell_to_world(np.stack([rr, cc], axis=-1))
        ax.pcolormesh(
            xy[..., 0], xy[..., 1], grid_image(grid), cmap="gray", vmin=0, vmax=1, alpha=alpha, shading="flat"
        )
    else:
        xmin, xmax, ymin, ymax = g.bounds()
        ax.imshow(
            grid_image(grid),
            cmap="gray",
            vmin=0,
            vmax=1,
            origin="lower",
            extent=(xmin, xmax, ymin, ymax),
            interpolation="nearest",
            alpha=alpha,
        )
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def known_bounds(grid: OccupancyGrid, margin: float = 1.0) -> tuple[float, float, float, float]:
    """``(xmin, xmax, ymin, ymax)`` [m] of the known (free or occupied) cells, plus ``margin``."""
    rc = np.argwhere(~grid.unknown)
    if len(rc) == 0:
        return grid.geometry.bounds()
    lo, hi = rc.min(axis=0), rc.max(axis=0)
    corners = grid.geometry.cell_to_world(np.array([[lo[0], lo[1]], [lo[0], hi[1]], [hi[0], lo[1]], [hi[0], hi[1]]]))
    r = grid.resolution
    return (
        float(corners[:, 0].min() - margin - r),
        float(corners[:, 0].max() + margin + r),
        float(corners[:, 1].min() - margin - r),
        float(corners[:, 1].max() + margin + r),
    )


def crop_to(ax, bounds: tuple[float, float, float, float], points: np.ndarray | None = None) -> None:
    """Limit ``ax`` to ``bounds`` grown to include ``points`` ``(N, 2)``."""
    xmin, xmax, ymin, ymax = bounds
    if points is not None and len(points):
        p = points[np.all(np.isfinite(points), axis=1)]
        if len(p):
            xmin, xmax = min(xmin, p[:, 0].min() - 0.5), max(xmax, p[:, 0].max() + 0.5)
            ymin, ymax = min(ymin, p[:, 1].min() - 0.5), max(ymax, p[:, 1].max() + 0.5)
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)


def save_figure(fig, path: str | Path, dpi: int = 110) -> None:
    """Save a figure as PNG atomically and close it."""
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=dpi, bbox_inches="tight", format="png")
    plt.close(fig)


def render_grid_png(grid: OccupancyGrid, path: str | Path, places: dict | None = None, title: str = "") -> None:
    """A quick picture of a map with its named places."""
    fig, ax = plt.subplots(figsize=(9, 9 * grid.shape[0] / max(grid.shape[1], 1) + 0.5))
    plot_grid(ax, grid)
    for name, xy in (places or {}).items():
        ax.plot(xy[0], xy[1], "o", color="tab:blue", ms=4)
        ax.annotate(name, (xy[0], xy[1]), fontsize=7, xytext=(3, 3), textcoords="offset points")
    if title:
        ax.set_title(title)
    save_figure(fig, path)
