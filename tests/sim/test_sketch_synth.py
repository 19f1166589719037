"""Synthetic sketches: the exact warp, the quality ranges, the drawn topology, the scenario files."""

from __future__ import annotations

import json
import math
from functools import cache
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage as ndi

from toponav.core.errors import ConfigError
from toponav.core.se2 import wrap_angle as wrap
from toponav.eval.scenario import load_scenario
from toponav.io.ros_map import load_ros_map, save_ros_map
from toponav.maps.grid import OccupancyGrid
from toponav.sim.sketch_synth import (
    QUALITIES,
    Sketch,
    SketchWarp,
    synthesize_sketch,
    wall_mask,
    write_sketch_scenario,
)

RES = 0.05
MARGIN = 0.5
RANGES = {"good": (0.85, 1.15), "fair": (0.7, 1.35), "poor": (0.6, 1.6)}
MAX_ROT_DEG = {"good": 3.0, "fair": 6.0, "poor": 10.0}

# Room centres of the test building [m, world]; D is a closet without a door.
PLACES = {"A": (2.0, 4.0), "B": (8.0, 2.5), "C": (6.0, 6.5), "D": (9.75, 6.5)}
CONNECTED = ("A", "B", "C")
PILLAR = (2.0, 6.5)


def _k(v: float) -> int:
    return int(math.floor((v + MARGIN) / RES + 1e-9))


