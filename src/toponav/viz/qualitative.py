"""Figures of ``toponav bench qualitative``: the replay of B (with vision, without, ``metric``) and the shortcut
of C, each over the taught path on the floor."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from toponav.io.ros_map import load_ros_map  # noqa: E402
from toponav.viz.teach import _floor, _save  # noqa: E402

_COLOURS = {"qualitative": "tab:purple", "qualitative-vision-off": "tab:blue", "metric": "0.4"}


def plot_qualitative_bench(doc: dict, out: Path) -> list[Path]:
    """Write ``qualitative-replay.png`` and ``qualitative-shortcut.png`` under ``out``; their paths."""
    out = Path(out)
    grid = load_ros_map(out / "world" / "world.yaml")
    trajs = doc.get("trajectories", [])
    taught = {t["sequence"]: np.array(t["xy"]) for t in doc.get("taught", [])}
    paths = []
    for exp, seq, name, title in (
        ("B", "replay", "qualitative-replay.png", "B: replay with odometry noise x4 (seed 0)"),
        ("C", "shortcut", "qualitative-shortcut.png", "C: the shortcut through a loop closure (seed 0)"),
    ):
        fig, ax = plt.subplots(figsize=(10, 5.8))
        _floor(ax, grid)
        if seq in taught and len(taught[seq]):
            ax.plot(*taught[seq].T, color="tab:green", lw=2.5, alpha=0.6, label="taught (true path)")
        for t in trajs:
            if t["experiment"] != exp or t["sequence"] != seq:
                continue
            xy = np.array(t["xy"])
            if len(xy):
                ax.plot(*xy.T, color=_COLOURS.get(t["method"], "k"), lw=1.3, label=f"{t['method']} ({t['condition']})")
                ax.plot(*xy[-1], "x", color=_COLOURS.get(t["method"], "k"))
        ax.set_title(title)
        ax.legend(loc="upper right", fontsize=8)
        paths.append(_save(fig, out / name))
    return paths


__all__ = ["plot_qualitative_bench"]
