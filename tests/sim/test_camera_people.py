"""The camera draws people where they stand and hides them behind walls; blackouts give black frames."""

import numpy as np

from toponav.core.types import CameraSpec, Command, RobotSpec
from toponav.sim.camera import CameraSim
from toponav.sim.people import PeopleConfig
from toponav.sim.simulator import Simulator


def test_people_appear_in_front_and_not_behind_walls(teach_world):
    cam = CameraSim(CameraSpec(), teach_world, np.random.default_rng(0))
    pose = np.array([2.0, 3.0, 0.0])
    base = cam.render(pose, noise_seed=1)
    ahead = base.copy()
    cam.draw_people(ahead, pose, np.array([[4.0, 3.0]]), 0.25)
    changed = np.any(ahead != base, axis=2)
    cols = np.flatnonzero(changed.any(axis=0))
    # Straight ahead is the middle of the panorama; 0.25 m at 2 m subtends about 14 deg (20 px of 512).
    assert cols.size and abs(cols.mean() - 255.5) < 3 and 12 <= cols.size <= 26
    rows = np.flatnonzero(changed[:, cols[len(cols) // 2]])
    assert rows.min() < 64 < rows.max()  # from above the horizon (head) to below it (feet)
    behind = base.copy()
    cam.draw_people(behind, pose, np.array([[13.0, 3.0]]), 0.25)  # outside the 12 m room: behind its wall
    assert np.array_equal(behind, base)


def test_simulator_blackout_and_people_in_frames(teach_world):
    robot = RobotSpec(camera=CameraSpec())
    sim = Simulator(
        teach_world,
        robot,
        np.array([2.0, 3.0, 0.0]),
        np.random.default_rng(0),
        camera_blackout=(0.2, 0.5),
        people=PeopleConfig(count=2),
    )
    frames = []
    for _ in range(8):
        frames.append(sim.observe().image)
        sim.step(Command(0.0, 0.0))
    black = [not f.any() for f in frames]
    assert black == [False, False, True, True, True, False, False, False]