def _building(pillar: bool = True) -> OccupancyGrid:
    """A 12 x 8 m building: room A (x < 4), B (south-east) and C (north-east) joined by 0.9 m doors,
    a closed closet D inside C (at least 0.7 m from other walls), a 0.4 m pillar in A; 0.25 m
    outer walls, 0.15 m inner walls; unknown outside."""
    rows, cols = _k(8.0 + MARGIN), _k(12.0 + MARGIN)
    occ = np.zeros((rows, cols), dtype=bool)

    def h(y, x0, x1, t):
        r = _k(y) - t // 2
        occ[r : r + t, _k(x0) - t // 2 : _k(x1) - t // 2 + t] = True

    def v(x, y0, y1, t):
        c = _k(x) - t // 2
        occ[_k(y0) - t // 2 : _k(y1) - t // 2 + t, c : c + t] = True

    h(0.0, 0.0, 12.0, 5)
    h(8.0, 0.0, 12.0, 5)
    v(0.0, 0.0, 8.0, 5)
    v(12.0, 0.0, 8.0, 5)
    v(4.0, 0.0, 8.0, 3)
    h(5.0, 4.0, 12.0, 3)
    for box in [(8.5, 5.9, 11.0, 7.1)]:
        x0, y0, x1, y1 = box
        h(y0, x0, x1, 3)
        h(y1, x0, x1, 3)
        v(x0, y0, y1, 3)
        v(x1, y0, y1, 3)
    occ[_k(3.5) : _k(4.4), _k(3.8) : _k(4.2)] = False  # door A-B in the wall x = 4
    occ[_k(4.8) : _k(5.2), _k(5.5) : _k(6.4)] = False  # door B-C in the wall y = 5
    if pillar:
        occ[_k(PILLAR[1] - 0.2) : _k(PILLAR[1] + 0.2), _k(PILLAR[0] - 0.2) : _k(PILLAR[0] + 0.2)] = True
    outside = np.ones_like(occ)
    outside[_k(0.0) : _k(8.0) + 1, _k(0.0) : _k(12.0) + 1] = False
    return OccupancyGrid.from_masks(occ, RES, (-MARGIN, -MARGIN, 0.0), unknown=outside & ~occ)


WORLD = _building()


@cache
def _sketch(quality: str, seed: int) -> Sketch:
    return synthesize_sketch(WORLD, quality, seed)


def _inside_components(grid: OccupancyGrid) -> tuple[np.ndarray, int]:
    """4-connected components of the free cells (the outside is unknown, so not among them)."""
    return ndi.label(grid.free)


def _fd_jacobian(warp: SketchWarp, p: np.ndarray, h: float = 1e-6) -> np.ndarray:
    j = np.empty((p.shape[0], 2, 2))
    for k in range(2):
        d = np.zeros(2)
        d[k] = h
        j[:, :, k] = (warp.world_to_sketch(p + d) - warp.world_to_sketch(p - d)) / (2 * h)
    return j


def _steep_warp() -> SketchWarp:
    # Bends near the allowed coupling, so that the inverse needs its fixed-point iterations.
    return SketchWarp(
        world_origin=(-1.0, 2.0),
        rotation=0.15,
        offset=(0.7, 0.4),
        x_knots=(3.0, 7.5),
        x_slopes=(0.6, 1.6, 0.9),
        y_knots=(4.0,),
        y_slopes=(1.4, 0.65),
        bend_x=(0.5, 10.0, 0.3),
        bend_y=(0.4, 12.0, 1.1),
    )


# --------------------------------------------------------------------------- the warp


@pytest.mark.parametrize("quality", QUALITIES)
def test_warp_round_trip_is_exact(quality):
    rng = np.random.default_rng(1)
    for seed in (0, 1):
        warp = _sketch(quality, seed).warp
        p = rng.uniform([-3.0, -3.0], [15.0, 11.0], size=(500, 2))
        assert np.max(np.abs(warp.sketch_to_world(warp.world_to_sketch(p)) - p)) < 1e-9
        s = rng.uniform(-2.0, 20.0, size=(500, 2))
        assert np.max(np.abs(warp.world_to_sketch(warp.sketch_to_world(s)) - s)) < 1e-9
        one = warp.world_to_sketch(p[0])
        assert one.shape == (2,)
        np.testing.assert_array_equal(one, warp.world_to_sketch(p[:1])[0])


def test_steep_warp_round_trip_and_inverse_really_iterates():
    warp = _steep_warp()
    p = np.random.default_rng(2).uniform(-5.0, 15.0, size=(2000, 2))
    s = warp.world_to_sketch(p)
    assert np.max(np.abs(warp.sketch_to_world(s) - p)) < 1e-9
    # the bends are not negligible: a single pass of the inverse would be centimetres off
    no_bend = SketchWarp(**{**warp.to_dict(), "bend_x": (0.0, 1.0, 0.0), "bend_y": (0.0, 1.0, 0.0)})
    assert np.max(np.abs(no_bend.sketch_to_world(s) - p)) > 0.05


@pytest.mark.parametrize("make", [lambda: _sketch("poor", 3).warp, _steep_warp])
def test_local_scale_is_the_jacobian_along_the_rotated_axes(make):
    warp = make()
    rng = np.random.default_rng(3)
    p = rng.uniform([0.0, 0.0], [12.0, 8.0], size=(300, 2))
    kx = np.asarray(warp.x_knots) + warp.world_origin[0]
    ky = np.asarray(warp.y_knots) + warp.world_origin[1]
    away = (np.min(np.abs(p[:, :1] - kx[None, :]), axis=1, initial=1.0) > 1e-3) & (
        np.min(np.abs(p[:, 1:] - ky[None, :]), axis=1, initial=1.0) > 1e-3
    )
    p = p[away]
    j_fd = _fd_jacobian(warp, p)
    np.testing.assert_allclose(warp.jacobian(p), j_fd, atol=1e-6)
    c, s = math.cos(warp.rotation), math.sin(warp.rotation)
    axis_a, axis_b = np.array([c, s]), np.array([-s, c])
    a = j_fd[:, :, 0] @ axis_a
    b = j_fd[:, :, 1] @ axis_b
    np.testing.assert_allclose(warp.local_scale(p), np.stack([a, b], axis=1), atol=1e-6)
    assert warp.local_scale(p[0]).shape == (2,)
    assert warp.jacobian(p[0]).shape == (2, 2)
    # a diffeomorphism: orientation kept everywhere
    assert np.all(np.linalg.det(warp.jacobian(p)) > 0)


def test_heading_follows_the_rotation():
    warp = _steep_warp()
    assert warp.heading_to_sketch(0.0) == pytest.approx(0.15)
    assert warp.heading_to_sketch(math.pi - 0.05) == pytest.approx(-math.pi + 0.1)
    np.testing.assert_allclose(warp.heading_to_sketch(np.array([0.0, 1.0])), [0.15, 1.15])
    # a step along a world axis goes along the rotated sketch axis: exactly without bends, within
    # the bends' small slope otherwise
    p = np.random.default_rng(4).uniform([0.0, 0.0], [12.0, 8.0], size=(50, 2))
    for quality, tol in (("good", 1e-6), ("poor", 0.1)):
        for seed in (0, 1):
            warp = _sketch(quality, seed).warp
            for k, theta in ((0, 0.0), (1, math.pi / 2)):
                d = warp.world_to_sketch(p + 1e-6 * np.eye(2)[k]) - warp.world_to_sketch(p)
                err = np.asarray(wrap(np.arctan2(d[:, 1], d[:, 0]) - warp.heading_to_sketch(theta)))
                assert np.max(np.abs(err)) < tol


def test_warp_dict_round_trip_is_exact_and_validated():
    for warp in (_steep_warp(), _sketch("fair", 4).warp):
        d = json.loads(json.dumps(warp.to_dict()))
        assert SketchWarp.from_dict(d) == warp
        assert SketchWarp.from_dict({**d, "quality": "fair", "seed": 3}) == warp
    d = _steep_warp().to_dict()
    with pytest.raises(ConfigError, match="x_slopes"):
        SketchWarp.from_dict({**d, "x_slopes": [1.0, -1.0, 1.0]})
    with pytest.raises(ConfigError, match="one more entry"):
        SketchWarp.from_dict({**d, "y_slopes": [1.0]})
    with pytest.raises(ConfigError, match="bijection"):
        SketchWarp.from_dict({**d, "bend_x": [3.0, 5.0, 0.0]})
    with pytest.raises(ConfigError, match="missing field 'rotation'"):
        SketchWarp.from_dict({k: v for k, v in d.items() if k != "rotation"})


# --------------------------------------------------------------------------- quality


@pytest.mark.parametrize("quality", QUALITIES)
def test_scales_rotation_and_regions_follow_the_quality(quality):
    lo, hi = RANGES[quality]
    for seed in range(4):
        warp = _sketch(quality, seed).warp
        jumps = []
        for knots, slopes, extent in ((warp.x_knots, warp.x_slopes, 12.25), (warp.y_knots, warp.y_slopes, 8.25)):
            assert 2 <= len(slopes) <= 5
            assert all(lo - 1e-12 <= s <= hi + 1e-12 for s in slopes)
            assert all(0.0 < k < extent for k in knots)
            jumps += [max(a, b) / min(a, b) for a, b in zip(slopes, slopes[1:], strict=False)]
        # one discontinuous change of scale between neighbouring regions
        assert max(jumps) >= math.sqrt(hi / lo) - 1e-9
        assert abs(math.degrees(warp.rotation)) <= MAX_ROT_DEG[quality]
        # mild bends: their slope stays a tenth of the scale factors of the axis they bend
        assert 2 * math.pi * warp.bend_x[0] / warp.bend_x[1] <= 0.1 * min(warp.x_slopes) + 1e-12
        assert 2 * math.pi * warp.bend_y[0] / warp.bend_y[1] <= 0.1 * min(warp.y_slopes) + 1e-12
        if quality == "good":
            assert warp.bend_x[0] == warp.bend_y[0] == 0.0


def test_poor_spreads_wider_than_good():
    def spread(w: SketchWarp) -> float:
        return max(abs(math.log(s)) for s in w.x_slopes + w.y_slopes)

    for seed in range(4):
        good, fair, poor = (_sketch(q, seed).warp for q in QUALITIES)
        assert spread(good) < spread(fair) < spread(poor)
        assert abs(good.rotation) < abs(poor.rotation)
        assert good.bend_x[0] < poor.bend_x[0]
        assert good.x_knots == poor.x_knots  # the same seed draws the same layout
    assert max(spread(_sketch("good", s).warp) for s in range(4)) <= math.log(1 / 0.85) + 1e-12
    assert min(spread(_sketch("poor", s).warp) for s in range(4)) >= math.log(1.6) / 2 - 1e-12


def test_same_seed_same_sketch_other_seed_other_sketch():
    a = synthesize_sketch(WORLD, "poor", 7)
    b = synthesize_sketch(WORLD, "poor", 7)
    np.testing.assert_array_equal(a.grid.data, b.grid.data)
    assert a.warp == b.warp
    c = synthesize_sketch(WORLD, "poor", 8)
    assert c.warp != a.warp
    assert (a.quality, a.seed) == ("poor", 7)


# --------------------------------------------------------------------------- the drawing


@pytest.mark.parametrize("quality", QUALITIES)
def test_rooms_stay_closed_and_doors_open(quality):
    walls = wall_mask(WORLD)
    lab_w, n_w = _inside_components(WORLD.with_data(np.where(walls, 100, np.where(WORLD.unknown, -1, 0))))
    assert n_w == 2  # the test building: A + B + C through doors, and the closet D
    for seed in (0, 1, 2):
        sk = _sketch(quality, seed)
        lab_s, n_s = _inside_components(sk.grid)
        assert n_s == n_w
        comp = {}
        for name, p in PLACES.items():
            q = sk.warp.world_to_sketch(np.array(p))
            r, c = sk.grid.geometry.world_to_cell(q)
            assert lab_s[r, c] > 0, f"{name} not on a free sketch cell"
            comp[name] = lab_s[r, c]
        assert comp["A"] == comp["B"] == comp["C"] != comp["D"]


@pytest.mark.parametrize("quality", ["good", "poor"])
def test_pen_width_is_fixed_and_outside_unknown(quality):
    for seed in (0, 1):
        sk = _sketch(quality, seed)
        g = sk.grid
        assert g.geometry.origin == (0.0, 0.0, 0.0)
        assert g.resolution == RES
        ink = g.occupied
        # a 3-cell pen: no ink cell farther than ~2 cells from paper, even where the sketch stretches
        # the 0.25 m (5-cell) outer walls by up to 1.6
        assert ndi.distance_transform_edt(ink).max() <= 2.3
        assert ink.sum() > 0.02 * ink.size
        assert g.unknown[0, 0] and g.unknown[-1, -1] and g.unknown[0, -1] and g.unknown[-1, 0]
        # every ink cell lies near a warped wall (nothing drawn where the world has no wall)
        rc = np.argwhere(ink)
        back = sk.warp.sketch_to_world(g.geometry.cell_to_world(rc))
        dist = ndi.distance_transform_edt(~wall_mask(WORLD), sampling=RES)
        cells = WORLD.geometry.world_to_cell(back)
        assert np.max(dist[cells[:, 0], cells[:, 1]]) < 0.3
        # the margin: the building's warped corners lie inside the paper
        corners = sk.warp.world_to_sketch(np.array([[-0.1, -0.1], [12.1, -0.1], [-0.1, 8.1], [12.1, 8.1]]))
        w, h = g.geometry.size
        assert np.all(corners > 0.3) and np.all(corners < [w - 0.3, h - 0.3])


def test_topology_check_catches_closed_doors_broken_walls_and_leaks():
    from toponav.sim import sketch_synth as ss

    sk = _sketch("fair", 0)
    geom = sk.grid.geometry
    walls = wall_mask(WORLD)
    topo = ss._world_topology(walls, WORLD.geometry, ndi.distance_transform_edt(~walls, sampling=RES))

    def redraw(ink):
        data = np.zeros(ink.shape, dtype=np.int8)
        data[ss._outside(~ink)] = -1
        data[ink] = 100
        return data

    def along(a, b, value):
        ink = np.array(sk.grid.occupied)
        pts = sk.warp.world_to_sketch(np.linspace(a, b, 200))
        rc = geom.world_to_cell(pts)
        for dr in (-2, -1, 0, 1, 2):
            for dc in (-2, -1, 0, 1, 2):
                ink[rc[:, 0] + dr, rc[:, 1] + dc] = value
        return redraw(ink)

    assert ss._topology_kept(redraw(sk.grid.occupied), geom, sk.warp, topo)
    assert not ss._topology_kept(along([4.0, 3.2], [4.0, 4.7], True), geom, sk.warp, topo)  # door A-B shut
    assert not ss._topology_kept(along([9.5, 5.9], [10.0, 5.9], False), geom, sk.warp, topo)  # closet open
    assert not ss._topology_kept(along([12.0, 2.0], [12.0, 2.6], False), geom, sk.warp, topo)  # outer wall open


def test_furniture_is_not_drawn():
    sk = _sketch("fair", 0)
    q = sk.warp.world_to_sketch(np.array(PILLAR))
    assert sk.grid.is_free(q[None, :])[0]
    plain = synthesize_sketch(WORLD, "fair", 0, walls=_building(pillar=False))
    np.testing.assert_array_equal(plain.grid.data, sk.grid.data)
    # a pillar large enough counts as a wall
    big = np.array(WORLD.occupied)
    big[_k(6.0) : _k(7.3), _k(1.4) : _k(2.7)] = True  # 1.3 x 1.3 m = 1.7 m^2
    sk_big = synthesize_sketch(WORLD.with_data(np.where(big, 100, WORLD.data)), "fair", 0)
    assert sk_big.grid.occupied[tuple(sk_big.grid.geometry.world_to_cell(q))]


def test_solid_blocks_are_drawn_filled():
    occ = np.array(WORLD.occupied)
    occ[_k(1.0) : _k(2.5), _k(1.0) : _k(2.5)] = True  # a 1.5 x 1.5 m solid column block in room A
    world = WORLD.with_data(np.where(occ, 100, WORLD.data))
    sk = synthesize_sketch(world, "poor", 0)
    q = sk.warp.world_to_sketch(np.array([1.75, 1.35]))  # off the block's skeleton (its diagonals)
    assert sk.grid.occupied[tuple(sk.grid.geometry.world_to_cell(q))]


def test_resolution_option():
    sk = synthesize_sketch(WORLD, "fair", 0, resolution=0.1)
    assert sk.grid.resolution == 0.1
    lab, n = _inside_components(sk.grid)
    assert n == 2


def test_bundled_world_keeps_its_topology():
    from toponav.sim.worlds.catalog import world_path

    folder = world_path("office-loop")
    folder = folder if folder.is_dir() else folder.parent
    world = load_ros_map(folder / "world.yaml")
    plan = load_ros_map(folder / "plan.yaml")
    sk = synthesize_sketch(world, "poor", 0, walls=plan)
    _, n_plan = _inside_components(plan)
    lab, n = _inside_components(sk.grid)
    assert n == n_plan
    # the world's free space inside the building maps into one sketch component, bar the ink
    rc = np.argwhere(world.free)[::97]
    s = sk.grid.geometry.world_to_cell(sk.warp.world_to_sketch(world.geometry.cell_to_world(rc)))
    labels = lab[s[:, 0], s[:, 1]]
    assert np.unique(labels[labels > 0]).size == 1
    assert np.mean(labels > 0) > 0.9


# --------------------------------------------------------------------------- bad input


def test_bad_input_is_one_line_config_error():
    with pytest.raises(ConfigError, match="quality") as e:
        synthesize_sketch(WORLD, "excellent")
    assert "\n" not in str(e.value)
    empty = OccupancyGrid.from_masks(np.zeros((40, 40), dtype=bool), RES)
    with pytest.raises(ConfigError, match="^world: no walls"):
        synthesize_sketch(empty)
    with pytest.raises(ConfigError, match="^walls: no walls"):
        synthesize_sketch(WORLD, walls=empty)
    with pytest.raises(ConfigError, match="resolution"):
        synthesize_sketch(WORLD, resolution=-1.0)
    # walls that enclose nothing (an open building)
    open_box = np.zeros((120, 120), dtype=bool)
    open_box[10:13, 10:110] = open_box[10:110, 10:13] = open_box[10:110, 107:110] = True  # a U, 5 m wide
    with pytest.raises(ConfigError, match="^world: the walls enclose no free space"):
        synthesize_sketch(OccupancyGrid.from_masks(open_box, RES))


# --------------------------------------------------------------------------- scenarios


@pytest.fixture
def world_yaml(tmp_path) -> Path:
    return save_ros_map(WORLD, tmp_path / "worlds" / "test" / "world.yaml")


def test_scenario_is_written_and_loads(tmp_path, world_yaml):
    sk = _sketch("poor", 1)
    out = tmp_path / "out" / "poor"
    extra = {
        "robot": {"radius": np.float64(0.2), "max_speed": 0.5},
        "limits": {"time_per_task_s": 120},
        "success_radius": 0.5,
        "world": {"map": "ignored.yaml"},
        "start": {"std": [0.1, 0.1, 0.05]},
    }
    path = write_sketch_scenario(
        out,
        sk,
        world_yaml=world_yaml,
        places=PLACES,
        start="A",
        tasks=["B", "C", "A"],
        method="metric",
        trials=3,
        extra=extra,
    )
    assert path == out / "scenario.yaml"
    doc = __import__("yaml").safe_load(path.read_text())
    assert doc["world"]["map"] == "../../worlds/test/world.yaml"
    assert doc["prior"] == {"kind": "sketch", "map": "sketch.yaml"}
    assert doc["name"] == "test-sketch-poor-s1"
    sc = load_scenario(path)
    np.testing.assert_array_equal(sc.prior.grid.data, sk.grid.data)
    np.testing.assert_array_equal(sc.world.data, WORLD.data)
    assert sc.prior.kind == "sketch"
    for name, p in PLACES.items():
        np.testing.assert_allclose(sc.places[name].world, p)
        np.testing.assert_allclose(sc.places[name].prior, sk.warp.world_to_sketch(np.array(p)), atol=1e-12)
    np.testing.assert_allclose(sc.start_world, [2.0, 4.0, 0.0])
    np.testing.assert_allclose(sc.start_hint.pose, [*sc.places["A"].prior, sk.warp.rotation], atol=1e-12)
    assert sc.start_hint.std == (0.1, 0.1, 0.05)
    assert sc.tasks == ("B", "C", "A") and sc.method == "metric" and tuple(sc.seeds) == (0, 1, 2)
    assert sc.robot.radius == 0.2 and sc.time_per_task_s == 120 and sc.success_radius == 0.5
    warp_doc = json.loads((out / "warp.json").read_text())
    assert SketchWarp.from_dict(warp_doc) == sk.warp
    assert (warp_doc["quality"], warp_doc["seed"], warp_doc["nudged"]) == ("poor", 1, [])


def test_start_pose_and_nudged_places(tmp_path, world_yaml):
    sk = _sketch("poor", 2)
    # a world cell just beside the wall x = 4 whose warped position lands on the ink
    free_w = WORLD.free
    near = None
    for y in np.arange(0.5, 3.4, 0.05):
        p = np.array([4.0 - 0.125, y])  # the free cell next to the 3-cell wall
        assert free_w[tuple(WORLD.geometry.world_to_cell(p))]
        if not sk.grid.is_free(sk.warp.world_to_sketch(p)[None, :])[0]:
            near = p
            break
    assert near is not None
    places = {**PLACES, "by-the-wall": tuple(near)}
    path = write_sketch_scenario(
        tmp_path / "s",
        sk,
        world_yaml=world_yaml,
        places=places,
        start=(8.0, 2.5, 3.0),
        tasks=["by-the-wall"],
        method="metric",
    )
    sc = load_scenario(path)
    prior = sc.places["by-the-wall"].prior
    assert sk.grid.is_free(prior[None, :])[0]
    assert np.linalg.norm(prior - sk.warp.world_to_sketch(near)) <= 1.0
    assert sk.warp.sketch_to_world(prior)[0] < 4.0  # still room A's side of the wall
    nudged = json.loads((tmp_path / "s" / "warp.json").read_text())["nudged"]
    assert [n["what"] for n in nudged] == ["places['by-the-wall']"]
    np.testing.assert_allclose(sc.start_world, [8.0, 2.5, 3.0])
    np.testing.assert_allclose(sc.start_hint.pose[:2], sk.warp.world_to_sketch(np.array([8.0, 2.5])))
    assert sc.start_hint.pose[2] == pytest.approx(sk.warp.heading_to_sketch(3.0))
    assert -math.pi <= sc.start_hint.pose[2] < math.pi


def test_scenario_bad_input(tmp_path, world_yaml):
    sk = _sketch("good", 0)

    def write(**kw):
        args = {"world_yaml": world_yaml, "places": PLACES, "start": "A", "tasks": ["B"], **kw}
        return write_sketch_scenario(tmp_path / "bad", sk, **args)

    for kw, pattern in [
        ({"places": {**PLACES, "far": (30.0, 2.0)}}, r"^places\['far'\]: .* not on a free cell"),
        ({"places": {**PLACES, "wall": (4.0, 1.0)}}, r"^places\['wall'\]"),
        ({"start": (-5.0, 1.0, 0.0)}, "^start: "),
        ({"start": "kitchen"}, "^start: unknown place 'kitchen'"),
        ({"tasks": ["B", "nowhere"]}, r"^tasks\[1\]: unknown place"),
        ({"world_yaml": tmp_path / "missing.yaml"}, "^world_yaml: "),
        ({"extra": {"robots": {}}}, "^extra: unknown scenario key"),
        ({"trials": 0}, "^trials"),
    ]:
        with pytest.raises(ConfigError, match=pattern) as e:
            write(**kw)
        assert "\n" not in str(e.value)
    assert not (tmp_path / "bad" / "scenario.yaml").exists()
