import numpy as np
import pytest
from scipy import ndimage

from toponav.core.errors import UnknownName
from toponav.sim.worlds.generators import (
    GENERATORS,
    PLACE_CLEARANCE,
    ROBOT_RADIUS,
    WorldGenerationError,
    check_world,
    generate,
)

LAYOUTS = ["office-comb", "office-loop", "office-open"]


@pytest.fixture(scope="module")
def worlds():
    return {name: generate(name, 0) for name in LAYOUTS}


def test_the_layouts_are_registered():
    assert GENERATORS.names() == LAYOUTS
    with pytest.raises(UnknownName, match="office-loop"):
        generate("office-tower")


@pytest.mark.parametrize("name", LAYOUTS)
def test_size_resolution_and_outside(worlds, name):
    gw = worlds[name]
    g = gw.world
    assert g.resolution == 0.05
    assert gw.plan.geometry == g.geometry
    rows, cols = np.nonzero(~g.unknown)
    w = (cols.max() - cols.min() + 1) * g.resolution
    h = (rows.max() - rows.min() + 1) * g.resolution
    assert 30.0 <= w <= 50.5 and 20.0 <= h <= 30.5  # the building, outer walls included
    # Outside the building: unknown; the border is never free.
    for edge in (g.data[0], g.data[-1], g.data[:, 0], g.data[:, -1]):
        assert np.all(edge == -1)
    assert np.all(gw.plan.unknown == g.unknown)


@pytest.mark.parametrize("name", LAYOUTS)
def test_places_are_free_clear_and_mutually_reachable(worlds, name):
    gw = worlds[name]
    g = gw.world
    names = list(gw.places)
    assert names[0] == "lobby" and "kitchen" in names and len(names) >= 15
    xy = np.array([gw.places[n] for n in names])
    assert np.all(g.is_free(xy))
    # An independent, more conservative check than the generator's own: distances between cell
    # centres, less half a cell diagonal.
    res = g.resolution
    d = ndimage.distance_transform_edt(~g.blocked) * res - res * np.sqrt(0.5)
    cells = g.geometry.world_to_cell(xy)
    assert np.all(d[cells[:, 0], cells[:, 1]] >= PLACE_CLEARANCE)
    labels, _ = ndimage.label(d >= ROBOT_RADIUS + res * np.sqrt(0.5))
    comp = labels[cells[:, 0], cells[:, 1]]
    assert comp[0] > 0 and np.all(comp == comp[0])


@pytest.mark.parametrize("name", LAYOUTS)
def test_plan_has_walls_and_doors_only(worlds, name):
    gw = worlds[name]
    plan_occ, world_occ = gw.plan.occupied, gw.world.occupied
    assert not np.any(plan_occ & ~world_occ)
    extra = world_occ & ~plan_occ
    assert extra.sum() > 0.02 * world_occ.sum()  # furniture, cubicles: real discrepancies
    assert np.all(gw.plan.free | gw.plan.occupied | gw.plan.unknown)
    # Every room is reachable in the plan too: doors are openings in the plan's walls.
    res = gw.plan.resolution
    d = ndimage.distance_transform_edt(~gw.plan.blocked) * res
    labels, _ = ndimage.label(d >= ROBOT_RADIUS + res)
    cells = gw.plan.geometry.world_to_cell(np.array(list(gw.places.values())))
    comp = labels[cells[:, 0], cells[:, 1]]
    assert np.all(comp == comp[0]) and comp[0] > 0


def test_open_layout_has_cubicles_missing_from_the_plan(worlds):
    gw = worlds["office-open"]
    # The open-plan area (between the service band and the north corridor) is empty in the plan.
    r0, c0 = gw.world.geometry.world_to_cell([2.0, 7.0])
    r1, c1 = gw.world.geometry.world_to_cell([28.0, 19.0])
    assert not gw.plan.occupied[r0:r1, c0:c1].any()
    assert gw.world.occupied[r0:r1, c0:c1].mean() > 0.1


def test_deterministic_per_seed(worlds):
    again = generate("office-loop", 0)
    first = worlds["office-loop"]
    assert np.array_equal(again.world.data, first.world.data)
    assert np.array_equal(again.plan.data, first.plan.data)
    assert again.places == first.places
    other = generate("office-loop", 1)
    assert not np.array_equal(other.world.data, first.world.data)


def test_check_world_catches_broken_guarantees(worlds):
    gw = worlds["office-loop"]
    check_world(gw.world, gw.plan, gw.places)
    bad = dict(gw.places, **{"in-wall": (0.0, 5.0)})
    with pytest.raises(WorldGenerationError, match="in-wall"):
        check_world(gw.world, gw.plan, bad)
    # Close the lobby's opening onto the corridor: the lobby is cut off from everything else.
    x, y = gw.places["lobby"]
    data = gw.world.data.copy()
    r, c = gw.world.geometry.world_to_cell([x, 6.0])
    data[r - 2 : r + 2, c - 60 : c + 60] = 100
    with pytest.raises(WorldGenerationError, match="not reachable"):
        check_world(gw.world.with_data(data), gw.plan, gw.places)
    plan = gw.plan.data.copy()
    plan[gw.world.free] = 100
    with pytest.raises(WorldGenerationError, match="plan"):
        check_world(gw.world, gw.plan.with_data(plan), gw.places)
