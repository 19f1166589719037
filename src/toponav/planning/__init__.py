"""Planning: route search over topological maps and A* on cost grids."""

from toponav.planning.grid_search import (
    GridPlanner,
    GridPlannerConfig,
    astar_grid,
    clearance,
    inflate,
    path_cost,
)
from toponav.planning.route import EDGE_COSTS, CSRGraph, Route, plan_route

__all__ = [
    "EDGE_COSTS",
    "CSRGraph",
    "GridPlanner",
    "GridPlannerConfig",
    "Route",
    "astar_grid",
    "clearance",
    "inflate",
    "path_cost",
    "plan_route",
]
