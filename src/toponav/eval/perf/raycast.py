"""Raycast throughput against range_libc (its Bresenham and CDDT methods).

Two ray sets per map, each ``profile.rays`` rays of at most
``profile.max_range_cells`` cells: *random* rays (origins uniform over the
free cells, headings uniform) and *particle* rays (origins clustered around
ten poses as a particle cloud is, each origin a fan of 100 beams over 270
degrees). range_libc works in cells on the same solid mask; toponav's
figures are :class:`~toponav.maps.raycast.Raycaster` (exact traversal)
through its public wrapper (metres in, metres out), and each note gives how
far range_libc's ranges are from the exact ones. Both sides build their
tables once per map, outside the timed casts: toponav's bit-packed line
tables in ``Raycaster(grid)``, range_libc's CDDT table in ``PyCDDTCast``;
the CDDT rows' notes give both build times. range_libc is single-threaded.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from toponav.eval.perf._harness import Profile, Result, all_threads, compare, median_time, optional_import, threads
from toponav.eval.perf.maps import corridor_grid, office_grid
from toponav.maps.grid import OccupancyGrid
from toponav.maps.raycast import Raycaster

CDDT_THETA_DISCRETIZATION = 112
"""Angular bins of range_libc's CDDT (the value of the MIT racecar particle filter)."""
PARTICLE_BEAMS = 100


