"""Maps: grid geometry, occupancy grids, distance fields and raycasting."""

from toponav.maps.distance import LikelihoodField, distance_field
from toponav.maps.grid import FREE, OCCUPIED, UNKNOWN, GridGeometry, OccupancyGrid
from toponav.maps.log_mapping import LogMapper, LogMappingConfig, build_map, map_from_log
from toponav.maps.raycast import Raycaster, raycast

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
    "build_map",
    "distance_field",
    "map_from_log",
    "raycast",
]
