"""Nav2's beam model: the formula, the raycast it rests on, MCL tracking with it, bad input."""

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.types import LaserScan
from toponav.localization import MCLConfig, MonteCarloLocalizer
from toponav.localization.beam_model import BeamModel, BeamModelConfig
from toponav.maps.raycast import Raycaster

TOUR = [(1.5, 1.5), (4.3, 2.5), (6.0, 2.5), (6.0, 1.2), (7.0, 3.5)]


def _nav2(expected: np.ndarray, observed: np.ndarray, rmax: float, c: BeamModelConfig) -> np.ndarray:
    """Nav2's beam model written out beam by beam in plain Python."""
    out = []
    for row in expected:
        p = 1.0
        for z_exp, z_obs in zip(row, observed):
            z = z_obs - z_exp
            pz = c.z_hit * np.exp(-(z * z) / (2 * c.sigma_hit**2))
            if z < 0:
                pz += c.z_short * c.lambda_short * np.exp(-c.lambda_short * z_obs)
            pz += c.z_max if z_obs == rmax else c.z_rand / rmax
            p += pz**3
        out.append(p)
    return np.array(out)


def test_scores_follow_nav2s_formula(rooms):
    rc = Raycaster(rooms)
    angles = np.linspace(-2.0, 2.0, 9)
    truth = np.array([1.5, 1.5, 0.2])
    ranges = rc.cast_poses(truth, angles, 8.0)
    ranges[3] = 8.0  # a max-range reading
    ranges[5] = 0.01  # below range_min: read as range_max
    ranges[6] = np.nan  # dropped
    scan = LaserScan(ranges, angles, 0.05, 8.0)
    cfg = BeamModelConfig(max_beams=9)
    model = BeamModel(rc, cfg)
    parts = np.array([truth, truth + [0.3, -0.2, 0.1], truth + [0.0, 0.0, 0.5]])
    got = model.score(parts, scan)
    keep = ~np.isnan(ranges)
    obs = np.where(ranges <= 0.05, 8.0, ranges)[keep]
    expected = rc.cast_poses(parts, angles[keep], 8.0)
    np.testing.assert_allclose(got, _nav2(expected, obs, 8.0, cfg), rtol=1e-12)
    assert got[0] > got[1] and got[0] > got[2]


def test_mcl_tracks_with_the_beam_model(rooms, drive):
    d = drive(rooms, TOUR, np.random.default_rng(2), start_theta=0.3)
    cfg = MCLConfig(particles=500, sensor_model="beam", max_beams=30)
    mcl = MonteCarloLocalizer(rooms, cfg, np.random.default_rng(4))
    assert isinstance(mcl.sensor_model, BeamModel) and mcl.sensor_model.config.max_beams == 30
    mcl.init_pose(d.truth[0], [0.3, 0.3, 0.1])
    for odom, scan in zip(d.odom, d.scans):
        mcl.update(odom, scan)
    est = mcl.estimate()
    assert np.hypot(*(est[:2] - d.truth[-1][:2])) < 0.2


def test_beam_model_config_validation():
    with pytest.raises(ConfigError, match="z_short"):
        BeamModelConfig(z_short=-1.0)
    with pytest.raises(ConfigError, match="lambda_short"):
        BeamModelConfig(lambda_short=0.0)
    with pytest.raises(ConfigError, match="max_beams"):
        BeamModelConfig(max_beams=0)
    with pytest.raises(ConfigError, match="grid"):
        BeamModel.from_mcl(None, MCLConfig(sensor_model="beam"))
