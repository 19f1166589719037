"""Observations from separate message streams, in message time; counters of bad input; latency.

A robot's drivers publish odometry, scans and images on separate topics at
their own rates. :class:`ObservationAssembler` turns them into the one
:class:`~toponav.core.types.Observation` type the navigators step on, using
the messages' stamps only (never the wall clock), so that the same messages
give the same observations in any order of arrival within a topic's stream:

- a scan at time ``t`` becomes an observation once odometry covers ``t``
  (the odometry is interpolated at ``t``: linear in position, along the
  shorter arc in heading), and, when images are required, once an image
  stamped ``t`` or later has arrived (the latest image stamped at or before
  ``t`` is attached);
- a scan still waiting when the next scan arrives is released with what is
  there (the latest odometry pose; counted as ``odom_late``), so a slow or
  stalled odometry never stops the robot's control loop for long;
- a stamp at or before the last one on its stream is dropped and counted.

This module has no ROS dependency: the node converts the messages and calls
it. :class:`InputCounters` counts what was dropped and why;
:class:`LatencyStats` keeps the time from a scan's arrival to the command.
"""

from __future__ import annotations

import math
from collections import Counter, deque
from dataclasses import dataclass, field

import numpy as np

from toponav.core.types import LaserScan, NavState, Observation
from toponav.io.rosbag import interpolate_poses

#: Odometry samples kept for interpolation.
ODOM_BUFFER = 400


#: Status states (``idle``: no goal has been given yet).
STATES = ("idle", "tracking", "lost", "driving", "reached", "failed")


def status_state(started: bool, goal_active: bool, nav_state: NavState | None, localizer: str | None) -> str:
    """The status topic's ``state`` from where the navigator stands."""
    if not started:
        return "idle"
    if nav_state is NavState.LOST:
        return "lost"
    if nav_state is NavState.SUCCEEDED:
        return "reached"
    if nav_state is NavState.FAILED:
        return "failed"
    if goal_active:
        return "driving"
    return "lost" if localizer == "lost" else "tracking"


class InputCounters:
    """Messages dropped per topic and reason (``{topic: {reason: count}}``), for the status topic."""

    def __init__(self) -> None:
        self._counts: dict[str, Counter] = {}
        self.last: str = ""

    def add(self, topic: str, reason: str) -> None:
        self._counts.setdefault(topic, Counter())[reason] += 1
        self.last = f"{topic}: {reason}"

    def total(self, topic: str | None = None) -> int:
        if topic is not None:
            return int(sum(self._counts.get(topic, Counter()).values()))
        return int(sum(sum(c.values()) for c in self._counts.values()))

    def as_dict(self) -> dict[str, dict[str, int]]:
        return {t: dict(sorted(c.items())) for t, c in sorted(self._counts.items())}


@dataclass
class LatencyStats:
    """Durations [s] from a scan's arrival to its command's publication; percentiles in ms."""

    samples: list[float] = field(default_factory=list)

    def add(self, seconds: float) -> None:
        self.samples.append(float(seconds))

    def summary(self) -> dict[str, float | int | None]:
        n = len(self.samples)
        if n == 0:
            return {"n": 0, "median_ms": None, "p99_ms": None, "max_ms": None}
        a = 1e3 * np.asarray(self.samples)
        return {
            "n": n,
            "median_ms": round(float(np.median(a)), 3),
            "p99_ms": round(float(np.percentile(a, 99)), 3),
            "max_ms": round(float(a.max()), 3),
        }


