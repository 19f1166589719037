"""Maps: grid geometry, occupancy grids, distance fields and raycasting."""

from toponav.maps.distance import LikelihoodField, distance_field
from toponav.maps.grid import FREE, OCCUPIED, UNKNOWN, GridGeometry, OccupancyGrid
from toponav.maps.raycast import Raycaster, raycast

__all__ = [
    "FREE",
    "OCCUPIED",
    "UNKNOWN",
    "GridGeometry",
    "LikelihoodField",
    "OccupancyGrid",
    "Raycaster",
    "distance_field",
    "raycast",
]
