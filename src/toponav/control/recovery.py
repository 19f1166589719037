"""Getting out of a wedge: backing up only where the robot has room.

A lidar of less than 360 degrees does not see straight back, so a robot that
backs up on its current scan alone may reverse into a wall end that turned
out of its field of view a moment ago. :class:`ScanMemory` keeps the end
points of the last scans in the odometry frame, so that :func:`rear_clear`
can check the strip the robot sweeps backing up against what it saw
recently too.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from toponav.core.se2 import inverse, transform_points


class ScanMemory:
    """End points of the last ``horizon_s`` [s] of scans, held in the ``odom`` frame."""

    def __init__(self, horizon_s: float = 1.5) -> None:
        self.horizon_s = float(horizon_s)
        self._frames: deque[tuple[float, np.ndarray]] = deque()

    def reset(self) -> None:
        self._frames.clear()

    def add(self, t: float, odom, points_base) -> None:
        """Remember the scan end points ``(M, 2)`` [m] in ``base_link`` taken at odometry pose ``odom``."""
        pts = np.asarray(points_base, dtype=np.float64).reshape(-1, 2)
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        self._frames.append((float(t), transform_points(np.asarray(odom, dtype=np.float64), pts).reshape(-1, 2)))
        while self._frames and self._frames[0][0] < t - self.horizon_s:
            self._frames.popleft()

    def points_base(self, odom) -> np.ndarray:
        """Every remembered point ``(K, 2)`` [m] in the current ``base_link`` (odometry pose ``odom``)."""
        if not self._frames:
            return np.zeros((0, 2))
        pts = np.concatenate([f[1] for f in self._frames], axis=0)
        return transform_points(inverse(np.asarray(odom, dtype=np.float64)), pts).reshape(-1, 2)


def blind_points(memory_base, fov: float, reach: float) -> np.ndarray:
    """The remembered points ``(K, 2)`` [m] in ``base_link`` that the lidar cannot see now: outside
    its field of view ``fov`` [rad] (centred ahead) and within ``reach`` [m]. A local planner adds
    them to the scan, so that a turn does not sweep the robot into a wall end it turned away from."""
    p = np.asarray(memory_base, dtype=np.float64).reshape(-1, 2)
    if p.shape[0] == 0 or fov >= 2.0 * np.pi:
        return p[:0]
    keep = (np.abs(np.arctan2(p[:, 1], p[:, 0])) > 0.5 * fov - 0.05) & (np.hypot(p[:, 0], p[:, 1]) < reach)
    return p[keep]


def rear_clear(points_base, radius: float, length: float, margin: float = 0.08) -> bool:
    """Whether no point ``(M, 2)`` [m] in ``base_link`` lies in the strip a disc of ``radius`` [m]
    sweeps backing straight up ``length`` [m], widened by ``margin`` [m]; points behind at the
    edges of a partial field of view (bearing beyond 120 degrees) count within a wider strip."""
    p = np.asarray(points_base, dtype=np.float64).reshape(-1, 2)
    if p.shape[0] == 0:
        return True
    x, y = p[:, 0], p[:, 1]
    reach = radius + length + margin
    rear = np.abs(np.arctan2(y, x)) > 2.1
    behind = (x < 0.0) & (x > -reach) & ((np.abs(y) < radius + margin) | (rear & (np.abs(y) < 1.2 * reach)))
    return not bool(behind.any())
