"""Raycast throughput against range_libc (its Bresenham and CDDT methods), with the ranges checked.

Two ray sets per map, each ``profile.rays`` rays of at most
``profile.max_range_cells`` cells: *random* rays (origins uniform over the
free cells, headings uniform) and *particle* rays (origins clustered around
ten poses as a particle cloud is, each origin a fan of 100 beams over 270
degrees). range_libc works in cells on the same solid mask, each ray set
through its own call for it: ``calc_range_many`` for the random rays,
``calc_range_repeat_angles`` (one fan of angles from every pose) for the
particle rays; toponav's figures are
:class:`~toponav.maps.raycast.Raycaster` (exact traversal) through its
public wrapper (metres in, metres out): ``cast`` and ``cast_poses``. Both
sides build their tables once per map, outside the timed casts: toponav's
bit-packed line tables in ``Raycaster(grid)``, range_libc's CDDT table in
``PyCDDTCast``; the CDDT rows' notes give both build times. range_libc is
single-threaded.

Correctness is part of every goal: on a sample of the rays, toponav's ranges
must equal a brute-force reference (:func:`brute_force_ranges`: the nearest
entry of the ray into any solid cell near it, by the slab test on each cell's
square, nothing shared with toponav's traversal) within
:data:`EXACT_TOL_CELLS`. range_libc's ranges are approximations; each note
gives their median distance from the reference on the same sample.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from toponav.eval.perf._harness import Profile, Result, all_threads, compare, median_time, optional_import, threads
from toponav.eval.perf.maps import corridor_grid, office_grid
from toponav.maps.grid import OccupancyGrid
from toponav.maps.raycast import Raycaster

EXACT_TOL_CELLS = 1e-6
"""Largest difference [cells] from the brute-force reference that counts as the same range."""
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


def brute_force_ranges(solid: np.ndarray, xy: np.ndarray, theta: np.ndarray, max_t: float) -> np.ndarray:
    """Exact ranges [cells] by brute force: for each ray, the slab test on every cell near it.

    ``solid`` is ``(rows, cols)`` bool (cell ``(r, c)`` is the square ``[c, c + 1] x [r, r + 1]``),
    ``xy`` ``(N, 2)`` origins in cells (x along columns), ``theta`` ``(N,)`` headings. The
    candidates are the 3 x 3 neighbourhoods of points every quarter cell along the ray (a superset
    of the cells it crosses); the range is the smallest entry distance into a solid one, or
    ``max_t``. Slow (numpy per ray): for checking a sample.
    """
    rows, cols = solid.shape
    res = np.empty(theta.shape[0])
    steps = np.arange(0.0, max_t + 0.5, 0.25)
    off = np.array([(dr, dc) for dr in (-1, 0, 1) for dc in (-1, 0, 1)])
    for i in range(theta.shape[0]):
        px, py = float(xy[i, 0]), float(xy[i, 1])
        dx, dy = float(np.cos(theta[i])), float(np.sin(theta[i]))
        base = np.column_stack([np.floor(py + steps * dy), np.floor(px + steps * dx)]).astype(np.int64)
        cells = np.unique((base[:, None, :] + off[None]).reshape(-1, 2), axis=0)
        ok = (cells[:, 0] >= 0) & (cells[:, 0] < rows) & (cells[:, 1] >= 0) & (cells[:, 1] < cols)
        cells = cells[ok]
        cells = cells[solid[cells[:, 0], cells[:, 1]]]
        if cells.size == 0:
            res[i] = max_t
            continue
        t_in, t_out = _slab(cells[:, 1], px, dx), _slab(cells[:, 0], py, dy)
        lo = np.maximum(t_in[0], t_out[0])
        hi = np.minimum(t_in[1], t_out[1])
        hit = (hi >= np.maximum(lo, 0.0)) & (hi > 0.0)
        res[i] = min(max_t, float(np.maximum(lo[hit], 0.0).min())) if hit.any() else max_t
    return res


def _slab(k: np.ndarray, p: float, d: float) -> tuple[np.ndarray, np.ndarray]:
    """Entry and exit ``t`` of the ray ``p + t d`` (one axis) through the slabs ``[k, k + 1]``."""
    if d == 0.0:
        inside = (p >= k) & (p <= k + 1)
        return np.where(inside, -np.inf, np.inf), np.where(inside, np.inf, -np.inf)
    a, b = (k - p) / d, (k + 1 - p) / d
    return np.minimum(a, b), np.maximum(a, b)


def _fan_call_works(method, xy: np.ndarray, theta: np.ndarray, n_beams: int) -> bool:
    """Whether range_libc's ``calc_range_repeat_angles`` gives the ranges ``calc_range_many`` gives
    for the same rays (the first 20 fans)."""
    k = min(20, xy.shape[0] // n_beams)
    poses = np.ascontiguousarray(np.column_stack([xy[: k * n_beams : n_beams], theta[: k * n_beams : n_beams]]))
    fan = theta[:n_beams] - theta[0]
    got = np.zeros(k * n_beams, dtype=np.float32)
    want = np.zeros(k * n_beams, dtype=np.float32)
    try:
        method.calc_range_repeat_angles(poses.astype(np.float32), np.ascontiguousarray(fan, dtype=np.float32), got)
    except Exception:  # a call that raises does not work either
        return False
    flat = np.column_stack([xy[: k * n_beams], theta[: k * n_beams]])
    method.calc_range_many(np.ascontiguousarray(flat, dtype=np.float32), want)
    return bool(np.median(np.abs(got - want)) <= 1.0)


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
        n_check = max(50, min(1000, profile.rays // 1000))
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
            progress(f"raycast: {n_check} {kind} rays by brute force")
            sample = np.random.default_rng(13).choice(n, size=min(n_check, n), replace=False)
            ref = brute_force_ranges(grid.blocked, xy_c[sample], th_c[sample], max_t)
            worst = float(np.max(np.abs(r_exact[sample] / res - ref)))
            exact = worst <= EXACT_TOL_CELLS
            check = f"= brute force on {sample.size} rays (max diff {worst:.1e} cells)"
            if not exact:
                check = f"DIFFERS FROM BRUTE FORCE on {sample.size} rays (max {worst:.2g} cells)"
            outs = np.zeros(n, dtype=np.float32)
            if poses_c is None:
                call = "calc_range_many"
                ins = np.ascontiguousarray(np.column_stack([xy_c, th_c]).astype(np.float32))

                def peer_cast(m, ins=ins, outs=outs):
                    m.calc_range_many(ins, outs)
            else:
                call = "calc_range_repeat_angles"
                ins = np.ascontiguousarray(poses_c.astype(np.float32))
                fan = np.ascontiguousarray(beams.astype(np.float32))

                def peer_cast(m, ins=ins, fan=fan, outs=outs):
                    m.calc_range_repeat_angles(ins, fan, outs)

                if bres is not None and not _fan_call_works(bres, xy_c, th_c, n_beams):
                    # This build converts the poses from world to grid with a scale an array-built
                    # map never sets: every range comes back 0. Flatten the fans instead.
                    call = "calc_range_many (its fan call returns 0 for every ray in this build)"
                    flat = np.ascontiguousarray(np.column_stack([xy_c, th_c]).astype(np.float32))

                    def peer_cast(m, flat=flat, outs=outs):
                        m.calc_range_many(flat, outs)

            t_b = t_c = None
            note_b = note_c = f"toponav {check}" + (f"; {peer_note}" if peer_note else "")
            if bres is not None and cddt is not None:
                t_b = median_time(lambda: peer_cast(bres), profile.repeats)
                err_b = float(np.median(np.abs(outs[sample] - ref)))
                t_c = median_time(lambda: peer_cast(cddt), profile.repeats)
                err_c = float(np.median(np.abs(outs[sample] - ref)))
                note_b = f"range_libc {call}; toponav {check}; median \u0394 range_libc {err_b:.2f} cells"
                note_c = f"range_libc {call}; toponav {check}; median \u0394 range_libc {err_c:.2f} cells{build_note}"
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
                    goal=">= 2x range_libc Bresenham, ranges exact",
                    note=note_b,
                    also=exact,
                )
            )
            cddt_name = f"range_libc CDDT ({CDDT_THETA_DISCRETIZATION} bins)"
            out.append(
                compare(
                    f"{label}, 1 thread",
                    "Mrays/s",
                    _rate(n, t_one),
                    cddt_name,
                    rc_,
                    higher_is_better=True,
                    min_speedup=1.0,
                    goal=f">= 1x {cddt_name}, ranges exact",
                    note=note_c,
                    also=exact,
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
