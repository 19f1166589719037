"""Small worlds written to tmp_path for scenario tests."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from toponav.io.ros_map import save_ros_map
from toponav.maps.grid import OccupancyGrid


def box_world(width_m: float = 12.0, height_m: float = 8.0, res: float = 0.05) -> OccupancyGrid:
    """A walled rectangle with a pillar and a partial inner wall, so scans are unambiguous."""
    rows, cols = int(round(height_m / res)), int(round(width_m / res))
    occ = np.zeros((rows, cols), dtype=bool)
    t = 4
    occ[:t, :] = occ[-t:, :] = True
    occ[:, :t] = occ[:, -t:] = True
    occ[int(rows * 0.55) :, int(cols * 0.45) : int(cols * 0.45) + t] = True  # inner wall from the top
    occ[int(rows * 0.2) : int(rows * 0.2) + 12, int(cols * 0.75) : int(cols * 0.75) + 12] = True  # pillar
    return OccupancyGrid.from_masks(occ, res, (0.0, 0.0, 0.0))


@pytest.fixture
def scenario_dir(tmp_path: Path):
    """A folder with world.yaml/.pgm and a function writing scenario YAML text into it."""
    save_ros_map(box_world(), tmp_path / "world.yaml")

    def write(text: str, name: str = "scenario.yaml") -> Path:
        p = tmp_path / name
        p.write_text(text)
        return p

    return tmp_path, write


@pytest.fixture
def good_yaml() -> str:
    """A valid scenario on the box world."""
    return GOOD


GOOD = """
name: box
world: {map: world.yaml}
prior: {kind: grid, map: world.yaml}
places:
  a: {prior: [1.5, 1.5], world: [1.5, 1.5]}
  b: {prior: [10.0, 6.5], world: [10.0, 6.5]}
  c: {prior: [3.0, 6.0], world: [3.0, 6.0]}
start: {place: a, theta: 0.0}
tasks: [b, c]
method: metric
robot: {radius: 0.2, max_speed: 0.6, lidar: {beams: 180, fov_deg: 270, max_range: 10.0}}
trials: 2
limits: {time_per_task_s: 120}
success_radius: 0.5
"""


# -- teach runs (the visual methods) -------------------------------------------------------
TEACH_PLACES = {"door": np.array([1.5, 3.0]), "desk": np.array([8.0, 3.0]), "shelf": np.array([8.0, 6.5])}


@pytest.fixture(scope="session")
def teach_world():
    """The box world as a simulator world."""
    from toponav.sim.world import World

    return World(box_world())


@pytest.fixture(scope="session")
def short_teach_run(teach_world):
    """A simulated teach run door -> desk -> shelf in the box world (about 12 m, 170 frames)."""
    from toponav.core.types import CameraSpec, RobotSpec
    from toponav.sim.teacher import teach

    robot = RobotSpec(camera=CameraSpec())
    return teach(teach_world, robot, TEACH_PLACES, ["door", "desk", "shelf"], np.random.default_rng(3))


@pytest.fixture(scope="session")
def tiny_teach_run(short_teach_run):
    """The first 12 frames of :func:`short_teach_run`, named ``door`` and ``hall`` at its ends (fast I/O tests)."""
    from toponav.core.teach import PLACE, TeachEvent, TeachRun

    r, n = short_teach_run, 12
    events = (TeachEvent(0, float(r.t[0]), PLACE, "door"), TeachEvent(n - 1, float(r.t[n - 1]), PLACE, "hall"))
    return TeachRun(
        t=r.t[:n], odom=r.odom[:n], images=r.images[:n], truth=r.truth[:n], camera=r.camera, meta=r.meta, events=events
    )


@pytest.fixture(scope="session")
def teach_places():
    """The box world's named places (world frame)."""
    return dict(TEACH_PLACES)
