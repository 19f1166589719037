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
