"""GridPlanner: obstacles marked from the scan, penalties, the map's own connectivity, narrow cells."""

import numpy as np
import pytest

from toponav.core.errors import ConfigError, NoRoute
from toponav.maps.grid import OccupancyGrid
from toponav.planning.grid_search import GridPlanner, GridPlannerConfig, inflate


def two_rooms(door=True) -> OccupancyGrid:
    """Two 4 x 4 m rooms side by side (0.05 m cells), a 1 m door between them when ``door``."""
    occ = np.zeros((80, 160), dtype=bool)
    occ[:2, :] = occ[-2:, :] = occ[:, :2] = occ[:, -2:] = True
    occ[:, 79:81] = True
    if door:
        occ[30:50, 79:81] = False
    return OccupancyGrid.from_masks(occ, 0.05, (0.0, 0.0, 0.0))


A, B = (1.0, 2.0), (7.0, 2.0)


def test_marked_obstacles_close_the_door_and_clearing_reopens_it():
    p = GridPlanner(two_rooms(), 0.25)
    assert len(p.plan(A, B)) > 2
    door = np.array([[4.0, y] for y in np.arange(1.5, 2.55, 0.05)])
    assert p.mark_obstacles(door) > 0 and p.has_marks
    with pytest.raises(NoRoute):
        p.plan(A, B)
    # The map itself still connects them: a marked obstacle is not the map's no_route.
    assert p.connected(A, B)
    p.clear_marks()
    assert not p.has_marks and len(p.plan(A, B)) > 2


def test_connected_is_false_when_the_map_has_no_way():
    p = GridPlanner(two_rooms(door=False), 0.25)
    assert not p.connected(A, B) and p.connected(A, (3.0, 3.0))


def test_a_penalty_costs_more_and_survives_marks_until_cleared():
    p = GridPlanner(two_rooms(), 0.25)
    base = p.costmap.copy()
    p.add_penalty((2.0, 2.0), 0.5, 25.0)
    changed = p.costmap != base
    assert changed.any() and np.all(p.costmap[changed] == base[changed] + 25.0)
    p.mark_obstacles(np.array([[6.0, 3.5]]))  # rebuilds the cost map: the penalty stays
    assert p.costmap[changed].min() >= 25.0
    p.clear_penalties()
    assert p.costmap[changed].max() < 25.0
    with pytest.raises(ConfigError):
        p.add_penalty((2.0, 2.0), 0.0, 1.0)


def test_narrow_cost_makes_cells_with_little_to_spare_dearer():
    g = two_rooms()
    plain = inflate(g, 0.25)
    narrow = inflate(g, 0.25, narrow_margin=0.1, narrow_cost=20.0)
    finite = np.isfinite(plain)
    extra = narrow[finite] - plain[finite]
    assert set(np.round(np.unique(extra), 9)) == {0.0, 20.0}
    assert (extra > 0).any() and (extra == 0).any()
    planner = GridPlanner(g, 0.25, GridPlannerConfig(narrow_margin=0.1, narrow_cost=20.0))
    np.testing.assert_array_equal(planner.costmap, narrow)
