"""toponav.io: map and log file formats at the edges of the system."""

from toponav.io.ros_map import load_ros_map, pixels_to_occupancy, read_image, save_ros_map

__all__ = ["load_ros_map", "pixels_to_occupancy", "read_image", "save_ros_map"]
