import math

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.types import Command, LidarSpec, RobotSpec
from toponav.maps.grid import OccupancyGrid
from toponav.sim.lidar import LidarSim
from toponav.sim.people import Crowd, CrowdedWorld, PeopleConfig
from toponav.sim.simulator import Simulator
from toponav.sim.world import World


def _hall(width=12.0, height=6.0, res=0.05) -> World:
    rows, cols = round(height / res), round(width / res)
    occ = np.zeros((rows, cols), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[: rows // 2, cols // 2 : cols // 2 + 3] = True  # a half wall across the middle
    return World(OccupancyGrid.from_masks(occ, res))


def test_config_is_validated():
    with pytest.raises(ConfigError):
        PeopleConfig(count=-1)
    with pytest.raises(ConfigError):
        PeopleConfig(count=2, speed=(1.0, 0.5))
    with pytest.raises(ConfigError):
        PeopleConfig(radius=0.0)


def test_people_walk_in_free_space_at_their_speed_and_deterministically():
    world = _hall()
    cfg = PeopleConfig(count=4, speed=(0.5, 1.0))
    a = Crowd(cfg, world, np.random.default_rng(3), (1.0, 1.0))
    b = Crowd(cfg, world, np.random.default_rng(3), (1.0, 1.0))
    assert np.all((a.speeds >= 0.5) & (a.speeds <= 1.0))
    prev = a.positions.copy()
    moved = 0.0
    for _ in range(300):
        a.step(0.1, (1.0, 1.0), 0.25)
        b.step(0.1, (1.0, 1.0), 0.25)
        step = np.hypot(*(a.positions - prev).T)
        # Never faster than its own speed (a corner cut by interpolation only shortens the step).
        assert np.all(step <= a.speeds * 0.1 + 1e-9)
        moved += float(step.sum())
        prev = a.positions.copy()
        assert np.all(world.clearance(a.positions) >= cfg.radius - 1e-9)
    assert np.array_equal(a.positions, b.positions)
    assert moved > 4 * 0.5 * 30 * 0.5  # they do walk (on average at least half their slowest speed)
    assert a.replans > 4  # and pick new goals


def test_people_never_walk_into_the_robot():
    world = _hall()
    cfg = PeopleConfig(count=6, speed=(0.8, 1.0))
    robot = np.array([3.0, 4.5])
    crowd = Crowd(cfg, world, np.random.default_rng(0), robot)
    keep = 0.25 + cfg.radius + cfg.yield_gap
    d0 = np.hypot(*(crowd.positions - robot).T)
    assert np.all(d0 >= cfg.keep_away)
    stood = 0
    for _ in range(600):
        crowd.step(0.1, robot, 0.25)
        d = np.hypot(*(crowd.positions - robot).T)
        assert np.all(d >= keep - 1e-9)
        stood += int(crowd.standing().sum())
    assert stood > 0  # somebody had to wait for the robot


def test_cast_hits_a_disc_at_the_right_range():
    world = _hall()
    crowd = Crowd(PeopleConfig(count=1), world, np.random.default_rng(0), (1.0, 1.0))
    crowd.place(0, (5.0, 4.5))
    r = crowd.cast((2.0, 4.5), np.array([0.0, math.pi, math.atan2(0.2, 3.0), math.pi / 2]), 10.0)
    assert r[0] == pytest.approx(3.0 - 0.25)
    assert math.isinf(r[1]) and math.isinf(r[3])
    # A grazing beam: the chord's near end.
    a = math.atan2(0.2, 3.0)
    d = np.array([math.cos(a), math.sin(a)])
    c = np.array([3.0, 0.0])
    b = d @ c
    assert r[2] == pytest.approx(b - math.sqrt(b * b - (c @ c - 0.25**2)))
    assert crowd.cast((5.1, 4.5), np.array([1.0]), 10.0)[0] == 0.0  # from inside a person


def test_the_lidar_sees_people_and_the_robot_cannot_drive_through_them():
    world = _hall()
    spec = RobotSpec(lidar=LidarSpec(beams=181, fov_deg=180.0, range_noise=0.0))
    sim = Simulator(world, spec, (2.0, 4.5, 0.0), np.random.default_rng(1), people=PeopleConfig(count=1))
    crowd = sim.crowd
    assert crowd is not None
    crowd.place(0, (5.0, 4.5))
    crowd.speeds[0] = 1e-9  # stands still
    scan = sim.observe().scan
    ahead = int(np.argmin(np.abs(scan.angles)))
    assert scan.ranges[ahead] == pytest.approx(2.75, abs=1e-6)
    bare = LidarSim(spec.lidar, world, np.random.default_rng(0))
    assert bare.true_ranges(np.array([2.0, 4.5, 0.0]))[ahead] > 5.0
    for _ in range(100):
        sim.step(Command(0.6, 0.0))
    assert sim.collision_count == 1
    assert math.hypot(*(sim.truth[:2] - crowd.positions[0])) >= 0.5 - 1e-9
    assert isinstance(sim.robot.world, CrowdedWorld)


def test_no_people_means_the_same_run_bit_for_bit():
    world = _hall()
    spec = RobotSpec()

    def run(people):
        sim = Simulator(world, spec, (2.0, 4.5, 0.0), np.random.default_rng(7), people=people)
        scans = []
        for k in range(40):
            scans.append(sim.observe().scan.ranges.copy())
            sim.step(Command(0.4, 0.3 * math.sin(k / 5)))
        return sim.trajectory, sim.odom, np.array(scans), sim.collision_count

    base = run(None)
    other = run(PeopleConfig(count=0))
    for x, y in zip(base, other, strict=True):
        assert np.array_equal(x, y, equal_nan=True)
    # With people, the robot's motion and odometry noise are the same streams; only the scans see them.
    crowded = run(PeopleConfig(count=3))
    assert crowded[3] == 0
    assert np.array_equal(base[0], crowded[0]) and np.array_equal(base[1], crowded[1])
    seen = np.nan_to_num(crowded[2]) < np.nan_to_num(base[2]) - 1e-6
    same = np.nan_to_num(crowded[2]) == np.nan_to_num(base[2])
    assert np.all(seen | same)


def test_scenario_world_people_block(tmp_path):
    from toponav.eval.scenario import load_scenario
    from toponav.io.ros_map import save_ros_map

    save_ros_map(_hall().grid, tmp_path / "w.yaml")
    doc = """name: p
world: {map: w.yaml, people: {count: 3, speed: [0.6, 0.9]}}
prior: {kind: grid, map: w.yaml}
places: {a: {prior: [2.0, 4.5], world: [2.0, 4.5]}, b: {prior: [10.0, 4.5], world: [10.0, 4.5]}}
start: {place: a}
tasks: [b]
"""
    (tmp_path / "s.yaml").write_text(doc)
    sc = load_scenario(tmp_path / "s.yaml")
    assert sc.people == PeopleConfig(count=3, speed=(0.6, 0.9))
    (tmp_path / "s2.yaml").write_text(doc.replace(", people: {count: 3, speed: [0.6, 0.9]}", ""))
    assert load_scenario(tmp_path / "s2.yaml").people is None
    from toponav.core.errors import ScenarioError

    (tmp_path / "s3.yaml").write_text(doc.replace("[0.6, 0.9]", "[0.9, 0.6]"))
    with pytest.raises(ScenarioError, match="world.people.speed"):
        load_scenario(tmp_path / "s3.yaml")


def test_a_person_the_robot_blocks_in_a_corridor_walks_away():
    # A 1.6 m wide, 20 m long corridor; the robot stands 10.4 m along it, a person 1.4 m west of it. Of
    # the goals at least min_trip (5 m) from the person, 60 % lie east, past the robot: a person who
    # replanned to one of them would stand on; one that replans away from the robot walks off west.
    res = 0.05
    rows, cols = round(1.6 / res), round(20.0 / res)
    occ = np.zeros((rows, cols), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    world = World(OccupancyGrid.from_masks(occ, res))
    robot = np.array([10.4, 0.8])
    cfg = PeopleConfig(count=1, speed=(1.0, 1.0))
    walked_off = 0
    for seed in range(8):
        crowd = Crowd(cfg, world, np.random.default_rng(seed), (1.0, 0.8))
        crowd.place(0, (9.0, 0.8))
        for _ in range(60):  # 6 s: the 3 s wait, then 3 s to walk away
            crowd.step(0.1, robot, 0.25)
        d = float(np.hypot(*(crowd.positions[0] - robot)))
        assert d >= 0.25 + cfg.radius + cfg.yield_gap - 1e-9
        walked_off += d > 2.5
    assert walked_off == 8
