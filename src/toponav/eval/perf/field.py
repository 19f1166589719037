"""Likelihood-field build against ``scipy.ndimage.distance_transform_edt``.

toponav's figure is the whole :class:`~toponav.maps.distance.LikelihoodField`
construction (obstacle mask, distance transform, scaling and clipping at
``max_dist``, float32 storage); the peer's is the bare SciPy transform of
the same mask, without scaling or clipping. Distances are compared to the
SciPy ones scaled and clipped the same way.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy import ndimage

from toponav.eval.perf._harness import Profile, Result, all_threads, compare, median_time, threads
from toponav.eval.perf.maps import office_grid
from toponav.maps.distance import LikelihoodField

MAX_DIST = 2.0
TOLERANCE = 1e-6


def run(profile: Profile, progress: Callable[[str], None] = lambda s: None) -> list[Result]:
    grid = office_grid(profile.field_size, seed=1)
    label = f"likelihood-field build {grid.shape[0]}x{grid.shape[1]}, max_dist {MAX_DIST:g} m"
    progress("field: scipy distance_transform_edt")
    free = ~grid.occupied
    t_peer = median_time(lambda: ndimage.distance_transform_edt(free), profile.repeats)
    ref = np.minimum(ndimage.distance_transform_edt(free) * grid.resolution, MAX_DIST)
    out: list[Result] = []
    n_all = all_threads()
    progress("field: toponav LikelihoodField")
    for n in (1, n_all) if n_all > 1 else (1,):
        with threads(n):
            t = median_time(lambda: LikelihoodField(grid, MAX_DIST), profile.repeats)
            lf = LikelihoodField(grid, MAX_DIST)
        err = float(np.max(np.abs(lf.dist.astype(np.float64) - ref)))
        goal = f"<= 0.3x its time, error <= {TOLERANCE:g} m" if n == 1 else None
        out.append(
            compare(
                f"{label}, {n} thread{'s' if n > 1 else ''}",
                "ms",
                t * 1e3,
                "scipy distance_transform_edt (1 thread)",
                t_peer * 1e3,
                higher_is_better=False,
                min_speedup=1.0 / 0.3 if n == 1 else None,
                goal=goal,
                note=f"max |toponav - scipy| = {err:.1e} m",
                also=err <= TOLERANCE,
            )
        )
    return out
