import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.maps.grid import OccupancyGrid
from toponav.sim.perturb import PerturbConfig, PlanToWorld, perturb_plan

RES = 0.05


def _plan() -> tuple[OccupancyGrid, dict, list]:
    """20 x 10 m: a corridor (y 4..6) between two rows of four rooms, a 1 m door from each room."""
    rows, cols = round(10 / RES), round(20 / RES)
    occ = np.zeros((rows, cols), dtype=bool)
    t = 3

    def k(v):
        return int(round(v / RES))

    occ[:t, :] = occ[-t:, :] = occ[:, :t] = occ[:, -t:] = True
    for y in (4.0, 6.0):
        occ[k(y) - 1 : k(y) + 2, :] = True
    for x in (5.0, 10.0, 15.0):
        occ[:, k(x) - 1 : k(x) + 2] = True
        occ[k(4.0) + 2 : k(6.0) - 1, k(x) - 1 : k(x) + 2] = False  # the corridor stays open
    doors = []
    for i in range(4):
        xc = 2.5 + 5.0 * i
        for y in (4.0, 6.0):
            occ[k(y) - 1 : k(y) + 2, k(xc - 0.5) : k(xc + 0.5)] = False
            doors.append((xc, y, 1.0))
    places = {"west": (1.5, 5.0), "room": (7.5, 8.0), "east": (18.5, 5.0), "south": (12.5, 2.0)}
    return OccupancyGrid.from_masks(occ, RES), places, doors


ROUTE = [["west", "room", "east"]]


def _perturb(seed=0, **kw):
    plan, places, doors = _plan()
    return plan, perturb_plan(plan, places, ROUTE, np.random.default_rng(seed), PerturbConfig(**kw), doors=doors)


def test_config_is_validated():
    with pytest.raises(ConfigError):
        PerturbConfig(wall_shift=(0.5, 0.2))
    with pytest.raises(ConfigError):
        PerturbConfig(scale_error=0.7)
    with pytest.raises(ConfigError):
        PerturbConfig(shifted_walls=-1)


def test_same_seed_same_world_and_another_seed_another():
    _, a = _perturb(3)
    _, b = _perturb(3)
    _, c = _perturb(4)
    assert np.array_equal(a.world.data, b.world.data) and a.summary() == b.summary()
    assert not (a.world.data.shape == c.world.data.shape and np.array_equal(a.world.data, c.world.data))


def test_scale_error_and_transform():
    plan, pw = _perturb(0)
    s = pw.transform.scale
    assert s == pytest.approx(1.01) or s == pytest.approx(0.99)
    tf = pw.transform
    p = np.array([[3.0, 4.0], [17.0, 9.0]])
    assert np.allclose(tf.point(p), s * p)
    assert np.allclose(tf.inverse_point(tf.point(p)), p)
    assert np.allclose(PlanToWorld(2.0, np.pi / 2, (1.0, 0.0)).pose([1.0, 0.0, 0.0]), [1.0, 2.0, np.pi / 2])
    # The far outer wall moves by about 1 % of the building: 0.2 m at x = 20 m.
    ys = np.arange(0.5, 9.5, 0.25)
    xs = np.arange(15.0, 21.0, RES / 2)
    occ_x = []
    for y in ys:
        pts = np.stack([xs, np.full_like(xs, y)], -1)
        rc = pw.world.geometry.world_to_cell(pts)
        ok = pw.world.geometry.contains(rc)
        hit = np.zeros(len(xs), bool)
        hit[ok] = pw.world.blocked[rc[ok, 0], rc[ok, 1]]
        occ_x.append(xs[np.argmax(hit & (xs > 19.0))])
    assert np.median(occ_x) == pytest.approx((20.0 - 3 * RES) * s, abs=2 * RES)
    for name, xy in pw.places.items():
        assert np.allclose(xy, s * np.asarray(_plan()[1][name]))


