"""Array kernels of :mod:`toponav.maps.floorplan` (pure functions on image-oriented masks).

Every mask here is ``(H, W)`` bool in image orientation (row 0 at the top);
lengths are in pixels unless a name says otherwise.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
from scipy import ndimage


def _u8(mask: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(mask, dtype=np.uint8)


def distance_to(mask: np.ndarray) -> np.ndarray:
    """Euclidean distance [px] from every pixel to the nearest True pixel (float32)."""
    if not mask.any():
        return np.full(mask.shape, np.inf, dtype=np.float32)
    return cv2.distanceTransform(_u8(~mask), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)


def inside_width(mask: np.ndarray) -> np.ndarray:
    """Distance [px] from every True pixel to the nearest False pixel (0 on False pixels)."""
    return cv2.distanceTransform(_u8(mask), cv2.DIST_L2, cv2.DIST_MASK_PRECISE)


def binarise(grey: np.ndarray, threshold: float | None, invert: bool | None) -> tuple[np.ndarray, float, bool]:
    """Ink mask of a grey image ``(H, W)`` on 0..255.

    Returns the mask (True = ink), the grey threshold used and whether the
    image was read inverted (light lines on a dark ground).
    """
    g = np.clip(np.rint(grey), 0, 255).astype(np.uint8)
    if threshold is None:
        levels = np.unique(g[:: max(1, g.shape[0] // 512), :: max(1, g.shape[1] // 512)])
        if len(levels) <= 2:
            lo, hi = int(g.min()), int(g.max())
            t = 0.5 * (lo + hi)
        else:
            t, _ = cv2.threshold(g, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)
            t = float(t) + 0.5
    else:
        t = float(threshold)
    dark = g < t
    if invert is None:
        invert = bool(dark.mean() > 0.5)
    return (~dark if invert else dark), float(t), bool(invert)


def max_pool(mask: np.ndarray, k: int) -> np.ndarray:
    """``mask`` down-sampled by ``k``: a block is True when any of its pixels is (pads with False)."""
    if k == 1:
        return mask
    h, w = mask.shape
    H, W = -(-h // k), -(-w // k)
    padded = np.zeros((H * k, W * k), dtype=bool)
    padded[:h, :w] = mask
    return padded.reshape(H, k, W, k).any(axis=(1, 3))


def hole_fraction(comp: np.ndarray) -> float:
    """Share of the enclosed holes in the hole-filled area of one component crop ``(h, w)`` bool."""
    filled = ndimage.binary_fill_holes(comp)
    total = int(filled.sum())
    return 0.0 if total == 0 else float(total - int(comp.sum())) / total


def remove_marks(
    ink: np.ndarray,
    speck_px: float,
    mark_px: float,
    stroke_px: float,
    hollow_fraction: float,
) -> np.ndarray:
    """Mask of ink pixels that belong to non-wall marks: specks, text, symbols.

    A component (8-connected) is a mark when its bounding box is smaller than
    ``speck_px`` on both sides, or smaller than ``mark_px`` on both sides and
    thin-stroked (its widest stroke is at most ``stroke_px`` across) and not
    a hollow outline (a column, a box: holes at least ``hollow_fraction`` of
    its filled area).
    """
    n, lab, st, _ = cv2.connectedComponentsWithStats(_u8(ink), connectivity=8)
    if n <= 1:
        return np.zeros(ink.shape, dtype=bool)
    ext = np.maximum(st[:, cv2.CC_STAT_WIDTH], st[:, cv2.CC_STAT_HEIGHT]).astype(np.float64)
    # A stroke is 2 d - 1 pixels across where d is the distance to the ground at its middle.
    thick_px = inside_width(ink) > 0.5 * (stroke_px + 1.0)
    thick = np.bincount(lab[thick_px], minlength=n) > 0
    mark = ext < speck_px
    cand = np.flatnonzero((ext < mark_px) & ~thick & ~mark)
    for i in cand:
        if i == 0:
            continue
        x, y, w, h = st[i, :4]
        crop = lab[y : y + h, x : x + w] == i
        if hole_fraction(crop) < hollow_fraction:
            mark[i] = True
    mark[0] = False
    return mark[lab] & ink


def close_gaps(walls: np.ndarray, radius_px: float) -> np.ndarray:
    """Morphological closing of ``walls`` by a disc of ``radius_px`` (fills gaps narrower than ``2 radius_px``)."""
    if radius_px <= 0 or not walls.any():
        return walls.copy()
    grown = distance_to(walls) <= radius_px
    return ~(distance_to(~grown) <= radius_px) | walls


def outline_components(walls: np.ndarray, hole_px: float) -> np.ndarray:
    """Mask of the wall components that outline a building.

    An 8-connected ink component outlines a building when it encloses ground
    of at least ``hole_px`` pixels (a room), and the largest component always
    does; line work that encloses nothing (dimension lines, leader lines, a
    north arrow) and lettering do not.
    """
    n, lab, st, _ = cv2.connectedComponentsWithStats(_u8(walls), connectivity=8)
    if n <= 1:
        return np.zeros(walls.shape, dtype=bool)
    area = st[:, cv2.CC_STAT_AREA].astype(np.float64)
    area[0] = 0.0
    keep = np.zeros(n, dtype=bool)
    keep[int(np.argmax(area))] = True
    h, hl, hst, _ = cv2.connectedComponentsWithStats(_u8(np.pad(~walls, 1, constant_values=True)), connectivity=4)
    hl = hl[1:-1, 1:-1]
    outer = hl[0, 0] if not walls[0, 0] else -1
    for i in np.flatnonzero(hst[:, cv2.CC_STAT_AREA] >= hole_px):
        if i == 0 or i == outer:
            continue
        x, y, w = hst[i, cv2.CC_STAT_LEFT] - 1, hst[i, cv2.CC_STAT_TOP] - 1, hst[i, cv2.CC_STAT_WIDTH]
        if y <= 0 or x < 0:
            continue  # touches the border: outside, not a hole
        # The pixel above the hole's topmost pixel is wall, of the component around the hole.
        col = x + int(np.argmax(hl[y, x : x + w] == i))
        keep[lab[y - 1, col]] = True
    keep[0] = False
    return keep[lab]


def building_footprint(
    walls: np.ndarray, radius_px: float, min_fraction: float, hole_px: float
) -> tuple[np.ndarray, int]:
    """Inside of the building(s): what the paper around them does not reach.

    The outline walls (:func:`outline_components`) are closed by
    ``radius_px`` (openings up to ``2 radius_px`` in the outside wall are
    shut); the ground connected to the image border is outside; of what
    remains, the connected parts whose area is at least ``min_fraction`` of
    the largest are buildings. Returns the footprint mask and the number of
    buildings.
    """
    seeds = outline_components(walls, hole_px)
    # A margin of paper all round, so that closing never seals the border itself.
    m = int(math.ceil(radius_px)) + 2
    closed = close_gaps(np.pad(seeds, m), radius_px)[m:-m, m:-m]
    n, lab = cv2.connectedComponents(_u8(np.pad(~closed, 1, constant_values=True)), connectivity=4)
    lab = lab[1:-1, 1:-1]
    on_border = np.zeros(n, dtype=bool)
    on_border[np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]])] = True
    on_border[0] = False  # label 0: the closed walls themselves
    inside = ~on_border[lab]
    m, lab2, st2, _ = cv2.connectedComponentsWithStats(_u8(inside), connectivity=8)
    if m <= 1:
        return np.zeros(walls.shape, dtype=bool), 0
    areas = st2[1:, cv2.CC_STAT_AREA].astype(np.float64)
    keep = np.zeros(m, dtype=bool)
    keep[1:] = areas >= min_fraction * areas.max()
    return keep[lab2], int(keep.sum())


def fill_enclosed(walls: np.ndarray, footprint: np.ndarray, min_width_px: float) -> tuple[np.ndarray, np.ndarray]:
    """Enclosed ground regions too narrow to use: hollow wall outlines, stair treads, slivers.

    A 4-connected region of ground inside the footprint whose widest
    inscribed disc is narrower than ``min_width_px`` is returned in the
    first mask (it becomes wall) when it lies wholly inside the footprint, in
    the second (it becomes outside) when it touches the footprint's edge.
    """
    ground = footprint & ~walls
    n, lab = cv2.connectedComponents(_u8(ground), connectivity=4)
    if n <= 1:
        z = np.zeros(walls.shape, dtype=bool)
        return z, z.copy()
    wide_px = inside_width(ground) >= 0.5 * (min_width_px + 1.0)
    narrow = np.bincount(lab[wide_px], minlength=n) == 0
    narrow[0] = False
    # Regions beside the outside: the outside (4-neighbourhood) touches them.
    rim = cv2.dilate(_u8(~footprint), np.array([[0, 1, 0], [1, 1, 1], [0, 1, 0]], np.uint8)).astype(bool)
    touches = np.zeros(n, dtype=bool)
    touches[np.unique(lab[rim & ground])] = True
    touches[0] = False
    as_wall = (narrow & ~touches)[lab]
    as_outside = (narrow & touches)[lab]
    return as_wall, as_outside
