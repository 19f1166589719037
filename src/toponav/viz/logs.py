"""Figures for robot logs: maps built from a log, localization runs over a log."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from toponav.localization.log_localize import LogLocalization  # noqa: E402
from toponav.maps.grid import OccupancyGrid  # noqa: E402
from toponav.viz.maps import plot_grid, save_figure  # noqa: E402


def _crop(ax, grid: OccupancyGrid, xy: np.ndarray, margin: float) -> None:
    xmin, xmax, ymin, ymax = grid.geometry.bounds()
    ok = np.all(np.isfinite(xy), axis=1)
    if not ok.any():
        return
    lo = xy[ok].min(axis=0) - margin
    hi = xy[ok].max(axis=0) + margin
    ax.set_xlim(max(xmin, lo[0]), min(xmax, hi[0]))
    ax.set_ylim(max(ymin, lo[1]), min(ymax, hi[1]))


def _time_axis(t: np.ndarray) -> tuple[np.ndarray, str]:
    """Log time from the first scan when it increases throughout, else the scan index."""
    t = np.asarray(t, dtype=np.float64)
    if t.size > 1 and np.all(np.diff(t) > 0.0):
        return t - t[0], "log time [s]"
    return np.arange(t.size, dtype=np.float64), "scan"


def plot_log_map(
    grid: OccupancyGrid, poses: np.ndarray, path: str | Path, title: str = "", margin: float = 3.0
) -> None:
    """A map built from a log, with the poses ``(S, 3)`` it was built from."""
    P = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
    fig, ax = plt.subplots(figsize=(9, 8))
    plot_grid(ax, grid)
    ax.plot(P[:, 0], P[:, 1], "-", color="tab:blue", lw=0.7, label="poses")
    if P.shape[0]:
        first = np.flatnonzero(np.all(np.isfinite(P), axis=1))
        if first.size:  # a reference that covers only part of the log starts later
            ax.plot(P[first[0], 0], P[first[0], 1], "o", color="tab:green", ms=5, label="start")
    _crop(ax, grid, P[:, :2], margin + 10.0)
    ax.legend(loc="upper right", fontsize=8)
    if title:
        ax.set_title(title)
    save_figure(fig, path)


def plot_localization(
    result: LogLocalization, grid: OccupancyGrid, path: str | Path, title: str = "", margin: float = 3.0
) -> None:
    """Trajectories over the map, and the error (corrected logs) and scan-to-map fit over time.

    Parameters
    ----------
    result
        A :func:`~toponav.localization.log_localize.localize_log` result.
    grid
        The map it ran on.
    path
        PNG to write.
    """
    s = result.summary
    x, xlabel = _time_axis(result.t)
    has_ref = result.reference is not None
    fig = plt.figure(figsize=(15, 6.5))
    gs = fig.add_gridspec(2 if has_ref else 1, 2, width_ratios=(1.1, 1.0))
    ax_map = fig.add_subplot(gs[:, 0])
    plot_grid(ax_map, grid)
    est = result.estimate
    k = s.get("convergence_scan")
    if has_ref:
        ref = result.reference
        ok = np.all(np.isfinite(ref), axis=1)
        ax_map.plot(ref[ok, 0], ref[ok, 1], "-", color="tab:green", lw=1.2, label="reference")
        ax_map.plot(est[:, 0], est[:, 1], "-", color="tab:red", lw=0.7, label="MCL estimate")
        _crop(ax_map, grid, ref[ok, :2], margin)
    else:
        k0 = 0 if k is None else int(k)
        if k0 > 0:
            ax_map.plot(est[: k0 + 1, 0], est[: k0 + 1, 1], ".", color="tab:orange", ms=2,
                        label="estimate before convergence")  # fmt: skip
        ax_map.plot(est[k0:, 0], est[k0:, 1], "-", color="tab:red", lw=0.8,
                    label="estimate" if k is not None else "estimate (not converged)")  # fmt: skip
        _crop(ax_map, grid, est[:, :2], margin + 2.0)
    ax_map.legend(loc="upper right", fontsize=8)

    row = 0
    if has_ref:
        ax_err = fig.add_subplot(gs[0, 1])
        ok = np.isfinite(result.error_m)
        ax_err.plot(x[ok], 100.0 * result.error_m[ok], "-", color="tab:red", lw=0.7, label="position error")
        ax_err.axhline(5.0, color="0.4", ls="--", lw=0.8, label="5 cm")
        ax_err.axhline(15.0, color="0.4", ls=":", lw=0.8, label="15 cm")
        ax_err.set_ylabel("error [cm]")
        # A global start's errors before the filter found the robot would squash the rest off the scale.
        k_err = int(s.get("errors_from_scan", 0)) if s.get("global") else 0
        scale = ok & (np.arange(ok.size) >= k_err)
        if scale.any():
            ax_err.set_ylim(0.0, max(20.0, float(np.percentile(100.0 * result.error_m[scale], 99.5)) * 1.1))
        if s.get("global") and s.get("convergence_time_error_s") is not None:
            ax_err.axvline(x[k_err], color="tab:green", lw=1.0,
                           label=f"found: error <= {s.get('diverge_m', 1.0):g} m from here")  # fmt: skip
        med, p95 = s.get("median_error_m"), s.get("p95_error_m")
        if med is not None:
            ax_err.set_title(f"median {100 * med:.1f} cm, p95 {100 * p95:.1f} cm", fontsize=9)
        ax_err.legend(loc="upper right", fontsize=7)
        row = 1
    ax_fit = fig.add_subplot(gs[row, 1])
    ax_fit.plot(x, result.fit, "-", color="tab:blue", lw=0.7, label="fit at the estimate")
    if result.attainable is not None and np.isfinite(result.attainable).any():
        m = np.isfinite(result.attainable)
        ax_fit.plot(x[m], result.attainable[m], ".", color="tab:purple", ms=2,
                    label="best fit within 0.3 m / 0.06 rad")  # fmt: skip
    if len(result.jumps):
        ax_fit.plot(x[result.jumps + 1], np.full(len(result.jumps), 1.0), "v", color="tab:red", ms=4,
                    label="estimate jumps (not moving with the odometry)")  # fmt: skip
    thr = s.get("fit_threshold", 0.8)
    ax_fit.axhline(thr, color="0.4", ls="--", lw=0.8, label=f"threshold {thr:g}")
    if s.get("global") or not has_ref:
        if k is not None:
            ax_fit.axvline(x[int(k)], color="tab:green", lw=1.0, label="fit converged (strict)")
        ka = s.get("convergence_scan_attainable")
        if ka is not None and ka != k:
            ax_fit.axvline(x[int(ka)], color="tab:olive", lw=1.0, ls="--", label="fit converged (attainable)")
    ax_fit.set_ylim(0.0, 1.02)
    ax_fit.set_xlabel(xlabel)
    ax_fit.set_ylabel("scan-to-map fit")
    ax_fit.legend(loc="lower right", fontsize=7)
    if title:
        fig.suptitle(title)
    save_figure(fig, path)


def plot_relocalize_run(run, path: str | Path, title: str = "", found_m: float = 0.5, wrong_m: float = 1.0) -> None:
    """Error and the filter's state over one lost-and-found run
    (:func:`~toponav.localization.log_relocalize.relocalize_run`), with its re-seeds and the kidnap."""
    from toponav.localization.log_relocalize import STATE_NAMES

    t = np.asarray(run.t, dtype=np.float64)
    fig, (ax_e, ax_s) = plt.subplots(2, 1, figsize=(10, 5.5), sharex=True, gridspec_kw={"height_ratios": (3, 1)})
    ax_e.semilogy(t, np.maximum(run.error_m, 1e-3), ".-", color="tab:blue", lw=0.8, ms=3, label="position error")
    ax_e.axhline(found_m, color="tab:green", lw=0.8, ls="--", label=f"found ({found_m:g} m)")
    ax_e.axhline(wrong_m, color="tab:red", lw=0.8, ls=":", label=f"wrong ({wrong_m:g} m)")
    colors = {
        "kidnap": "black",
        "lost": "tab:red",
        "reseed_local": "tab:orange",
        "reseed_global": "tab:purple",
        "localized": "tab:green",
    }
    seen = set()
    for te, kind in run.events:
        if kind in colors:
            for ax in (ax_e, ax_s):
                ax.axvline(
                    te, color=colors[kind], lw=1.0 if kind == "kidnap" else 0.7, ls="-" if kind == "kidnap" else "--"
                )
            if kind not in seen:
                ax_e.plot([], [], color=colors[kind], lw=1.0, label=kind.replace("_", " "))
                seen.add(kind)
    ax_e.set_ylabel("error [m]")
    ax_e.legend(loc="upper right", fontsize=7, ncol=2)
    ax_e.grid(True, which="both", alpha=0.3)
    state_colors = np.array(["tab:green", "tab:orange", "tab:red"])
    ax_s.scatter(t, run.state, c=state_colors[np.asarray(run.state, dtype=int)], s=8)
    ax_s.set_yticks(range(len(STATE_NAMES)), STATE_NAMES)
    ax_s.set_ylim(2.5, -0.5)
    ax_s.set_xlabel("time from the start [s]")
    ax_s.grid(True, alpha=0.3)
    if title:
        ax_e.set_title(title)
    save_figure(fig, path)
