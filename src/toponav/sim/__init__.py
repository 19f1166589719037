"""The 2D simulator: ground-truth world, differential-drive robot, wheel odometry, lidar, camera.

Generated office buildings and the bundled worlds are in :mod:`toponav.sim.worlds`.
"""

from toponav.sim.camera import LIGHTINGS, CameraSim
from toponav.sim.lidar import LidarSim
from toponav.sim.odometry import WheelOdometry, decompose_increment
from toponav.sim.robot import DiffDriveRobot
from toponav.sim.simulator import Simulator
from toponav.sim.world import World

__all__ = [
    "LIGHTINGS",
    "CameraSim",
    "DiffDriveRobot",
    "LidarSim",
    "Simulator",
    "WheelOdometry",
    "World",
    "decompose_increment",
]
