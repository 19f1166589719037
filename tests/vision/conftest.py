"""Rendered frames of a bundled office world, shared by the vision tests."""

from __future__ import annotations

import numpy as np
import pytest

from toponav.core.types import CameraSpec
from toponav.io.ros_map import load_ros_map
from toponav.sim.camera import CameraSim
from toponav.sim.world import World
from toponav.sim.worlds import world_path


@pytest.fixture(scope="session")
def office() -> World:
    return World(load_ros_map(world_path("office-loop") / "world.yaml"))


@pytest.fixture(scope="session")
def camera(office) -> CameraSim:
    """The default 512 x 128 panorama."""
    return CameraSim(CameraSpec(), office, np.random.default_rng(0))


@pytest.fixture
def corridor() -> np.ndarray:
    """A pose in a straight corridor of office-loop (y = 7 m, x from 7 m to 37 m), facing +x."""
    return np.array([10.0, 7.0, 0.0])
