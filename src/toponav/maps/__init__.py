"""Maps: grid geometry, occupancy grids, distance fields and raycasting."""

from toponav.maps.grid import FREE, OCCUPIED, UNKNOWN, GridGeometry, OccupancyGrid

__all__ = ["FREE", "OCCUPIED", "UNKNOWN", "GridGeometry", "OccupancyGrid"]
