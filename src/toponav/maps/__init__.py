"""Maps: grid geometry, occupancy grids, distance fields, raycasting and sketch import."""

from toponav.maps.distance import LikelihoodField, distance_field
from toponav.maps.grid import FREE, OCCUPIED, UNKNOWN, GridGeometry, OccupancyGrid
from toponav.maps.log_mapping import LogMapper, LogMappingConfig, build_map, map_from_log
from toponav.maps.raycast import Raycaster, raycast
from toponav.maps.sketch import SketchConfig, dominant_direction, import_sketch, read_sketch_image, sketch_from_image

__all__ = [
    "FREE",
    "OCCUPIED",
    "UNKNOWN",
    "GridGeometry",
    "LikelihoodField",
    "LogMapper",
    "LogMappingConfig",
    "OccupancyGrid",
    "Raycaster",
    "SketchConfig",
    "build_map",
    "distance_field",
    "dominant_direction",
    "import_sketch",
    "map_from_log",
    "raycast",
    "read_sketch_image",
    "sketch_from_image",
]
