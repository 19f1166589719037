"""Digests of the particle filters' state after fixed seeded runs (a refactor check).

Runs :class:`~toponav.localization.mcl.MonteCarloLocalizer` (each sensor model,
tracking and global start with recovery, a rotated map) and
:class:`~toponav.localization.scale_mcl.ScaleMCL` (plain, with scale jumps and
reversion) over a simulated drive, and prints a SHA-256 of the particles and
weights after each, plus the scan matcher's and global matcher's scores. Run
it on two trees (``PYTHONPATH=<tree>/src python benchmarks/filter_digest.py``)
on one machine: equal digests mean bit-identical filters.
"""

from __future__ import annotations

import hashlib
import sys

import numpy as np

from toponav.core.se2 import compose
from toponav.core.types import LaserScan
from toponav.localization.mcl import MCLConfig, MonteCarloLocalizer
from toponav.localization.scale_mcl import ScaleMCL, ScaleMCLConfig
from toponav.localization.scan_match import ScanMatcher
from toponav.maps.grid import OccupancyGrid
from toponav.maps.raycast import Raycaster

RES = 0.05
BEAMS = np.linspace(-np.pi, np.pi, 181)[:-1]


def _fill(occ, x0, x1, y0, y1):
    occ[int(round(y0 / RES)) : int(round(y1 / RES)), int(round(x0 / RES)) : int(round(x1 / RES))] = True


def world(yaw: float = 0.0, unknown: bool = False) -> OccupancyGrid:
    occ = np.zeros((int(6.0 / RES), int(8.0 / RES)), dtype=bool)
    w = 0.1
    for box in ((0, 8, 0, w), (0, 8, 6 - w, 6), (0, w, 0, 6), (8 - w, 8, 0, 6), (5.0, 5.1, 0, 2.0), (5.0, 5.1, 3.0, 6),
                (0, 2.5, 3.8, 3.9), (3.3, 3.9, 0.9, 1.4), (6.4, 6.7, 4.3, 4.6)):  # fmt: skip
        _fill(occ, *box)
    unk = np.zeros_like(occ)
    if unknown:
        _fill(unk, 5.8, 7.9, 0.1, 1.5)
    origin = (0.3, -0.2, yaw) if yaw else (0.0, 0.0, 0.0)
    return OccupancyGrid.from_masks(occ, RES, origin, unknown=unk if unknown else None)


def drive(grid: OccupancyGrid, n: int = 60, seed: int = 1, at_min: bool = False):
    rng = np.random.default_rng(seed)
    caster = Raycaster(grid, grid.occupied)
    g = grid.geometry
    pose = compose(np.asarray(g.origin), np.array([1.0, 1.0, 0.3]))
    odom = np.zeros(3)
    out = []
    for k in range(n):
        r = caster.cast_poses(pose, BEAMS, 8.0)
        hit = r < 8.0
        r = np.where(hit, np.maximum(r + rng.normal(0.0, 0.02, r.shape), 0.06), r)
        if at_min:
            r[k % 7] = 0.05  # a reading at range_min
        r[(k * 3) % 11] = np.nan
        out.append((odom.copy(), LaserScan(ranges=r, angles=BEAMS.copy(), range_min=0.05, range_max=8.0), pose.copy()))
        step = np.array([0.12, 0.0, 0.06 if k % 20 < 10 else -0.05])
        pose = compose(pose, step)
        odom = compose(odom, step + rng.normal(0.0, [0.005, 0.003, 0.003]))
    return out


def digest(*arrays) -> str:
    h = hashlib.sha256()
    for a in arrays:
        h.update(np.ascontiguousarray(np.asarray(a, dtype=np.float64)).tobytes())
    return h.hexdigest()[:16]


def run_mcl(grid, data, cfg, start, global_start=False):
    mcl = MonteCarloLocalizer(grid, cfg, np.random.default_rng(7))
    if global_start:
        mcl.init_global(4000)
    else:
        mcl.init_pose(start, [0.3, 0.3, 0.1])
    for odom, scan, _ in data:
        mcl.update(odom, scan)
    mcl.resize(500)
    return digest(mcl.particles, mcl.weights, mcl.estimate(), [mcl.n_resamples, mcl.n_updates, mcl.n_injected])


def run_scale(grid, data, cfg, start):
    f = ScaleMCL(grid, cfg, np.random.default_rng(9), direction=0.1)
    f.init_pose(start, [0.2, 0.2, 0.05], scan=data[0][1])
    for odom, scan, _ in data:
        f.update(odom, scan)
    return digest(f.particles, f.weights, f.estimate(), [f.n_resamples, f.n_updates])


def main() -> None:
    rows = []
    for yaw in (0.0, 0.4):
        for unknown in (False, True):
            grid = world(yaw, unknown)
            data = drive(grid)
            start = data[0][2]
            tag = f"yaw={yaw} unknown={unknown}"
            models = ["likelihood_field"] + (["likelihood_field_product"] if yaw == 0.0 else [])
            for model in models:
                cfg = MCLConfig(particles=800, sensor_model=model, update_min_d=0.1, update_min_a=0.05)
                rows.append((f"mcl {model} track {tag}", run_mcl(grid, data, cfg, start)))
                cfg = MCLConfig(particles=800, sensor_model=model, floor=True)
                rows.append((f"mcl {model} global {tag}", run_mcl(grid, data, cfg, start, True)))
            jumps = ScaleMCLConfig(particles=600, scale_jump_rate=0.2, scale_reversion=0.1)
            for name, cfg in (("plain", ScaleMCLConfig(particles=600)), ("jumps", jumps)):
                rows.append((f"scale {name} {tag}", run_scale(grid, data, cfg, start)))
            sm = ScanMatcher(grid)
            pts = data[5][1].points_base()
            poses = np.array([compose(data[5][2], [dx, dy, dt]) for dx in (-0.1, 0, 0.1) for dy in (-0.1, 0.1)
                              for dt in (-0.05, 0.0, 0.05)])  # fmt: skip
            rows.append((f"scan_match score {tag}", digest(sm.score(poses, pts))))
            m = sm.match(compose(data[5][2], [0.1, -0.05, 0.03]), pts)
            rows.append((f"scan_match match {tag}", digest(m.pose, [m.gain, m.inlier_fraction])))
    # Readings exactly at range_min (the sensor clipped them there).
    grid = world()
    data = drive(grid, at_min=True)
    start = data[0][2]
    rows.append(("mcl likelihood_field track range_min readings", run_mcl(grid, data, MCLConfig(particles=800), start)))
    rows.append(("scale plain range_min readings", run_scale(grid, data, ScaleMCLConfig(particles=600), start)))
    for name, d in rows:
        print(f"{d}  {name}")
    sys.stdout.flush()


if __name__ == "__main__":
    main()