class ObservationAssembler:
    """Pairs scans with odometry (and images) by stamp; see the module docstring.

    Parameters
    ----------
    counters
        Where dropped messages are counted.
    require_image
        Hold each scan until an image stamped at or after it has arrived.
    max_image_age
        An image older than this [s] before the scan is not attached.
    """

    def __init__(self, counters: InputCounters, *, require_image: bool = False, max_image_age: float = 1.0) -> None:
        self.counters = counters
        self.require_image = bool(require_image)
        self.max_image_age = float(max_image_age)
        self._odom_t: deque[float] = deque(maxlen=ODOM_BUFFER)
        self._odom_p: deque[np.ndarray] = deque(maxlen=ODOM_BUFFER)
        self._images: deque[tuple[float, np.ndarray]] = deque(maxlen=8)
        self._pending: tuple[float, LaserScan] | None = None
        self._last_scan_t = -math.inf

    @property
    def latest_odom(self) -> tuple[float, np.ndarray] | None:
        """``(t, T_odom_base)`` of the newest odometry sample, or None."""
        if not self._odom_t:
            return None
        return self._odom_t[-1], self._odom_p[-1].copy()

    @property
    def pending(self) -> bool:
        return self._pending is not None

    def on_odom(self, t: float, pose: np.ndarray) -> list[Observation]:
        """Add an odometry sample ``T_odom_base`` ``(3,)`` at ``t`` [s]; returns the observations it completes."""
        if self._odom_t and t <= self._odom_t[-1]:
            self.counters.add("odom", "stamp not after the previous one")
            return []
        self._odom_t.append(float(t))
        self._odom_p.append(np.asarray(pose, dtype=np.float64).copy())
        return self._release(final=False)

    def on_image(self, t: float, image: np.ndarray) -> list[Observation]:
        """Add a camera frame ``(H, W, 3)`` uint8 at ``t`` [s]; returns the observations it completes."""
        if self._images and t <= self._images[-1][0]:
            self.counters.add("image", "stamp not after the previous one")
            return []
        self._images.append((float(t), image))
        return self._release(final=False)

    def on_scan(self, t: float, scan: LaserScan) -> list[Observation]:
        """Add a scan at ``t`` [s]; returns the observations ready now (the previous scan's, forced out, first)."""
        if t <= self._last_scan_t:
            self.counters.add("scan", "stamp not after the previous scan")
            return []
        self._last_scan_t = float(t)
        out: list[Observation] = []
        if self._pending is not None:
            out += self._release(final=True)
        self._pending = (float(t), scan)
        out += self._release(final=False)
        return out

    def _odom_at(self, t: float) -> np.ndarray | None:
        if not self._odom_t:
            return None
        if self._odom_t[-1] < t:
            return None
        if self._odom_t[0] > t:
            return self._odom_p[0].copy()
        ts = np.fromiter(self._odom_t, dtype=np.float64)
        k = int(np.searchsorted(ts, t))
        if ts[k] == t:  # exact stamps: the sample itself, bit for bit
            return self._odom_p[k].copy()
        P = np.stack(list(self._odom_p))
        return interpolate_poses(np.array([t]), ts, P, max_gap=math.inf)[0]

    def _image_at(self, t: float) -> tuple[np.ndarray | None, bool]:
        """The newest image stamped at or before ``t`` (within ``max_image_age``), and whether one at or
        after ``t`` has arrived."""
        img = None
        for ti, im in self._images:
            if ti <= t and t - ti <= self.max_image_age:
                img = im
        arrived = bool(self._images) and self._images[-1][0] >= t
        return img, arrived

    def _release(self, final: bool) -> list[Observation]:
        if self._pending is None:
            return []
        t, scan = self._pending
        odom = self._odom_at(t)
        image, image_in = self._image_at(t) if self._images else (None, False)
        ready = odom is not None and (image_in or not self.require_image)
        if not ready and not final:
            return []
        if odom is None:
            latest = self.latest_odom
            if latest is None:
                self.counters.add("scan", "no odometry yet")
                self._pending = None
                return []
            odom = latest[1]
            self.counters.add("odom", "late: scan used the latest pose")
        self._pending = None
        return [Observation(t=t, odom=odom, scan=scan, image=image)]


def stamp_to_seconds(sec: int, nanosec: int) -> float:
    """A ROS time ``(sec, nanosec)`` in seconds."""
    return float(sec) + 1e-9 * float(nanosec)


def seconds_to_stamp(t: float) -> tuple[int, int]:
    """Seconds as a ROS time ``(sec, nanosec)``; round-trips with :func:`stamp_to_seconds` to within 1 ns."""
    ns = int(round(float(t) * 1e9))
    return ns // 1_000_000_000, ns % 1_000_000_000
