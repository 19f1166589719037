"""The visual path-control rule on rendered frames: its sign, its rotation, its tests."""

import math

import numpy as np
import pytest

from toponav.control.visual_path import ADVANCE, LOST, VisualPathConfig, control_rule, robust_rotation, votes
from toponav.core.errors import ConfigError
from toponav.core.types import CameraSpec
from toponav.io.ros_map import load_ros_map
from toponav.sim.camera import CameraSim
from toponav.sim.world import World
from toponav.sim.worlds import world_path
from toponav.vision.features import FeatureExtractor

TAUGHT = np.array([20.0, 7.0, 0.0])  # in office-loop's corridor, facing along it


@pytest.fixture(scope="module")
def office():
    world = World(load_ros_map(world_path("office-loop") / "world.yaml"))
    cam = CameraSim(CameraSpec(), world, np.random.default_rng(0))
    fx = FeatureExtractor(camera=cam.model)
    return cam, fx, fx(cam.render(TAUGHT, noise_seed=1))


def test_votes_follow_the_papers_text():
    # A feature that looks smaller now than when taught is farther now: go towards it (+1).
    assert list(votes([1.0, 1.5, 1.05], [1.5, 1.0, 1.0], 1.1)) == [1.0, -1.0, 0.0]


def test_robust_rotation_ignores_outliers_and_wraps():
    d = np.r_[np.full(40, 3.1), np.full(30, -3.1), np.linspace(-1, 1, 20)]
    assert abs(abs(robust_rotation(d)) - math.pi) < 0.1
    assert robust_rotation(np.array([])) == 0.0


@pytest.mark.parametrize("dtheta", [math.radians(20), -math.radians(20)])
def test_turns_towards_the_taught_view(office, dtheta):
    cam, fx, taught = office
    live = fx(cam.render(TAUGHT + [0.0, 0.0, dtheta], noise_seed=2))
    out = control_rule(live, taught)
    # Rotated by +20 deg, the robot must turn by about -20 deg, and the other way round.
    assert np.sign(out.rotation) == -np.sign(dtheta)
    assert abs(out.rotation + dtheta) < math.radians(5)


@pytest.mark.parametrize("offset", [(0.5, 0.0), (-0.5, 0.0), (0.0, 0.5), (0.0, -0.5)])
def test_moves_towards_the_taught_position(office, offset):
    cam, fx, taught = office
    live = fx(cam.render(TAUGHT + [*offset, 0.0], noise_seed=3))
    out = control_rule(live, taught)
    assert out.decision != LOST and out.nvotes > 20
    # X points back to where the frame was taught (the robot's heading equals the taught one).
    back = -np.asarray(offset) / np.hypot(*offset)
    assert np.dot(out.X / np.hypot(*out.X), back) > math.cos(math.radians(45))
    # The paper's printed sign would point away.
    assert np.dot(-out.X, back) < 0


def test_at_the_carrot_the_vote_share_separates_better(office):
    cam, fx, taught = office
    at = control_rule(fx(cam.render(TAUGHT, noise_seed=4)), taught)
    off = control_rule(fx(cam.render(TAUGHT + [0.05, 0.0, 0.0], noise_seed=4)), taught)
    assert at.vote_share < 0.1 < off.vote_share
    assert off.vote_share > 3 * at.vote_share
    share = VisualPathConfig(at_test="vote_share")
    assert control_rule(fx(cam.render(TAUGHT, noise_seed=4)), taught, share).decision == ADVANCE


def test_a_black_frame_is_lost(office):
    _, fx, taught = office
    out = control_rule(fx(np.zeros((128, 512, 3), np.uint8)), taught)
    assert out.decision == LOST and out.nmatches == 0


def test_config_checks():
    with pytest.raises(ConfigError, match="at_test"):
        VisualPathConfig(at_test="maybe")
    with pytest.raises(ConfigError, match="k_lost <= k_advance"):
        VisualPathConfig(k_lost=50)
