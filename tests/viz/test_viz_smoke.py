"""Smoke tests of the figures: each writes a PNG, which opens as an image of a sensible size with
more than one colour in it (a blank or truncated file fails)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from toponav.maps.grid import OccupancyGrid
from toponav.topology import TopoMap
from toponav.viz.logs import plot_log_map
from toponav.viz.maps import grid_image, render_grid_png
from toponav.viz.sketch import plot_scale_trace, plot_sketch_runs
from toponav.viz.topomap import render_topomap_png
from toponav.viz.trajectory import plot_trial


def _room(origin=(0.0, 0.0, 0.0)) -> OccupancyGrid:
    occ = np.zeros((60, 80), dtype=bool)
    occ[[0, -1], :] = True
    occ[:, [0, -1]] = True
    occ[20:30, 40:45] = True
    unknown = np.zeros_like(occ)
    unknown[50:59, 60:79] = True
    return OccupancyGrid.from_masks(occ, 0.05, origin, unknown=unknown)


def _drive(n=40) -> np.ndarray:
    t = np.linspace(0.0, 1.0, n)
    return np.column_stack([0.5 + 2.5 * t, 0.5 + 1.5 * t, np.full(n, 0.5)])


def _check_png(path: Path, min_px: int = 100) -> np.ndarray:
    assert path.is_file() and path.stat().st_size > 1000
    with Image.open(path) as im:
        assert im.format == "PNG"
        im.load()
        arr = np.asarray(im.convert("RGB"))
    assert min(arr.shape[:2]) >= min_px
    assert len(np.unique(arr.reshape(-1, 3), axis=0)) > 3  # something was drawn
    # No stray temporary file beside it (written atomically).
    assert [p.name for p in path.parent.iterdir() if p.name.startswith(".") or p.suffix == ".tmp"] == []
    return arr


def test_grid_image_shades_free_occupied_unknown():
    img = grid_image(_room())
    assert img[5, 5] == 1.0 and img[0, 0] < 0.2 and 0.2 < img[55, 70] < 1.0


@pytest.mark.parametrize("origin", [(0.0, 0.0, 0.0), (1.0, -2.0, 0.4)])
def test_render_grid_png(tmp_path, origin):
    out = tmp_path / "map.png"
    render_grid_png(_room(origin), out, places={"desk": np.array([2.0, 1.0])}, title="room")
    _check_png(out)


def test_plot_log_map(tmp_path):
    out = tmp_path / "log.png"
    plot_log_map(_room(), _drive(), out, title="log")
    _check_png(out)


def test_plot_trial_two_panels_and_one(tmp_path):
    room = _room()
    truth = _drive()
    est = truth + 0.05
    est[:3] = np.nan
    snaps = [(1.0, truth[5] + np.random.default_rng(0).normal(0, 0.1, (50, 3)))]
    for same, name in ((False, "two.png"), (True, "one.png")):
        out = tmp_path / name
        plot_trial(out, world=room, prior=room, places_world={"a": truth[0, :2]}, places_prior={"a": truth[0, :2]},
                   goals=["a"], truth=truth, estimate=est, snapshots=snaps, collisions=[(2.0, 1.0, 1.0)],
                   title="trial", same_frame=same)  # fmt: skip
        _check_png(out)


def test_plot_sketch_runs_and_scale_trace(tmp_path):
    room = _room()
    truth = _drive()
    out = tmp_path / "runs.png"
    plot_sketch_runs(out, world=room, sketch=room, places_world={"a": truth[0, :2]}, places_sketch={"a": truth[0, :2]},
                     truths=[truth, truth[:10]], estimates=[truth * 1.01, np.zeros((0, 3))], success=[True, False],
                     title="sketch")  # fmt: skip
    _check_png(out)
    out = tmp_path / "scales.png"
    t = np.linspace(0.0, 10.0, 40)
    plot_scale_trace(out, t=t, estimate=np.column_stack([1.0 + 0.01 * t, np.ones(40)]), truth=np.ones((40, 2)),
                     title="scales")  # fmt: skip
    _check_png(out)


def test_render_topomap_png(tmp_path):
    m = TopoMap()
    m.add_node("n0", (0.5, 0.5, 0.0), name="door")
    m.add_node("n1", (3.0, 0.5, 0.0), kind="junction")
    m.add_node("n2", (3.0, 2.5, 1.5))
    m.add_edge("n0", "n1")
    m.add_edge("n1", "n2")
    out = tmp_path / "topo.png"
    render_topomap_png(m, _room(), out, title="topomap", width_in=6.0, dpi=80)
    _check_png(out)
