"""Figures of the image-MCL method: a visual map over the true path, and ``toponav bench image-mcl``'s results."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from toponav.core.fileio import atomic_path  # noqa: E402


def _floor(ax, grid) -> None:
    g = grid.geometry
    ox, oy = g.origin[0], g.origin[1]
    ext = [ox, ox + grid.shape[1] * g.resolution, oy, oy + grid.shape[0] * g.resolution]
    ax.imshow(np.where(grid.free, 1.0, 0.25), origin="lower", extent=ext, cmap="gray", vmin=0, vmax=1)


def _save(fig, path: Path) -> Path:
    with atomic_path(Path(path)) as tmp:
        fig.savefig(tmp, dpi=110, bbox_inches="tight", format="png")
    plt.close(fig)
    return Path(path)


def plot_visual_map(vmap, run, path: str | Path, *, grid=None, title: str | None = None) -> Path:
    """Draw ``vmap``'s nodes and edges over ``run``'s path and write a PNG.

    With true poses (a simulated run) the nodes sit where the robot truly was
    when they were made, over the true path (and ``grid``, the world, when
    given); otherwise over the odometry. Merged-away nodes' images join their
    node's colour.
    """
    truth = run.truth is not None
    xy = run.truth[:, :2] if truth else run.odom[:, :2]
    fig, ax = plt.subplots(figsize=(9, 6))
    if grid is not None:
        _floor(ax, grid)
    ax.plot(xy[:, 0], xy[:, 1], "-", color="tab:blue", lw=1.2, alpha=0.7, label="true path" if truth else "odometry")
    tm = vmap.topomap
    ids = tm.node_ids
    frame = {n: int(tm.node(n).attrs["frame"]) for n in ids}
    pos = {n: xy[frame[n]] for n in ids}
    for e in tm.edges:
        a, b = pos[e.source], pos[e.target]
        ax.plot([a[0], b[0]], [a[1], b[1]], "-", color="tab:red", lw=0.8, alpha=0.6)
    img_xy = vmap.truth[:, :2] if (truth and vmap.truth is not None) else vmap.poses[:, :2]
    cmap = plt.get_cmap("tab20")
    ax.scatter(img_xy[:, 0], img_xy[:, 1], s=6, c=[cmap(int(k) % 20) for k in vmap.node_index], zorder=3,
               label="images (colour: node)")  # fmt: skip
    p = np.array([pos[n] for n in ids])
    ax.scatter(p[:, 0], p[:, 1], s=40, facecolors="none", edgecolors="tab:red", lw=1.4, zorder=4, label="nodes")
    for n in ids:
        name = tm.node(n).name
        if name:
            ax.annotate(name, pos[n], fontsize=7, xytext=(3, 3), textcoords="offset points")
    before = tm.attrs.get("nodes_before_merge")
    ax.set_title(title or f"visual map: {len(ids)} nodes ({before} before merging), {len(vmap.poses)} images")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.legend(loc="best", fontsize=7)
    return _save(fig, Path(path))


def plot_bench(doc: dict, out: Path) -> list[Path]:
    """Write ``image-mcl-A.png`` (retrieval), ``image-mcl-B.png`` (error vs distance) and
    ``image-mcl-C.png`` (navigation paths) under ``out`` for the experiments ``doc`` holds."""
    out = Path(out)
    paths: list[Path] = []
    res = doc.get("results", [])
    a = [r for r in res if r["experiment"] == "A"]
    if a:
        worlds = sorted({r["world"] for r in a})
        conds = list(dict.fromkeys(r["condition"] for r in a))
        descs = list(dict.fromkeys(r["descriptor"] for r in a))
        fig, axes = plt.subplots(1, len(worlds), figsize=(5 * len(worlds), 3.6), squeeze=False)
        for ax, w in zip(axes[0], worlds):
            width = 0.8 / len(descs)
            for k, d in enumerate(descs):
                vals = [next((100 * r["top1_accuracy"] for r in a if r["world"] == w and r["condition"] == c
                              and r["descriptor"] == d), np.nan) for c in conds]  # fmt: skip
                ax.bar(np.arange(len(conds)) + (k - (len(descs) - 1) / 2) * width, vals, width, label=d)
            ax.set_xticks(np.arange(len(conds)), conds)
            ax.set_ylim(0, 105)
            ax.set_ylabel("top-1 within 1 m [%]")
            ax.set_title(f"A · {w} · front camera")
            ax.axhline(85.7, color="k", lw=0.8, ls="--")
        axes[0][0].legend(fontsize=7, loc="lower left")
        paths.append(_save(fig, out / "image-mcl-A.png"))
    b = [r for r in res if r["experiment"] == "B"]
    if b:
        fig, axes = plt.subplots(1, len(b), figsize=(5 * len(b), 3.6), squeeze=False)
        for ax, r in zip(axes[0], b):
            traces = r.get("traces", [])
            for tr in traces:
                ax.plot(tr["distance"], tr["error"], lw=0.6, alpha=0.45)
            if traces:
                top = max(max(tr["distance"]) for tr in traces)
                bins = np.linspace(0.0, top, 26)
                d = np.concatenate([tr["distance"] for tr in traces])
                e = np.concatenate([tr["error"] for tr in traces])
                k = np.digitize(d, bins)
                med = [np.median(e[k == i]) if np.any(k == i) else np.nan for i in range(1, len(bins))]
                ax.plot(0.5 * (bins[1:] + bins[:-1]), med, "k-", lw=2.0, label="median over the starts")
                ax.legend(fontsize=7, loc="upper right")
            ax.set_ylim(0.01, None)
            ax.axhline(0.5, color="k", lw=0.8, ls="--")
            ax.axvline(10.0, color="k", lw=0.8, ls=":")
            ax.set_yscale("log")
            ax.set_xlabel("distance travelled [m]")
            ax.set_ylabel("position error [m]")
            ax.set_title(f"B · {r['world']} · {r['trials']} global starts")
        paths.append(_save(fig, out / "image-mcl-B.png"))
    c = [r for r in res if r["experiment"] == "C" and r.get("paths")]
    if c:
        fig, axes = plt.subplots(len(c), 1, figsize=(10, 2.8 * len(c)), squeeze=False)
        for ax, r in zip(axes[:, 0], c):
            if r.get("taught"):
                t = np.asarray(r["taught"])
                ax.plot(t[:, 0], t[:, 1], "-", color="0.3", lw=3.0, alpha=0.35, label="taught path")
            for k, pth in enumerate(r["paths"]):
                p = np.asarray(pth)
                ax.plot(p[:, 0], p[:, 1], lw=0.8, alpha=0.7, label="runs (true paths)" if k == 0 else None)
            ax.set_aspect("equal", adjustable="datalim")
            ax.set_title(
                f"C · {r['world']} · {r['method']} · success {100 * r['success_rate']:.0f} % of {r['tasks']}"
                f" tasks · largest deviation at turns {r['deviation_at_turns_m_max']:.2f} m",
                fontsize=9,
            )
            ax.set_xlabel("x [m]")
            ax.set_ylabel("y [m]")
            ax.legend(fontsize=7, loc="best")
        fig.tight_layout()
        paths.append(_save(fig, out / "image-mcl-C.png"))
    return paths


__all__ = ["plot_bench", "plot_visual_map"]
