"""Drawing topometric maps over their plan: nodes by kind, edges, guide points, anchors."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402

from toponav.maps.grid import OccupancyGrid  # noqa: E402
from toponav.topology.graph import TopoMap  # noqa: E402
from toponav.viz.maps import crop_to, known_bounds, plot_grid, save_figure  # noqa: E402

# kind -> (marker, face colour, size, label)
NODE_STYLE = {
    "junction": ("o", "tab:red", 7.0, "junction"),
    "end": ("s", "tab:brown", 5.0, "dead end"),
    "room": ("s", "tab:purple", 5.0, "room"),
    "door": ("D", "tab:orange", 4.5, "door"),
    "subnode": ("^", "tab:green", 6.5, "sub-node"),
    "place": ("*", "gold", 12.0, "place"),
    "branch": ("o", "tab:cyan", 4.0, "place branch"),
}
_OTHER = ("o", "tab:gray", 5.0, "other")


def plot_topomap(
    ax,
    topomap: TopoMap,
    grid: OccupancyGrid | None = None,
    *,
    guide_points: bool = True,
    anchors: bool = True,
    regions: bool = False,
    labels: bool = True,
    legend: bool = True,
) -> None:
    """Draw ``topomap`` (and the plan ``grid`` under it) on ``ax`` in map-frame metres.

    Parameters
    ----------
    guide_points
        Mark the edges' direction guide points (attr ``guide_points``).
    anchors
        Draw the nodes' anchor corners (attr ``anchors``) with their headings.
    regions
        Draw each node's region circle (``radius``).
    labels
        Write place names.
    """
    if grid is not None:
        plot_grid(ax, grid)
    for e in topomap.edges:
        p = e.path
        ax.plot(p[:, 0], p[:, 1], "-", color="tab:blue", lw=1.2, alpha=0.8, zorder=2)
        if guide_points and "guide_points" in e.attrs:
            g = np.asarray(e.attrs["guide_points"], dtype=np.float64)
            if len(g) > 2:
                ax.plot(g[1:-1, 0], g[1:-1, 1], ".", color="tab:green", ms=2.5, zorder=3)
    if anchors:
        a = [an["pose"] for n in topomap.nodes for an in n.attrs.get("anchors", [])]
        if a:
            a = np.unique(np.asarray(a, dtype=np.float64), axis=0)
            ax.plot(a[:, 0], a[:, 1], "x", color="tab:blue", ms=3.5, mew=0.8, zorder=4)
            L = 0.6
            ax.quiver(
                a[:, 0], a[:, 1], L * np.cos(a[:, 2]), L * np.sin(a[:, 2]), angles="xy", scale_units="xy",
                scale=1.0, width=0.0012, color="tab:blue", alpha=0.7, zorder=4,
            )  # fmt: skip
    kinds_seen = []
    for kind in [*NODE_STYLE, *sorted({n.kind for n in topomap.nodes} - set(NODE_STYLE))]:
        nodes = [n for n in topomap.nodes if n.kind == kind]
        if not nodes:
            continue
        marker, colour, size, _label = NODE_STYLE.get(kind, _OTHER)
        xy = np.array([n.xy for n in nodes])
        ax.plot(xy[:, 0], xy[:, 1], marker, ms=size, mfc=colour, mec="black", mew=0.6, ls="none", zorder=5)
        kinds_seen.append(kind)
        if regions:
            for n in nodes:
                ax.add_patch(plt.Circle(n.xy, n.radius, fill=False, lw=0.5, ec=colour, alpha=0.5, zorder=1))
    if labels:
        for n in topomap.nodes:
            if n.name:
                ax.annotate(n.name, n.xy, fontsize=7, xytext=(4, 4), textcoords="offset points", zorder=6)
    if legend:
        handles = []
        for kind in kinds_seen:
            marker, colour, size, label = NODE_STYLE.get(kind, _OTHER)
            handles.append(Line2D([], [], marker=marker, ls="none", mfc=colour, mec="black", ms=size, label=label))
        handles.append(Line2D([], [], color="tab:blue", lw=1.2, label="edge (nominal path)"))
        if guide_points:
            handles.append(Line2D([], [], marker=".", ls="none", color="tab:green", label="guide points"))
        if anchors:
            handles.append(Line2D([], [], marker="x", ls="none", color="tab:blue", label="anchors"))
        ax.legend(handles=handles, loc="upper right", fontsize=7, framealpha=0.85)
    ax.set_aspect("equal")


def render_topomap_png(
    topomap: TopoMap,
    grid: OccupancyGrid | None,
    path: str | Path,
    *,
    title: str = "",
    width_in: float = 16.0,
    dpi: int = 150,
    bounds: tuple[float, float, float, float] | None = None,
    **kwargs,
) -> None:
    """Save a picture of ``topomap`` over ``grid`` as PNG.

    ``bounds`` ``(xmin, xmax, ymin, ymax)`` [m] crops the view; by default it
    shows the known part of the grid (the building), or the nodes.
    """
    if bounds is not None:
        xmin, xmax, ymin, ymax = bounds
    elif grid is not None:
        xmin, xmax, ymin, ymax = known_bounds(grid)
    else:
        xy = topomap.positions()
        xmin, xmax = float(xy[:, 0].min()) - 2, float(xy[:, 0].max()) + 2
        ymin, ymax = float(xy[:, 1].min()) - 2, float(xy[:, 1].max()) + 2
    aspect = (ymax - ymin) / max(xmax - xmin, 1e-9)
    fig, ax = plt.subplots(figsize=(width_in, max(3.0, width_in * aspect + 0.8)))
    plot_topomap(ax, topomap, grid, **kwargs)
    crop_to(ax, (xmin, xmax, ymin, ymax))
    if title:
        ax.set_title(title)
    save_figure(fig, path, dpi=dpi)
