"""Summaries over task records."""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np


def _mean(values: list[float]) -> float | None:
    return float(np.mean(values)) if values else None


def summarize(records: list[dict[str, Any]]) -> dict[str, Any]:
    """Success rate, counts, failures by reason, mean time and path length of successes.

    Means are over successful tasks; ``None`` when there were none.
    """
    n = len(records)
    ok = [r for r in records if r["success"]]
    reasons = Counter(r["reason"] for r in records if not r["success"])
    out: dict[str, Any] = {
        "success_rate": (len(ok) / n) if n else 0.0,
        "tasks": n,
        "succeeded": len(ok),
        "failed": n - len(ok),
        "failures_by_reason": dict(sorted(reasons.items())),
        "mean_time_s": _mean([r["time_s"] for r in ok]),
        "mean_path_length_m": _mean([r["path_length_m"] for r in ok]),
        "collisions": int(sum(r["collisions"] for r in records)),
    }
    errs = [r["localization_error_mean_m"] for r in records if "localization_error_mean_m" in r]
    if errs:
        out["mean_localization_error_m"] = float(np.mean(errs))
    per_goal: dict[str, dict[str, Any]] = {}
    for r in records:
        key = f"{r['from']} -> {r['goal']}"
        g = per_goal.setdefault(key, {"tasks": 0, "succeeded": 0})
        g["tasks"] += 1
        g["succeeded"] += int(r["success"])
    for g in per_goal.values():
        g["success_rate"] = g["succeeded"] / g["tasks"]
    out["per_leg"] = per_goal
    return out


def distances_to_polyline(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """``(K,)`` distance [m] from each of ``points`` ``(K, 2)`` to the polyline ``path`` ``(M, 2)``."""
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    q = np.asarray(path, dtype=np.float64).reshape(-1, 2)
    if len(q) == 1:
        return np.hypot(*(p - q[0]).T)
    a, ab = q[:-1], np.diff(q, axis=0)
    den = np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-12)
    out = np.empty(len(p))
    for s in range(0, len(p), 256):
        blk = p[s : s + 256, None, :] - a[None]
        t = np.clip(np.einsum("kmj,mj->km", blk, ab) / den, 0.0, 1.0)
        d = blk - t[..., None] * ab[None]
        out[s : s + 256] = np.sqrt(np.min(np.einsum("kmj,kmj->km", d, d), axis=1))
    return out


def _dev_stats(d: np.ndarray) -> dict[str, float]:
    return {
        "mean_m": round(float(np.mean(d)), 6),
        "rms_m": round(float(np.sqrt(np.mean(d * d))), 6),
        "max_m": round(float(np.max(d)), 6),
    }


def teach_figures(runs, truth: np.ndarray, traces: dict[str, np.ndarray]) -> dict[str, Any]:
    """Deviation of a task's true path from the taught path, per segment.

    ``truth`` ``(K, 3)`` holds the task's true poses; ``traces`` the
    navigator's per-step scalars over the same steps. When the navigator
    traces which taught edge it follows (``teach_run``, ``edge_first``,
    ``edge_last``, ``leg``: the ``place-graph`` method), each step's deviation
    is its distance to that edge's taught true path and a segment is a leg of
    the route; otherwise it is the distance to the nearest taught path of any
    run and the task is one segment. Runs without true poses give nothing.
    """
    taught = [r.truth[:, :2] for r in runs if r.truth is not None]
    if not taught or len(truth) == 0:
        return {}
    xy = np.asarray(truth, dtype=np.float64)[:, :2]
    keys = ("teach_run", "edge_first", "edge_last", "leg")
    segments: list[dict[str, Any]] = []
    if all(k in traces and len(traces[k]) == len(xy) for k in keys) and np.all(np.isfinite(traces["leg"])):
        leg = traces["leg"].astype(np.int64)
        for li in np.unique(leg):
            m = leg == li
            k0 = int(np.flatnonzero(m)[0])
            run = runs[int(traces["teach_run"][k0])]
            if run.truth is None:
                continue
            lo, hi = int(traces["edge_first"][k0]), int(traces["edge_last"][k0])
            d = distances_to_polyline(xy[m], run.truth[lo : hi + 1, :2])
            segments.append({"leg": int(li), **_dev_stats(d)})
    else:
        d = np.min(np.stack([distances_to_polyline(xy, p) for p in taught]), axis=0)
        segments.append({"leg": 0, **_dev_stats(d)})
    if not segments:
        return {}
    return {
        "segments": segments,
        "max_deviation_m": max(s["max_m"] for s in segments),
    }