def _random_rays(grid: OccupancyGrid, n: int, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
    fr, fc = np.nonzero(grid.free)
    i = rng.integers(0, fr.size, n)
    xy = np.column_stack([fc[i] + rng.random(n), fr[i] + rng.random(n)])  # cells
    return xy, rng.uniform(-np.pi, np.pi, n)


def _particle_poses(grid: OccupancyGrid, n: int, rng: np.random.Generator) -> np.ndarray:
    """``(n, 3)`` poses (cells, rad) in ten Gaussian clusters (sigma 10 cells, 0.2 rad) on free cells."""
    free = grid.free
    fr, fc = np.nonzero(free)
    centres = rng.integers(0, fr.size, 10)
    out = np.empty((n, 3))
    k = 0
    while k < n:
        m = n - k
        c = centres[rng.integers(0, 10, m)]
        x = fc[c] + 0.5 + rng.normal(0.0, 10.0, m)
        y = fr[c] + 0.5 + rng.normal(0.0, 10.0, m)
        ok = (x >= 0) & (y >= 0) & (x < grid.shape[1]) & (y < grid.shape[0])
        ok[ok] = free[y[ok].astype(np.int64), x[ok].astype(np.int64)]
        j = int(ok.sum())
        out[k : k + j, 0] = x[ok]
        out[k : k + j, 1] = y[ok]
        out[k : k + j, 2] = rng.uniform(-np.pi, np.pi, 10)[rng.integers(0, 10, j)] + rng.normal(0.0, 0.2, j)
        k += j
    return out


def _rate(n: int, seconds: float) -> float:
    return n / seconds / 1e6


def run(profile: Profile, progress: Callable[[str], None] = lambda s: None) -> list[Result]:
    rl = optional_import("range_libc")
    out: list[Result] = []
    maps = (
        (f"{profile.office_size}x{profile.office_size} office", office_grid(profile.office_size, seed=1)),
        (f"{profile.corridor_size}x{profile.corridor_size} corridors", corridor_grid(profile.corridor_size, seed=1)),
    )
    n_all = all_threads()
    for map_name, grid in maps:
        res = grid.resolution
        max_t = float(profile.max_range_cells)
        max_r = max_t * res
        rng = np.random.default_rng(7)
        t0 = time.perf_counter()
        rc = Raycaster(grid)
        build_ms = (time.perf_counter() - t0) * 1e3
        build_note = f"; table build: toponav {build_ms:.0f} ms"
        omap = bres = cddt = None
        peer_note = ""
        if rl is not None:
            progress(f"raycast: range_libc maps for {map_name}")
            try:
                omap = rl.PyOMap(np.ascontiguousarray(grid.blocked))
                bres = rl.PyBresenhamsLine(omap, max_t)
                t0 = time.perf_counter()
                cddt = rl.PyCDDTCast(omap, max_t, CDDT_THETA_DISCRETIZATION)
                build_note += f", CDDT {(time.perf_counter() - t0) * 1e3:.0f} ms"
            except Exception as exc:  # a broken peer build is a note, never a crash
                peer_note = f"peer failed: {type(exc).__name__}: {exc}"
                bres = cddt = None
        n_beams = PARTICLE_BEAMS
        n_poses = max(1, profile.rays // n_beams)
        beams = np.linspace(-0.75 * np.pi, 0.75 * np.pi, n_beams)
        kinds = []
        xy, th = _random_rays(grid, profile.rays, rng)
        kinds.append(("random", xy, th, None))
        poses = _particle_poses(grid, n_poses, rng)
        pxy = np.repeat(poses[:, :2], n_beams, axis=0)
        pth = (poses[:, 2:3] + beams[None, :]).reshape(-1)
        kinds.append(("particle", pxy, pth, poses))
        for kind, xy_c, th_c, poses_c in kinds:
            n = th_c.size
            progress(f"raycast: {kind} rays on {map_name}")
            origins = xy_c * res
            if poses_c is None:

                def cast(rc, origins=origins, th_c=th_c):
                    return rc.cast(origins, th_c, max_r)
            else:
                pose_m = np.column_stack([poses_c[:, :2] * res, poses_c[:, 2]])

                def cast(rc, pose_m=pose_m):
                    return rc.cast_poses(pose_m, beams, max_r).reshape(-1)

            label = f"raycast {n // 1000}k {kind} rays, {map_name}, {profile.max_range_cells} cells"
            with threads(1):
                t_one = median_time(lambda: cast(rc), profile.repeats)
                r_exact = cast(rc)
            with threads(n_all):
                t_all = median_time(lambda: cast(rc), profile.repeats)
            ins = np.ascontiguousarray(np.column_stack([xy_c, th_c]).astype(np.float32))
            outs = np.zeros(n, dtype=np.float32)
            t_b = t_c = None
            note_b = note_c = peer_note
            if bres is not None and cddt is not None:
                t_b = median_time(lambda: bres.calc_range_many(ins, outs), profile.repeats)
                err_b = float(np.median(np.abs(outs - r_exact / res)))
                t_c = median_time(lambda: cddt.calc_range_many(ins, outs), profile.repeats)
                err_c = float(np.median(np.abs(outs - r_exact / res)))
                note_b = f"median |range_libc - exact| = {err_b:.2f} cells"
                note_c = f"median |range_libc - exact| = {err_c:.2f} cells{build_note}"
            rb = None if t_b is None else _rate(n, t_b)
            rc_ = None if t_c is None else _rate(n, t_c)
            out.append(
                compare(
                    f"{label}, 1 thread",
                    "Mrays/s",
                    _rate(n, t_one),
                    "range_libc Bresenham",
                    rb,
                    higher_is_better=True,
                    min_speedup=2.0,
                    note=note_b,
                )
            )
            out.append(
                compare(
                    f"{label}, 1 thread",
                    "Mrays/s",
                    _rate(n, t_one),
                    f"range_libc CDDT ({CDDT_THETA_DISCRETIZATION} bins)",
                    rc_,
                    higher_is_better=True,
                    min_speedup=1.0,
                    note=note_c,
                )
            )
            out.append(
                compare(
                    f"{label}, {n_all} threads",
                    "Mrays/s",
                    _rate(n, t_all),
                    "range_libc Bresenham (1 thread)",
                    rb,
                    higher_is_better=True,
                    note=note_b if rb is not None else "",
                )
            )
    return out