def test_walls_move_by_the_configured_amount_and_routes_stay_open():
    plan, pw = _perturb(1, shifted_walls=3)
    assert 1 <= len(pw.shifted_walls) <= 3
    for w in pw.shifted_walls:
        assert 0.2 - RES / 2 <= abs(w["offset"]) <= 0.5 + RES / 2
        # Along the drawn wall the world is free now (but where crossing walls were extended), the moved one solid.
        a, b = np.array(w["start"]), np.array(w["end"])
        f = np.linspace(0.1, 0.9, 17)[:, None]
        line = a + f * (b - a)
        line[:, 1 if w["axis"] == "x" else 0] = (a + b)[1 if w["axis"] == "x" else 0] / 2
        shift = np.array([0.0, w["offset"]]) if w["axis"] == "x" else np.array([w["offset"], 0.0])
        geo = pw.world.geometry
        old = geo.world_to_cell(pw.transform.point(line))
        new = geo.world_to_cell(pw.transform.point(line + shift))
        assert pw.world.free[old[:, 0], old[:, 1]].mean() >= 0.6
        assert pw.world.occupied[new[:, 0], new[:, 1]].all()
    # perturb_plan checked the legs; the route places keep their clearance.
    from toponav.sim.world import World

    world = World(pw.world)
    for xy in pw.places.values():
        assert world.clearance(xy) >= 0.25


def test_one_door_is_closed_off_the_route():
    plan, pw = _perturb(2, shifted_walls=0, furniture_items=0, cubicle_clusters=0)
    d = pw.closed_door
    assert d is not None
    assert d["distance_to_route"] >= 0.5
    geo = pw.world.geometry
    c = geo.world_to_cell(pw.transform.point(np.array([d["x"], d["y"]])))
    assert pw.world.occupied[c[0], c[1]]
    pc = plan.geometry.world_to_cell(np.array([d["x"], d["y"]]))
    assert plan.free[pc[0], pc[1]]
    # Not the door of the route's room (its door is at x 7.5, y 6).
    assert not (abs(d["x"] - 7.5) < 0.6 and abs(d["y"] - 6.0) < 0.6)
    _, none = _perturb(2, close_door=False)
    assert none.closed_door is None


def test_furniture_is_added_away_from_the_route():
    plan, pw = _perturb(5, shifted_walls=0, close_door=False, furniture_items=25, cubicle_clusters=2)
    assert pw.furniture > 0 and pw.added.sum() > 0
    assert not (pw.added & ~plan.free).any()
    pts = np.concatenate(pw.legs)
    added_xy = plan.geometry.cell_to_world(np.argwhere(pw.added))
    d = np.min(np.hypot(*(added_xy[:, None, :] - pts[None, ::10, :]).transpose(2, 0, 1)), axis=1)
    assert d.min() >= 0.8 + 0.25 - 10 * RES  # keep_clear + robot radius, give or take the path sampling


def test_given_clutter_is_added_as_is():
    plan, places, doors = _plan()
    clutter = np.zeros(plan.shape, bool)
    clutter[20:30, 300:310] = True  # a box in the south-east room
    pw = perturb_plan(
        plan, places, ROUTE, np.random.default_rng(0), PerturbConfig(shifted_walls=0), clutter=clutter, doors=doors
    )
    assert np.array_equal(pw.added, clutter & plan.free)
    assert pw.furniture == 0


def test_bad_input_is_one_clear_error():
    plan, places, doors = _plan()
    with pytest.raises(ConfigError, match="nowhere"):
        perturb_plan(plan, places, [["west", "nowhere"]], np.random.default_rng(0), doors=doors)
    walled = plan.data.copy()
    walled[:, 195:205] = 100  # a wall across the corridor cuts the building in two
    cut = OccupancyGrid(walled, plan.geometry)
    with pytest.raises(ConfigError, match="no path"):
        perturb_plan(cut, places, [["west", "east"]], np.random.default_rng(0), doors=doors)
