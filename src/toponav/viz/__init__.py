"""Figures (matplotlib, Agg backend). Only the edges (eval, cli) import this package."""

from toponav.viz.maps import plot_grid, render_grid_png
from toponav.viz.trajectory import plot_trial

__all__ = ["plot_grid", "plot_trial", "render_grid_png"]
