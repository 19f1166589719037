"""Fixtures of the simulator tests: small worlds and brute-force geometry."""

from __future__ import annotations

import numpy as np
import pytest

from toponav.maps.grid import OccupancyGrid


def box_grid(width: float = 6.0, height: float = 4.0, res: float = 0.05, origin=(0.0, 0.0, 0.0)):
    """A free rectangle with a one-cell solid border (outer walls on the grid edge)."""
    rows, cols = round(height / res), round(width / res)
    occ = np.zeros((rows, cols), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    return OccupancyGrid.from_masks(occ, res, origin)


def true_distance(grid: OccupancyGrid, p: np.ndarray) -> np.ndarray:
    """Exact distance [m] from points ``(N, 2)`` to the solid cells (squares) of an unrotated grid."""
    res = grid.resolution
    ox, oy, _ = grid.geometry.origin
    rc = np.argwhere(grid.blocked)
    lo = rc[:, ::-1] * res + np.array([ox, oy])
    hi = lo + res
    p = np.atleast_2d(p)
    dx = np.maximum(0.0, np.maximum(lo[None, :, 0] - p[:, None, 0], p[:, None, 0] - hi[None, :, 0]))
    dy = np.maximum(0.0, np.maximum(lo[None, :, 1] - p[:, None, 1], p[:, None, 1] - hi[None, :, 1]))
    return np.hypot(dx, dy).min(axis=1)


@pytest.fixture
def make_box():
    """Factory of :func:`box_grid` worlds."""
    return box_grid


@pytest.fixture
def exact_distance():
    """:func:`true_distance`."""
    return true_distance
