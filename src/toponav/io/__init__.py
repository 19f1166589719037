"""toponav.io: map and log file formats at the edges of the system."""

from toponav.io.carmen import read_carmen
from toponav.io.cmu import read_cmu_log, read_wean_map
from toponav.io.logs import ParseReport, RobotLog, read_log
from toponav.io.ros_map import load_ros_map, pixels_to_occupancy, read_image, save_ros_map

__all__ = [
    "ParseReport",
    "RobotLog",
    "load_ros_map",
    "pixels_to_occupancy",
    "read_carmen",
    "read_cmu_log",
    "read_image",
    "read_log",
    "read_wean_map",
    "save_ros_map",
]
