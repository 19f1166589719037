"""Simulation step rate: one robot in real-time factors, a fleet, and a few robots against ir-sim.

The robot is a 0.25 m disc with a 683-beam lidar (240 degrees, 5.6 m: a
Hokuyo URG-04LX) on the office map, stepped at dt = 0.1 s with a scan every
step, driving arcs. A step is ``observe()`` (the scan) plus ``step(cmd)``
(motion, collision check, odometry). For the fleet, every robot is a
:class:`~toponav.sim.simulator.Simulator` in one shared
:class:`~toponav.sim.world.World`; toponav's robots do not see one another.
The row against ir-sim does the same work on both sides: ir-sim gets the
same map as an obstacle image at the same 0.05 m cells, the same lidar and
the same robot starts, its robots are ``unobstructed`` (no lidar sees them,
they stop only at the map, as toponav's), and it steps with ``env.step``
over at least 100 steps (its world-building time is not counted). ir-sim
intersects every beam with the map's segments in Python (about 0.3 s per
robot and step), so that row runs a few robots on a 400 x 400 office.
"""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
import time
from collections.abc import Callable

import numpy as np

from toponav.core.types import Command, LidarSpec, RobotSpec
from toponav.eval.perf._harness import Profile, Result, absolute, compare, optional_import, peer_failed, threads
from toponav.eval.perf.maps import office_grid
from toponav.maps.grid import OccupancyGrid
from toponav.sim.simulator import Simulator
from toponav.sim.world import World

DT = 0.1
LIDAR = LidarSpec(beams=683, fov_deg=240.0, max_range=5.6, min_range=0.02)
RADIUS = 0.25


def _starts(world: World, k: int, rng: np.random.Generator) -> np.ndarray:
    free = world.free_space(RADIUS + 0.3)
    fr, fc = np.nonzero(free)
    i = rng.choice(fr.size, size=k, replace=False)
    xy = world.grid.geometry.cell_to_world(np.column_stack([fr[i], fc[i]]))
    return np.column_stack([xy, rng.uniform(-np.pi, np.pi, k)])


def _command(k: int, j: int) -> Command:
    return Command(0.4, 0.5 * np.sin(0.05 * k + j))


def _irsim_env(irsim, grid: OccupancyGrid, starts: np.ndarray, folder: str):
    import yaml
    from PIL import Image

    # ir-sim reads the image with row 0 at the top: flip the grid's rows (row 0 at the origin).
    img = np.where(grid.blocked, 0, 255).astype(np.uint8)[::-1]
    Image.fromarray(img).save(os.path.join(folder, "map.png"))
    w, h = grid.geometry.size
    cfg = {
        "world": {
            "height": float(h),
            "width": float(w),
            "step_time": DT,
            "sample_time": DT,
            "offset": [0.0, 0.0],
            "collision_mode": "stop",
            "control_mode": "auto",
            "obstacle_map": os.path.join(folder, "map.png"),
            "mdownsample": 1,
        },
        "robot": [
            {
                "kinematics": {"name": "diff"},
                "shape": {"name": "circle", "radius": RADIUS},
                "state": [float(p[0]), float(p[1]), float(p[2]), 0.0],
                "goal": [float(p[0]) + 1.0, float(p[1]), 0.0],
                "vel_max": [1.0, 1.5],
                # Seen by no lidar and stopping only at the map, as toponav's robots.
                "unobstructed": True,
                "sensors": [
                    {
                        "type": "lidar2d",
                        "range_min": LIDAR.min_range,
                        "range_max": LIDAR.max_range,
                        "angle_range": float(np.deg2rad(LIDAR.fov_deg)),
                        "number": LIDAR.beams,
                        "noise": False,
                    }
                ],
            }
            for p in starts
        ],
    }
    path = os.path.join(folder, "world.yaml")
    with open(path, "w") as f:
        yaml.safe_dump(cfg, f)
    return irsim.make(path, display=False, log_level="ERROR")


def _import_irsim():
    """ir-sim, imported quietly (it prints each matplotlib backend it cannot open), or None."""
    with contextlib.redirect_stdout(io.StringIO()):
        return optional_import("irsim")


