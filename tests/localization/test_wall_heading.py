"""Heading from wall directions (the ``topometric`` method's correction between matches)."""

import math

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.types import LaserScan, LidarSpec
from toponav.localization.wall_heading import WallHeadingConfig, plan_wall_direction, scan_heading_offset
from toponav.maps.grid import OccupancyGrid


def _room_scan(rot: float, spec: LidarSpec | None = None, half=(3.0, 2.0)) -> LaserScan:
    """A scan from the centre of a ``2 half`` rectangular room whose walls are at ``rot`` [rad] in base_link."""
    spec = spec or LidarSpec()
    a = spec.beam_angles()
    b = a - rot  # beam angles in the room's frame
    c, s = np.abs(np.cos(b)), np.abs(np.sin(b))
    r = np.minimum(np.where(c > 1e-9, half[0] / np.maximum(c, 1e-9), np.inf),
                   np.where(s > 1e-9, half[1] / np.maximum(s, 1e-9), np.inf))  # fmt: skip
    return LaserScan(ranges=np.minimum(r, spec.max_range), angles=a, range_min=spec.min_range,
                     range_max=spec.max_range)  # fmt: skip


def test_the_plan_direction_of_an_axis_aligned_plan():
    occ = np.zeros((80, 120), dtype=bool)
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True
    occ[:40, 60] = True
    phi, conc = plan_wall_direction(OccupancyGrid.from_masks(occ, 0.05))
    assert abs(phi) < 1e-6 and conc > 0.9


@pytest.mark.parametrize("err", [-0.2, -0.05, 0.1, 0.25])
def test_a_heading_error_is_measured_from_the_walls(err):
    # The robot believes heading h + err; the room's walls are at -h in base_link when its true heading is h.
    h = 0.7
    scan = _room_scan(-h)
    off = scan_heading_offset(scan, h + err, 0.0)
    assert off == pytest.approx(err, abs=0.01)


def test_large_errors_and_no_walls_are_not_trusted():
    spec = LidarSpec()
    assert scan_heading_offset(_room_scan(-0.0), 0.5, 0.0) is None  # 0.5 rad: beyond max_offset
    empty = LaserScan(ranges=np.full(spec.beams, spec.max_range), angles=spec.beam_angles(),
                      range_min=spec.min_range, range_max=spec.max_range)  # fmt: skip
    assert scan_heading_offset(empty, 0.0, 0.0) is None
    # A round room (a column seen from inside a ring) has no wall direction.
    ring = LaserScan(ranges=np.full(spec.beams, 2.0), angles=spec.beam_angles(), range_min=spec.min_range,
                     range_max=spec.max_range)  # fmt: skip
    assert scan_heading_offset(ring, 0.0, 0.0) is None
    with pytest.raises(ConfigError):
        WallHeadingConfig(max_offset=math.pi / 2)
