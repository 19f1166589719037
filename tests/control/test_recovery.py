import numpy as np

from toponav.control.recovery import ScanMemory, rear_clear


def test_rear_clear_sees_a_wall_in_the_strip_behind():
    assert rear_clear(np.zeros((0, 2)), 0.25, 0.3)
    assert not rear_clear(np.array([[-0.4, 0.0]]), 0.25, 0.3)
    assert rear_clear(np.array([[-0.1, 0.6]]), 0.25, 0.3)  # beside the strip, not behind
    assert rear_clear(np.array([[1.0, 0.0]]), 0.25, 0.3)  # ahead


def test_scan_memory_carries_points_into_the_current_frame():
    mem = ScanMemory(horizon_s=1.0)
    # At the origin the robot sees a point 1 m to its left; then it turns 90 degrees left on the spot.
    mem.add(0.0, np.zeros(3), np.array([[0.0, 1.0]]))
    pts = mem.points_base(np.array([0.0, 0.0, np.pi / 2]))
    np.testing.assert_allclose(pts, [[1.0, 0.0]], atol=1e-12)
    # Older than the horizon: forgotten.
    mem.add(2.0, np.zeros(3), np.array([[5.0, 0.0]]))
    assert len(mem.points_base(np.zeros(3))) == 1