def _irsim_rate(grid: OccupancyGrid, starts: np.ndarray, steps: int) -> float:
    irsim = _import_irsim()
    if irsim is None:
        raise ModuleNotFoundError("irsim")
    with tempfile.TemporaryDirectory() as d:
        with contextlib.redirect_stdout(io.StringIO()):
            env = _irsim_env(irsim, grid, starts, d)
        try:
            acts = [np.array([[_command(0, j).v], [_command(0, j).w]]) for j in range(len(starts))]
            env.step(acts)
            t0 = time.perf_counter()
            for k in range(steps):
                acts = [np.array([[_command(k, j).v], [_command(k, j).w]]) for j in range(len(starts))]
                env.step(acts)
            return steps / (time.perf_counter() - t0)
        finally:
            try:
                env.end(0)
            except Exception:  # closing its figure is cosmetic
                pass


def _fleet_rate(world: World, spec: RobotSpec, starts: np.ndarray, steps: int) -> float:
    """Steps per second of a fleet of robots in one world, each a scan and a motion step per step."""
    with threads(1):
        fleet = [Simulator(world, spec, p, np.random.default_rng(100 + j), dt=DT) for j, p in enumerate(starts)]
        for s in fleet:
            s.observe()
        t0 = time.perf_counter()
        for k in range(steps):
            for j, s in enumerate(fleet):
                s.observe()
                s.step(_command(k, j))
        return steps / (time.perf_counter() - t0)


def run(profile: Profile, progress: Callable[[str], None] = lambda s: None) -> list[Result]:
    grid = office_grid(profile.sim_map_size, seed=2)
    world = World(grid)
    _ = world.raycaster
    spec = RobotSpec(radius=RADIUS, lidar=LIDAR)
    rng = np.random.default_rng(4)
    map_name = f"{grid.shape[0]}x{grid.shape[1]} office"
    out: list[Result] = []
    progress("sim: one robot")
    with threads(1):
        start = _starts(world, 1, rng)[0]
        sim = Simulator(world, spec, start, np.random.default_rng(5), dt=DT)
        for k in range(5):
            sim.observe()
            sim.step(_command(k, 0))
        t0 = time.perf_counter()
        for k in range(profile.sim_steps):
            sim.observe()
            sim.step(_command(k, 0))
        wall = time.perf_counter() - t0
    rtf = profile.sim_steps * DT / wall
    out.append(
        absolute(
            f"simulation, 1 robot, {LIDAR.beams}-beam lidar, dt {DT:g} s, {map_name}, 1 thread",
            "x real time",
            rtf,
            ">= 300x real time",
            rtf >= 300.0,
            note=f"{wall / profile.sim_steps * 1e6:.0f} us per step",
        )
    )
    k_fleet = profile.fleet
    progress(f"sim: {k_fleet} robots")
    starts = _starts(world, k_fleet, rng)
    ours = _fleet_rate(world, spec, starts, profile.fleet_steps)
    out.append(
        Result(
            f"simulation, {k_fleet} robots, {LIDAR.beams}-beam lidars, {map_name}, 1 thread",
            "steps/s",
            ours,
            note=f"{ours * k_fleet * DT:.0f}x real time over all robots",
        )
    )
    # Against ir-sim, the same work on both sides: a smaller map (ir-sim's world build on the big one
    # takes a minute), robots that see and stop at the map only, >= 100 timed steps.
    small = office_grid(profile.irsim_map_size, seed=2)
    small_world = World(small)
    k_ir = profile.irsim_robots
    small_starts = _starts(small_world, k_ir, np.random.default_rng(6))
    ours_small = _fleet_rate(small_world, spec, small_starts, max(profile.irsim_steps, 100))
    peer = _import_irsim()
    rate = None
    note = ""
    if peer is not None:
        progress(f"sim: ir-sim, {k_ir} robots, {profile.irsim_steps} steps")
        try:
            rate = _irsim_rate(small, small_starts, profile.irsim_steps)
            note = (
                f"ir-sim timed over {profile.irsim_steps} steps; on both sides the robots see and collide with "
                "the map only (ir-sim: unobstructed robots), 0.05 m cells"
            )
        except Exception as exc:
            note = peer_failed(exc)
    out.append(
        compare(
            f"simulation, {k_ir} robot{'s' if k_ir > 1 else ''}, {LIDAR.beams}-beam lidars,"
            f" {small.shape[0]}x{small.shape[1]} office, 1 thread",
            "steps/s",
            ours_small,
            "ir-sim",
            rate,
            higher_is_better=True,
            min_speedup=2.0 if profile.irsim_steps >= 100 else None,
            goal=">= 2x ir-sim" if profile.irsim_steps >= 100 else None,
            note=note if profile.irsim_steps >= 100 else f"{note}; no goal under 100 steps",
        )
    )
    return out
