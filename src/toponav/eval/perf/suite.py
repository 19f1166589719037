"""Running the suite: which benchmarks, the machine description, the JSON document."""

from __future__ import annotations

import datetime as _dt
import os
import platform
import time
from collections.abc import Callable, Iterable
from typing import Any

import numba
import numpy as np

from toponav.eval.perf import demo, field, grid, image_mcl, mcl, qualitative, raycast, route, sim, teach
from toponav.eval.perf._harness import PROFILES, Profile, Result, all_threads, dist_version

BENCHMARKS: dict[str, Callable[..., list[Result]]] = {
    "raycast": raycast.run,
    "mcl": mcl.run,
    "field": field.run,
    "route": route.run,
    "grid": grid.run,
    "sim": sim.run,
    "teach": teach.run,
    "qualitative": qualitative.run,
    "image-mcl": image_mcl.run,
    "demo": demo.run,
}
"""The benchmarks in the order they run: name -> ``run(profile, progress) -> [Result]``."""

PEERS: dict[str, str] = {
    "range_libc": "pyrangelibc-danieldugas",
    "amcl": "amcl",
    "scipy": "scipy",
    "networkx": "networkx",
    "igraph": "igraph",
    "rustworkx": "rustworkx",
    "pyastar2d": "pyastar2d",
    "ir-sim": "ir-sim",
}
"""Peer name -> its PyPI distribution."""


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def machine_info() -> dict[str, Any]:
    """CPU, cores, threads, load and the versions of toponav, its kernels' libraries and the peers."""
    import cv2

    import toponav

    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    try:
        load = [round(v, 2) for v in os.getloadavg()]
    except OSError:
        load = None
    return {
        "cpu": _cpu_model(),
        "machine": platform.machine(),
        "cores": os.cpu_count(),
        "usable_cores": usable,
        "numba_threads": all_threads(),
        "numba_threading_layer": _threading_layer(),
        "load_average": load,
        "os": platform.platform(),
        "python": platform.python_version(),
        "versions": {
            "toponav": toponav.__version__,
            "numpy": np.__version__,
            "numba": numba.__version__,
            "scipy": dist_version("scipy"),
            "opencv": cv2.__version__,
            **{name: dist_version(dist) for name, dist in PEERS.items() if name != "scipy"},
        },
    }


def _threading_layer() -> str | None:
    try:
        return numba.threading_layer()
    except ValueError:  # no parallel kernel has run yet
        return None


def run_suite(
    profile: str | Profile = "full",
    only: Iterable[str] | None = None,
    progress: Callable[[str], None] = lambda s: None,
) -> dict[str, Any]:
    """Run the benchmarks; the JSON-ready document.

    Parameters
    ----------
    profile
        ``"full"``, ``"quick"``, ``"tiny"`` or a :class:`Profile`.
    only
        Names from :data:`BENCHMARKS` to run (default: all).
    progress
        Called with a short line before each measurement.

    Returns
    -------
    dict
        ``{"suite", "profile", "started", "duration_s", "benchmark_durations_s", "machine",
        "results": [row, ...]}``;
        each row has ``benchmark, unit, toponav, peer, peer_value, speedup,
        goal, meets_goal, note`` (see :class:`Result`).
    """
    p = PROFILES[profile] if isinstance(profile, str) else profile
    names = list(BENCHMARKS) if only is None else list(only)
    unknown = [n for n in names if n not in BENCHMARKS]
    if unknown:
        from toponav.core.errors import UnknownName

        raise UnknownName(f"unknown benchmark(s) {unknown}; known: {', '.join(BENCHMARKS)}")
    started = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    load_before = machine_info()["load_average"]
    t0 = time.perf_counter()
    results: list[Result] = []
    durations: dict[str, float] = {}
    for name in names:
        t1 = time.perf_counter()
        results.extend(BENCHMARKS[name](p, progress))
        durations[name] = round(time.perf_counter() - t1, 1)
    machine = machine_info()
    machine["load_average_before"] = load_before
    return {
        "suite": "toponav bench perf",
        "profile": p.name,
        "started": started,
        "duration_s": round(time.perf_counter() - t0, 1),
        "benchmark_durations_s": durations,
        "machine": machine,
        "results": [r.to_dict() for r in results],
    }


def goal_summary(doc: dict[str, Any]) -> tuple[int, int, int]:
    """``(met, missed, undecided)`` over the rows of ``doc`` that carry a goal."""
    rows = [r for r in doc["results"] if r.get("goal")]
    met = sum(1 for r in rows if r["meets_goal"] is True)
    missed = sum(1 for r in rows if r["meets_goal"] is False)
    return met, missed, len(rows) - met - missed


def _md(v: float | None) -> str:
    if v is None:
        return "–"
    a = abs(v)
    if a >= 100:
        return f"{v:,.0f}"
    if a >= 10:
        return f"{v:.1f}"
    if a >= 0.1:
        return f"{v:.2f}"
    return f"{v:.3g}"


def results_markdown(doc: dict[str, Any]) -> str:
    """The rows of a suite document as a Markdown table (the one docs/performance.md shows)."""
    lines = [
        "| benchmark | unit | toponav | peer | peer value | speedup | goal | met | note |",
        "|---|---|--:|---|--:|--:|---|:-:|---|",
    ]
    for r in doc["results"]:
        met = {True: "yes", False: "**no**", None: "–"}[r["meets_goal"]]
        sp = f"{r['speedup']:.2f}x" if r["speedup"] is not None else "–"
        cells = [
            r["benchmark"],
            r["unit"],
            _md(r["toponav"]),
            r["peer"] or "–",
            _md(r["peer_value"]),
            sp,
            r["goal"] or "–",
            met,
            r.get("note", ""),
        ]
        lines.append("| " + " | ".join(str(c).replace("|", "\\|") for c in cells) + " |")
    m = doc["machine"]
    lines.append("")
    lines.append(
        f"Machine: {m['cpu']}, {m['usable_cores']} cores, numba {m['versions']['numba']} "
        f"({m['numba_threads']} threads, {m['numba_threading_layer']}), Python {m['python']}; "
        f"load average {m.get('load_average_before')} before, {m['load_average']} after; "
        f"profile `{doc['profile']}`, {doc['duration_s']} s, started {doc['started']}."
    )
    return "\n".join(lines) + "\n"
