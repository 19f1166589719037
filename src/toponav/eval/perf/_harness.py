"""Shared pieces of the performance suite: result rows, size profiles, timing, threads, peers."""

from __future__ import annotations

import contextlib
import importlib
import importlib.metadata
import math
import time
from collections.abc import Callable, Iterator
from dataclasses import asdict, dataclass, field
from typing import Any

import numba
import numpy as np

PEER_MISSING = "peer not installed"


@dataclass
class Result:
    """One row of the suite: a toponav figure, optionally beside a peer's, and its goal.

    Parameters
    ----------
    benchmark
        What was measured, with its size.
    unit
        Unit of ``toponav`` and ``peer_value`` (``ms``, ``Mrays/s``, ...).
    toponav
        toponav's figure (None when it could not be measured).
    peer
        Name of the peer, or None for an absolute goal.
    peer_value
        The peer's figure in ``unit`` (None when the peer is missing or failed).
    speedup
        How many times faster toponav is than the peer (> 1: toponav leads).
    goal
        The goal, in words (``">= 2x"``, ``"<= 1 ms"``), or None.
    meets_goal
        Whether the goal is met; None when it could not be decided.
    note
        Anything a reader needs to judge the figure (agreement, peer method, why missing).
    """

    benchmark: str
    unit: str
    toponav: float | None
    peer: str | None = None
    peer_value: float | None = None
    speedup: float | None = None
    goal: str | None = None
    meets_goal: bool | None = None
    note: str = ""
    extra: dict[str, Any] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
        for k in ("toponav", "peer_value", "speedup"):
            v = d[k]
            if v is not None and not math.isfinite(v):
                d[k] = None
        if not d["extra"]:
            del d["extra"]
        return d


def compare(
    benchmark: str,
    unit: str,
    ours: float | None,
    peer: str,
    theirs: float | None,
    *,
    higher_is_better: bool,
    min_speedup: float | None = None,
    goal: str | None = None,
    note: str = "",
    also: bool = True,
) -> Result:
    """A row of toponav against one peer; ``theirs=None`` means the peer is missing (see ``note``).

    ``min_speedup`` sets the goal ``speedup >= min_speedup`` (its words default
    to ``">= {min_speedup}x"``); ``also`` is ANDed into ``meets_goal`` (an
    extra condition such as equal results).
    """
    if goal is None and min_speedup is not None:
        goal = f">= {min_speedup:g}x {peer}"
    speedup = None
    if ours is not None and theirs is not None and ours > 0 and theirs > 0:
        speedup = ours / theirs if higher_is_better else theirs / ours
    meets = None
    if min_speedup is not None and speedup is not None:
        meets = bool(speedup >= min_speedup and also)
    if theirs is None and not note:
        note = PEER_MISSING
    return Result(benchmark, unit, ours, peer, theirs, speedup, goal, meets, note)


def absolute(benchmark: str, unit: str, ours: float | None, goal: str, ok: bool | None, note: str = "") -> Result:
    """A row with a goal on toponav's own figure (no peer)."""
    return Result(benchmark, unit, ours, None, None, None, goal, ok if ours is not None else None, note)


@dataclass(frozen=True)
class Profile:
    """Input sizes and repeat counts of one run of the suite.

    ``full`` is what the goals are stated for; ``quick`` keeps the big maps
    but fewer rays, pairs and repeats (a look in a minute or two); ``tiny``
    only checks that every benchmark runs (the CI smoke test).
    """

    name: str
    rays: int
    office_size: int
    corridor_size: int
    max_range_cells: int
    mcl_sizes: tuple[tuple[int, int], ...]
    mcl_repeats: int
    amcl_max_particles: int
    field_size: int
    route_sizes: tuple[int, ...]
    route_pairs: int
    networkx_max_pairs_large: int
    grid_size: int
    sim_map_size: int
    sim_steps: int
    fleet: int
    fleet_steps: int
    irsim_steps: int
    irsim_robots: int
    irsim_map_size: int
    demo: bool
    repeats: int


PROFILES: dict[str, Profile] = {
    "full": Profile(
        name="full",
        rays=1_000_000,
        office_size=2000,
        corridor_size=1200,
        max_range_cells=400,
        mcl_sizes=((2000, 60), (100_000, 100)),
        mcl_repeats=200,
        amcl_max_particles=100_000,
        field_size=2000,
        route_sizes=(10_000, 100_000, 1_000_000),
        route_pairs=100,
        networkx_max_pairs_large=10,
        grid_size=1000,
        sim_map_size=2000,
        sim_steps=3000,
        fleet=100,
        fleet_steps=30,
        irsim_steps=100,
        irsim_robots=2,
        irsim_map_size=400,
        demo=True,
        repeats=5,
    ),
    "quick": Profile(
        name="quick",
        rays=100_000,
        office_size=2000,
        corridor_size=1200,
        max_range_cells=400,
        mcl_sizes=((2000, 60),),
        mcl_repeats=50,
        amcl_max_particles=2000,
        field_size=2000,
        route_sizes=(10_000, 100_000),
        route_pairs=20,
        networkx_max_pairs_large=5,
        grid_size=1000,
        sim_map_size=2000,
        sim_steps=500,
        fleet=20,
        fleet_steps=5,
        irsim_steps=10,
        irsim_robots=1,
        irsim_map_size=400,
        demo=False,
        repeats=3,
    ),
    "tiny": Profile(
        name="tiny",
        rays=5000,
        office_size=240,
        corridor_size=200,
        max_range_cells=100,
        mcl_sizes=((200, 20),),
        mcl_repeats=3,
        amcl_max_particles=200,
        field_size=200,
        route_sizes=(400,),
        route_pairs=3,
        networkx_max_pairs_large=3,
        grid_size=60,
        sim_map_size=200,
        sim_steps=10,
        fleet=2,
        fleet_steps=2,
        irsim_steps=1,
        irsim_robots=1,
        irsim_map_size=200,
        demo=False,
        repeats=1,
    ),
}


def median_time(fn: Callable[[], object], repeats: int, warmup: int = 1) -> float:
    """Median wall time [s] of ``fn()`` over ``repeats`` calls after ``warmup`` calls."""
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times))


def all_threads() -> int:
    """Threads numba may use in this process (its configured maximum)."""
    return int(numba.config.NUMBA_NUM_THREADS)


@contextlib.contextmanager
def threads(n: int) -> Iterator[None]:
    """Run the block with ``n`` numba threads (and ``n`` OpenCV threads)."""
    import cv2

    old = numba.get_num_threads()
    old_cv = cv2.getNumThreads()
    numba.set_num_threads(max(1, min(int(n), all_threads())))
    cv2.setNumThreads(max(1, int(n)))
    try:
        yield
    finally:
        numba.set_num_threads(old)
        cv2.setNumThreads(old_cv)


def optional_import(module: str) -> Any | None:
    """The peer module, or None when it is not installed (or fails to import)."""
    try:
        return importlib.import_module(module)
    except Exception:  # a broken peer install counts as missing, never as a crash
        return None


def dist_version(name: str) -> str | None:
    """Installed version of distribution ``name``, or None."""
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


def peer_failed(exc: BaseException) -> str:
    """The note of a row whose peer raised."""
    msg = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
    return f"peer failed: {type(exc).__name__}{': ' + msg[:120] if msg else ''}"
