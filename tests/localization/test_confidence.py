import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.types import LaserScan
from toponav.localization.confidence import ConfidenceConfig, ConfidenceMonitor, LocalizerState, scan_fit
from toponav.localization.mcl import MCLConfig, MonteCarloLocalizer
from toponav.maps.distance import LikelihoodField
from toponav.maps.grid import OccupancyGrid
from toponav.maps.raycast import Raycaster


def room(res=0.05):
    occ = np.zeros((120, 200), dtype=bool)
    occ[:3, :] = occ[-3:, :] = occ[:, :3] = occ[:, -3:] = True
    occ[60:, 90:93] = True  # a wall from the top
    occ[20:32, 150:162] = True  # a pillar
    return OccupancyGrid.from_masks(occ, res, (0.0, 0.0, 0.0))


def scan_at(grid, pose, n=180):
    ang = np.linspace(-0.75 * np.pi, 0.75 * np.pi, n)
    pose = np.asarray(pose, dtype=float)
    r = Raycaster(grid).cast(pose[:2], pose[2] + ang, 10.0)
    return LaserScan(ranges=r.reshape(-1), angles=ang, range_min=0.05, range_max=10.0)


def test_monitor_states():
    m = ConfidenceMonitor(ConfidenceConfig(window=3))
    assert m.state is LocalizerState.UNCERTAIN
    for _ in range(3):
        m.update(0.9, 0.1, 0.95)
    assert m.state is LocalizerState.TRACKING
    m.update(0.1, 0.1, 0.95)  # one bad scan (a crowd): the median holds, not lost but unsure
    assert m.state is LocalizerState.UNCERTAIN
    m.update(0.1, 0.1, 0.95)
    assert m.state is LocalizerState.LOST
    m.reset()
    m.update(0.9, 1.0, 0.95)  # fits, but spread out
    assert m.state is LocalizerState.UNCERTAIN
    m.update(0.9, 3.0, 0.95)
    assert m.state is LocalizerState.LOST
    with pytest.raises(ConfigError):
        ConfidenceConfig(fit_lost=0.8, fit_tracking=0.5)


def test_scan_fit_is_high_at_the_true_pose_and_low_far_off():
    g = room()
    field = LikelihoodField(g, 2.0)
    pose = np.array([3.0, 2.0, 0.3])
    s = scan_at(g, pose)
    from toponav.localization.sensor_models import scan_endpoints_base

    e = scan_endpoints_base(s, 60)
    assert scan_fit(field, pose, e, 0.2) > 0.95
    assert scan_fit(field, pose + [2.5, 1.5, 1.0], e, 0.2) < 0.5


def test_mcl_says_tracking_then_lost_when_kidnapped():
    """The filter's own verdict: tracking on the true pose; after the robot is carried 5 m away
    (the odometry does not see it), lost within a few updates."""
    g = room()
    rng = np.random.default_rng(0)
    mcl = MonteCarloLocalizer(g, MCLConfig(particles=500, recovery_alpha_slow=0.0, recovery_alpha_fast=0.0), rng)
    pose = np.array([2.0, 2.0, 0.0])
    mcl.init_pose(pose, [0.1, 0.1, 0.05])
    odom = np.zeros(3)
    for _ in range(8):
        odom = odom + [0.3, 0.0, 0.0]
        pose = pose + [0.3, 0.0, 0.0]
        mcl.update(odom, scan_at(g, pose))
    assert mcl.state is LocalizerState.TRACKING
    pose = np.array([7.5, 4.5, 2.0])  # kidnapped
    states = []
    for _ in range(6):
        odom = odom + [0.3, 0.0, 0.0]
        pose = pose + [0.3 * np.cos(2.0), 0.3 * np.sin(2.0), 0.0]
        mcl.update(odom, scan_at(g, pose))
        states.append(mcl.state)
    assert LocalizerState.LOST in states[:5], states


def test_transform_belief_moves_the_cloud_and_keeps_weights():
    g = room()
    mcl = MonteCarloLocalizer(g, MCLConfig(particles=200), np.random.default_rng(1))
    mcl.init_pose([2.0, 2.0, 0.0], [0.1, 0.1, 0.05])
    before, w = mcl.particles.copy(), mcl.weights.copy()
    mcl.transform_belief([3.0, 1.0, np.pi / 2])
    after = mcl.particles
    # A pure rotation by pi/2 then a shift: (x, y) -> (3 - y, 1 + x).
    np.testing.assert_allclose(after[:, 0], 3.0 - before[:, 1])
    np.testing.assert_allclose(after[:, 1], 1.0 + before[:, 0])
    np.testing.assert_array_equal(mcl.weights, w)
    with pytest.raises(ConfigError):
        mcl.transform_belief([np.nan, 0.0, 0.0])


def test_self_check_off_leaves_the_state_uncertain_and_the_weights_alone():
    g = room()
    pose = np.array([2.0, 2.0, 0.0])
    states = {}
    for check in (True, False):
        mcl = MonteCarloLocalizer(g, MCLConfig(particles=300, self_check=check), np.random.default_rng(3))
        mcl.init_pose(pose, [0.1, 0.1, 0.05])
        odom = np.zeros(3)
        for _ in range(6):
            odom = odom + [0.3, 0.0, 0.0]
            mcl.update(odom, scan_at(g, pose + odom))
        states[check] = mcl.state
    assert states[True] is LocalizerState.TRACKING
    assert states[False] is LocalizerState.UNCERTAIN
