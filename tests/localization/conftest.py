"""A small asymmetric two-room map and a simulated drive through it."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from toponav.core.se2 import compose, relative, wrap_angle
from toponav.core.types import LaserScan
from toponav.maps.grid import OccupancyGrid
from toponav.maps.raycast import Raycaster

RES = 0.05


def _fill(occ: np.ndarray, x0: float, x1: float, y0: float, y1: float) -> None:
    occ[int(round(y0 / RES)) : int(round(y1 / RES)), int(round(x0 / RES)) : int(round(x1 / RES))] = True


def two_rooms() -> OccupancyGrid:
    """8 m x 6 m: a left room with a partial wall and a box, a door, a right room with a pillar."""
    occ = np.zeros((int(6.0 / RES), int(8.0 / RES)), dtype=bool)
    w = 0.1
    _fill(occ, 0, 8, 0, w)
    _fill(occ, 0, 8, 6 - w, 6)
    _fill(occ, 0, w, 0, 6)
    _fill(occ, 8 - w, 8, 0, 6)
    _fill(occ, 5.0, 5.0 + w, 0, 2.0)  # dividing wall, door at y in [2, 3]
    _fill(occ, 5.0, 5.0 + w, 3.0, 6)
    _fill(occ, 0, 2.5, 3.8, 3.8 + w)  # partial wall in the left room
    _fill(occ, 3.3, 3.9, 0.9, 1.4)  # box
    _fill(occ, 6.4, 6.7, 4.3, 4.6)  # pillar
    _fill(occ, 7.3, 7.9, 0.1, 0.8)  # cabinet in a corner
    _fill(occ, 1.0, 1.2, 5.2, 5.9)  # short stub on the top wall
    return OccupancyGrid.from_masks(occ, RES)


@dataclass
class Drive:
    truth: list[np.ndarray]  # T_map_base
    odom: list[np.ndarray]  # T_odom_base, with drift
    scans: list[LaserScan]


ODOM_FLOOR = np.array([0.0, 0.003, 0.002])  # lateral slip [m] and heading jitter [rad] per step
BEAMS = np.linspace(-np.pi, np.pi, 181)[:-1]


def make_scan(
    caster: Raycaster, pose: np.ndarray, rng: np.random.Generator, max_range: float = 8.0
) -> LaserScan:
    r = caster.cast_poses(pose, BEAMS, max_range)
    hit = r < max_range
    r = np.where(hit, r + rng.normal(0.0, 0.02, r.shape), r)
    return LaserScan(ranges=r, angles=BEAMS.copy(), range_min=0.05, range_max=max_range)


def drive(
    grid: OccupancyGrid,
    waypoints,
    rng: np.random.Generator,
    start_theta: float = 0.0,
    step: float = 0.1,
    turn: float = 0.25,
    odom_noise: float = 0.05,
    odom0=(10.0, -5.0, 1.0),
) -> Drive:
    """Drive through ``waypoints`` (turn on the spot, then go straight), with noisy odometry."""
    caster = Raycaster(grid)
    wps = [np.asarray(p, dtype=np.float64) for p in waypoints]
    pose = np.array([wps[0][0], wps[0][1], start_theta])
    odom = np.array(odom0, dtype=np.float64)  # odometry has its own frame
    out = Drive([pose.copy()], [odom.copy()], [make_scan(caster, pose, rng)])
    for goal in wps[1:]:
        while True:
            d = goal - pose[:2]
            dist = float(np.hypot(*d))
            if dist < 1e-9:
                break
            err = float(wrap_angle(np.arctan2(d[1], d[0]) - pose[2]))
            if abs(err) > 1e-6:
                inc = np.array([0.0, 0.0, float(np.clip(err, -turn, turn))])
            else:
                inc = np.array([min(step, dist), 0.0, 0.0])
            new_pose = compose(pose, inc)
            if abs(err) <= 1e-6:
                new_pose[:2] = pose[:2] + min(step, dist) * d / dist
            true_inc = relative(pose, new_pose)
            scale = 1.0 + odom_noise * rng.standard_normal(3)
            noisy = true_inc * scale + ODOM_FLOOR * rng.standard_normal(3)
            odom = compose(odom, noisy)
            pose = new_pose
            out.truth.append(pose.copy())
            out.odom.append(odom.copy())
            out.scans.append(make_scan(caster, pose, rng))
    return out


@pytest.fixture(scope="session")
def rooms() -> OccupancyGrid:
    """The two-room map (see :func:`two_rooms`)."""
    return two_rooms()


@pytest.fixture(name="drive")
def drive_fixture():
    """The :func:`drive` simulator, as a fixture so tests need not import this module."""
    return drive
