"""Figures of ``toponav bench teach``: the place graph on the floor, the missions, success and deviation."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from toponav.core.fileio import atomic_path  # noqa: E402
from toponav.io.ros_map import load_ros_map  # noqa: E402
from toponav.io.teach_run import load_teach_run  # noqa: E402

_COND_COLOURS = {"same-light": "tab:red", "daylight": "tab:orange", "offset-start": "tab:purple", "people": "tab:green"}


def _floor(ax, grid) -> None:
    g = grid.geometry
    ox, oy = g.origin[0], g.origin[1]
    ext = [ox, ox + grid.shape[1] * g.resolution, oy, oy + grid.shape[0] * g.resolution]
    ax.imshow(np.where(grid.free, 1.0, 0.25), origin="lower", extent=ext, cmap="gray", vmin=0, vmax=1)
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")


def _save(fig, path: Path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, bbox_inches="tight", format="png")
    plt.close(fig)
    return path


def plot_teach_bench(doc: dict, out: Path) -> list[Path]:
    """Write ``teach-graph.png``, ``teach-missions.png`` and ``teach-results.png`` under ``out``; their paths."""
    out = Path(out)
    grid = load_ros_map(out / "world" / "world.yaml")
    run = load_teach_run(out / "teach-run", images=False)
    paths = []

    # The place graph on the floor (the paper's Fig. 5): nodes at the named places, edges as taught.
    fig, ax = plt.subplots(figsize=(10, 6))
    _floor(ax, grid)
    ax.plot(run.truth[:, 0], run.truth[:, 1], "-", color="tab:blue", lw=1.0, label="teach tour (night)")
    seen = set()
    for e in run.places():
        if e.value in seen:
            continue
        seen.add(e.value)
        x, y = run.truth[e.frame, :2]
        ax.plot(x, y, "o", color="black", ms=5)
        ax.annotate(e.value, (x, y), xytext=(3, 3), textcoords="offset points", fontsize=7)
    n_edges = len({frozenset((s.source, s.target)) for s in run.segments()})
    ax.set_title(f"place graph: {len(seen)} named places, {n_edges} edges, {len(run)} taught frames")
    ax.legend(loc="upper right", fontsize=8)
    paths.append(_save(fig, out / "teach-graph.png"))

    # The paper's missions (its Fig. 6), seed 0 of each condition.
    trajs = [t for t in doc.get("trajectories", []) if t["method"] == "place-graph"]
    missions = list(dict.fromkeys(t["mission"] for t in trajs))
    if missions:
        fig, axes = plt.subplots(len(missions), 1, figsize=(10, 4.2 * len(missions)), squeeze=False)
        for ax, m in zip(axes[:, 0], missions):
            _floor(ax, grid)
            ax.plot(run.truth[:, 0], run.truth[:, 1], "-", color="tab:blue", lw=0.8, alpha=0.6, label="taught")
            rec = {
                (r["condition"], r["mission"], r["seed"]): r
                for r in doc["records"]
                if r["method_name"] == "place-graph"
            }
            for t in trajs:
                if t["mission"] != m:
                    continue
                xy = np.asarray(t["xy"])
                r = rec.get((t["condition"], t["mission"], t["seed"]), {})
                ok = "ok" if r.get("success") else (r.get("reason") or "failed")
                ax.plot(
                    xy[:, 0],
                    xy[:, 1],
                    "-",
                    color=_COND_COLOURS.get(t["condition"], "k"),
                    lw=1.2,
                    label=f"{t['condition']} ({ok})",
                )
            ax.set_title(f"place-graph: {m}")
            ax.legend(loc="upper right", fontsize=7)
        paths.append(_save(fig, out / "teach-missions.png"))

    # Success and deviation per condition and method.
    rows = doc["results"]
    conds = list(dict.fromkeys(r["condition"] for r in rows))
    methods = list(dict.fromkeys(r["method"] for r in rows))
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(11, 4))
    width = 0.8 / max(len(methods), 1)
    for i, m in enumerate(methods):
        xs = np.arange(len(conds)) + i * width
        sr = [next((r["success_rate"] for r in rows if r["method"] == m and r["condition"] == c), 0) for c in conds]
        dv = [
            next((r["max_deviation_m_p90"] or 0 for r in rows if r["method"] == m and r["condition"] == c), 0)
            for c in conds
        ]
        a1.bar(xs, 100 * np.asarray(sr), width, label=m)
        a2.bar(xs, dv, width, label=m)
    for a in (a1, a2):
        a.set_xticks(np.arange(len(conds)) + width * (len(methods) - 1) / 2, conds, fontsize=8)
        a.legend(fontsize=8)
    a1.set_ylabel("missions reaching the goal [%]")
    a1.axhline(95, color="k", lw=0.6, ls=":")
    a2.set_ylabel("max deviation per segment, 90th percentile [m]")
    a2.axhline(0.25, color="k", lw=0.6, ls=":")
    fig.suptitle(f"bench teach: {doc['trials']} trials x {len(doc['missions'])} missions per condition")
    paths.append(_save(fig, out / "teach-results.png"))
    return paths


__all__ = ["plot_teach_bench"]
