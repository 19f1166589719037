"""Likelihood-field build against OpenCV's and SciPy's distance transforms.

toponav's figure is the whole :class:`~toponav.maps.distance.LikelihoodField`
construction: obstacle mask, an exact squared-distance transform clipped at
``max_dist`` (distances beyond it are never computed), scaling to metres,
clipping, float32 storage.

The like-for-like peer is OpenCV: ``cv2.distanceTransform(DIST_L2,
DIST_MASK_PRECISE)`` (exact, Felzenszwalb and Huttenlocher), with the same
scaling, clipping and float32 result, all timed; its row carries the goal.
SciPy's ``distance_transform_edt`` computes the exact *unclipped* transform
(more work: every distance, however far) and returns float64; its row has no
goal and answers "how much faster than the function a user would call from
SciPy". Every row's note gives the largest difference from SciPy's distances
scaled and clipped the same way, and the goal asks for both toponav's and
OpenCV's to be within :data:`TOLERANCE`.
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


def _opencv_field(free: np.ndarray, resolution: float) -> np.ndarray:
    """OpenCV's exact transform of ``free`` (uint8, 1 = free), scaled to metres, clipped, float32."""
    import cv2

    d = cv2.distanceTransform(free, cv2.DIST_L2, cv2.DIST_MASK_PRECISE)
    d *= np.float32(resolution)
    np.minimum(d, np.float32(MAX_DIST), out=d)
    return d


def run(profile: Profile, progress: Callable[[str], None] = lambda s: None) -> list[Result]:
    grid = office_grid(profile.field_size, seed=1)
    label = f"likelihood-field build {grid.shape[0]}x{grid.shape[1]}, max_dist {MAX_DIST:g} m"
    free = ~grid.occupied
    free_u8 = np.ascontiguousarray(free, dtype=np.uint8)
    ref = np.minimum(ndimage.distance_transform_edt(free) * grid.resolution, MAX_DIST)
    progress("field: scipy distance_transform_edt")
    t_scipy = median_time(lambda: ndimage.distance_transform_edt(free), profile.repeats)
    progress("field: opencv distanceTransform")
    with threads(1):
        t_cv = median_time(lambda: _opencv_field(free_u8, grid.resolution), profile.repeats)
    err_cv = float(np.max(np.abs(_opencv_field(free_u8, grid.resolution).astype(np.float64) - ref)))
    out: list[Result] = []
    n_all = all_threads()
    progress("field: toponav LikelihoodField")
    for n in (1, n_all) if n_all > 1 else (1,):
        with threads(n):
            t = median_time(lambda: LikelihoodField(grid, MAX_DIST), profile.repeats)
            lf = LikelihoodField(grid, MAX_DIST)
        err = float(np.max(np.abs(lf.dist.astype(np.float64) - ref)))
        ok = err <= TOLERANCE and err_cv <= TOLERANCE
        threads_label = f"{n} thread{'s' if n > 1 else ''}"
        note = f"max |toponav - scipy| = {err:.1e} m, |opencv - scipy| = {err_cv:.1e} m"
        out.append(
            compare(
                f"{label}, {threads_label}",
                "ms",
                t * 1e3,
                "opencv distanceTransform precise, clipped (1 thread)",
                t_cv * 1e3,
                higher_is_better=False,
                min_speedup=1.5 if n == 1 else None,
                goal=f">= 1.5x opencv, both within {TOLERANCE:g} m" if n == 1 else None,
                note=note,
                also=ok,
            )
        )
        if n == 1:
            out.append(
                compare(
                    f"{label}, {threads_label}",
                    "ms",
                    t * 1e3,
                    "scipy distance_transform_edt (unclipped, 1 thread)",
                    t_scipy * 1e3,
                    higher_is_better=False,
                    note="different work: SciPy computes every distance, unclipped, in float64; " + note,
                )
            )
    return out
