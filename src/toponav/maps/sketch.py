"""Hand-drawn sketch maps: image -> occupancy grid, and the dominant wall direction.

A sketch is pen or pencil on paper (photographed or scanned) or lines drawn in
an app: strokes thick or thin, wobbly, with small gaps where the pen skipped,
not to scale, possibly rotated, under uneven lighting. :func:`sketch_from_image`
turns it into an :class:`~toponav.maps.grid.OccupancyGrid` whose cells are the
image pixels:

1. flatten the illumination: divide by a background estimated with a grey
   morphological closing (which erases the dark strokes) followed by a blur;
2. binarise with Otsu's threshold on the flattened image (ink = dark);
3. drop specks: ink components far smaller than a stroke;
4. measure the stroke width ``w`` from the distance transform of the ink
   (twice the median distance on the ridge of the strokes);
5. close the small gaps: union of closings with line segments of length
   ``bridge_factor * w`` in ``bridge_orientations`` directions. A background run
   shorter than the segment between two pieces of ink is filled, so gaps up to
   about ``bridge_factor`` stroke widths close and rooms stay closed, while door
   gaps clearly wider than that stay open. Only the fills that touch a stroke
   end (an end point of the skeleton) are kept, so room corners and
   T-junctions, where the segments also meet ink on both sides, keep their
   shape. (A disk closing would fill narrow corridors and round room corners
   long before it bridged a gap of a few stroke widths.) The segments are
   never so long that they would close an opening of ``keep_open`` metres
   (at ``approx_resolution``): with thin strokes at a fine resolution, four
   stroke widths are less than a door, but with thick strokes at a coarse
   one they were more, and drawn doors the robot fits through closed.
6. drop the specks again (small components after bridging) and fill enclosed
   holes too small to be a room (inside letters, between double strokes);
7. free space: ink is occupied; free pixels 4-connected to the image border
   are outside the drawing and unknown; the rest is free. Solid dark areas at
   the border (the table around a photographed sheet: ink components mostly
   thicker than 4 stroke widths) are unknown too, and so is the free space
   touching them (the blank margin of the sheet).

The image is flipped so that grid row 0 is the bottom of the picture (the
project convention: row 0 at the origin, lowest y). A sketch has no true
scale: ``approx_resolution`` [m/pixel] is the user's guess, refined later by
the scale-tracking localizer.

:func:`dominant_direction` is Sec. III-B of the sketch navigation method:
Canny edges, progressive probabilistic Hough segments, k-means over the
segment directions; the centroid of the biggest cluster is the direction of
the sketch's reference frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from toponav.core.errors import ConfigError, MapFormatError
from toponav.maps.grid import FREE, OCCUPIED, UNKNOWN, GridGeometry, OccupancyGrid

__all__ = [
    "SketchConfig",
    "dominant_direction",
    "import_sketch",
    "read_sketch_image",
    "sketch_from_image",
]


@dataclass(frozen=True)
class SketchConfig:
    """Parameters of :func:`sketch_from_image` (lengths in pixels unless said otherwise).

    Parameters
    ----------
    background_frac
        Side of the background-closing kernel as a fraction of the image's shorter
        side; enlarged to ``3 *`` the stroke width when strokes are thicker.
    background_floor
        The background is clamped to at least this fraction of the brightest paper,
        so that large filled dark areas stay ink (lighting may dim the paper to this
        fraction and still be flattened).
    min_paper_level
        Grey level [0..255] below which the brightest paper means the picture is
        dark everywhere ("no free space").
    min_contrast
        Minimum difference between the mean flattened paper and ink levels, as a
        fraction of white, for the dark class to count as strokes.
    max_ink_fraction
        More ink than this fraction of the image means there is no free space.
    bridge_factor
        Gaps up to about this many stroke widths are closed; door gaps must be
        clearly wider.
    bridge_orientations
        Number of line directions of the gap-closing segments (over 180 deg).
    speck_strokes
        Ink components whose bounding-box diagonal is below this many stroke widths
        (or ``speck_frac`` of the image diagonal, whichever is larger) are specks.
    speck_frac
        See ``speck_strokes``.
    min_room_strokes
        Enclosed free components smaller than ``(min_room_strokes * w)**2`` pixels
        are filled with ink (holes of letters, gaps between double strokes).
    keep_open
        Width [m, at the import's ``approx_resolution``] of the narrowest opening
        that gap bridging must leave open, whatever the stroke width: a gap
        this wide is a door or a passage the drawing means (a 0.5 m robot
        needs 0.5 m; a person drawing a 0.6 m door within 15 % of scale
        leaves at least 0.5 m). Only narrower gaps are bridged.
    """

    background_frac: float = 0.06
    background_floor: float = 0.3
    min_paper_level: float = 40.0
    min_contrast: float = 0.15
    max_ink_fraction: float = 0.6
    bridge_factor: float = 4.0
    bridge_orientations: int = 16
    speck_strokes: float = 3.0
    speck_frac: float = 0.01
    min_room_strokes: float = 3.0
    keep_open: float = 0.4

    def __post_init__(self) -> None:
        for name in (
            "background_frac",
            "background_floor",
            "min_contrast",
            "max_ink_fraction",
            "speck_frac",
        ):
            v = getattr(self, name)
            if not (0.0 < v < 1.0):
                raise ConfigError(f"SketchConfig.{name} must be in (0, 1), got {v!r}")
        for name in ("min_paper_level", "bridge_factor", "speck_strokes", "min_room_strokes", "keep_open"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ConfigError(f"SketchConfig.{name} must be positive, got {v!r}")
        if int(self.bridge_orientations) != self.bridge_orientations or self.bridge_orientations < 2:
            raise ConfigError(
                f"SketchConfig.bridge_orientations must be an integer >= 2, got {self.bridge_orientations!r}"
            )


# ---------------------------------------------------------------------------------------------
# reading


def _to_uint8(a: np.ndarray) -> np.ndarray:
    if a.dtype == np.uint8:
        return a
    if a.dtype == bool:
        return np.where(a, 255, 0).astype(np.uint8)
    if a.dtype == np.uint16:
        return np.round(a.astype(np.float64) / 257.0).astype(np.uint8)
    f = a.astype(np.float64)
    if f.size and np.nanmax(f) <= 1.0 and np.issubdtype(a.dtype, np.floating):
        f = f * 255.0
    return np.clip(np.round(f), 0, 255).astype(np.uint8)


def _grey_from_channels(a: np.ndarray, what: str) -> np.ndarray:
    """(H, W) uint8 grey from (H, W), (H, W, 1), BGR or BGRA (alpha composited over white paper)."""
    if a.ndim == 2:
        return _to_uint8(a)
    if a.ndim == 3 and a.shape[2] == 1:
        return _to_uint8(a[..., 0])
    if a.ndim == 3 and a.shape[2] in (3, 4):
        full = 65535.0 if a.dtype == np.uint16 else 255.0
        f = a.astype(np.float64) / full
        if a.dtype.kind == "f" and a.size and np.nanmax(a) > 1.0:
            f = a.astype(np.float64) / 255.0
        g = f[..., 0] * 0.114 + f[..., 1] * 0.587 + f[..., 2] * 0.299
        if a.shape[2] == 4:
            alpha = np.clip(f[..., 3], 0.0, 1.0)
            g = g * alpha + (1.0 - alpha)
        return np.clip(np.round(g * 255.0), 0, 255).astype(np.uint8)
    raise MapFormatError(f"{what}: expected a grey (H, W) or BGR(A) (H, W, 3|4) image, got shape {a.shape}")


def read_sketch_image(path: str | Path) -> np.ndarray:
    """Read a sketch image as stored: ``(H, W)`` uint8 grey, row 0 = top of the picture.

    Colour is converted to grey, transparent pixels read as white paper (an app
    drawing on a transparent canvas), 16-bit samples are scaled to 8 bits.

    Raises
    ------
    MapFormatError
        The file is missing, not an image OpenCV can decode, or has no pixels.
    """
    p = Path(path)
    if p.is_dir():
        raise MapFormatError(f"{p}: is a folder, not a sketch image")
    if not p.is_file():
        raise MapFormatError(f"{p}: no such sketch image")
    from toponav.maps.image_limits import check_image_size, cv2_imread

    check_image_size(p, MapFormatError)
    arr = cv2_imread(p, cv2.IMREAD_UNCHANGED, MapFormatError)
    if arr is None:
        raise MapFormatError(f"{p}: not an image OpenCV can read")
    if arr.size == 0:
        raise MapFormatError(f"{p}: empty image (0 pixels)")
    return np.ascontiguousarray(_grey_from_channels(arr, str(p)))


# ---------------------------------------------------------------------------------------------
# image -> grid


def _odd(n: float) -> int:
    k = max(1, int(round(n)))
    return k if k % 2 else k + 1


def _background(g: np.ndarray, kernel_px: float) -> np.ndarray:
    """Paper brightness ``(H, W)`` float32: grey closing (strokes vanish) + blur, on a reduced copy."""
    h, w = g.shape
    scale = min(1.0, 600.0 / max(h, w))
    small = (
        g
        if scale == 1.0
        else cv2.resize(g, (max(1, round(w * scale)), max(1, round(h * scale))), interpolation=cv2.INTER_AREA)
    )
    k = _odd(max(3.0, kernel_px * scale))
    se = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (k, k))
    bg = cv2.morphologyEx(small, cv2.MORPH_CLOSE, se, borderType=cv2.BORDER_REPLICATE)
    bg = cv2.GaussianBlur(bg, (0, 0), sigmaX=k / 2.0, borderType=cv2.BORDER_REPLICATE)
    if scale != 1.0:
        bg = cv2.resize(bg, (w, h), interpolation=cv2.INTER_LINEAR)
    return bg.astype(np.float32)


def _stroke_width(ink: np.ndarray) -> float:
    """Typical stroke width [px] of a boolean ink mask: from the ridge of its distance transform.

    Large ink components touching the image border (a dark table around the sheet) are left
    out of the measurement unless nothing else is left.
    """
    n, labels, stats, _ = cv2.connectedComponentsWithStats(ink.astype(np.uint8), connectivity=8)
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    big = np.zeros(n, bool)
    big[border] = stats[border, cv2.CC_STAT_AREA] > 0.01 * ink.size
    big[0] = False
    strokes = ink & ~big[labels]
    if strokes.any():
        ink = strokes
    dt = cv2.distanceTransform(ink.astype(np.uint8), cv2.DIST_L2, 5)
    ridge = (dt > 0) & (dt >= cv2.dilate(dt, np.ones((3, 3), np.uint8)))
    if not ridge.any():
        return 1.0
    return max(1.0, 2.0 * float(np.median(dt[ridge])) - 0.5)


def _drop_small_components(ink: np.ndarray, min_area: float = 0.0, min_diag: float = 0.0) -> np.ndarray:
    n, labels, stats, _ = cv2.connectedComponentsWithStats(ink.astype(np.uint8), connectivity=8)
    if n <= 1:
        return ink
    area = stats[:, cv2.CC_STAT_AREA].astype(np.float64)
    diag = np.hypot(stats[:, cv2.CC_STAT_WIDTH], stats[:, cv2.CC_STAT_HEIGHT])
    keep = (area >= min_area) & (diag >= min_diag)
    keep[0] = False
    return keep[labels]


def _bridge_length(length: float, keep_open_px: float) -> int:
    """Odd length [px] of the gap-closing segments: ``length`` rounded up to odd, but short enough
    that no gap of ``keep_open_px`` px closes (a segment of ``k`` px closes gaps up to ``k - 1`` px)."""
    k = _odd(length)
    k_max = int(math.ceil(keep_open_px - 1e-9))
    if k_max % 2 == 0:
        k_max -= 1
    return max(1, min(k, k_max))


def _bridge_gaps(ink: np.ndarray, length: int, orientations: int, stroke_width: float) -> np.ndarray:
    """Bridge the gaps between stroke ends shorter than ``length`` px (odd).

    Union of closings of ``ink`` with centred line segments of ``length`` px in
    ``orientations`` directions, of which only the parts touching a stroke end are kept.
    """
    k = int(length)
    if k < 3:
        return ink
    src = ink.astype(np.uint8)
    out = src.copy()
    c = k // 2
    for i in range(orientations):
        a = math.pi * i / orientations
        dx, dy = c * math.cos(a), c * math.sin(a)
        se = np.zeros((k, k), np.uint8)
        cv2.line(se, (round(c - dx), round(c - dy)), (round(c + dx), round(c + dy)), 1, 1, cv2.LINE_8)
        dil = cv2.dilate(src, se, borderType=cv2.BORDER_CONSTANT, borderValue=0)
        closed = cv2.erode(dil, se, borderType=cv2.BORDER_CONSTANT, borderValue=0)
        np.maximum(out, closed, out=out)
    fill = (out > 0) & ~ink
    if not fill.any():
        return ink
    # Keep only the fills that touch a stroke end: gaps lie between the ends of strokes, while the
    # fills in room corners and T-junctions (where the segments also meet ink on both sides) do not.
    ends = _stroke_ends(ink)
    r = _odd(1.5 * stroke_width + 2.0)
    near = cv2.dilate(ends.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (r, r))) > 0
    n, labels = cv2.connectedComponents(fill.astype(np.uint8), connectivity=8)
    keep = np.zeros(n, bool)
    keep[np.unique(labels[fill & near])] = True
    keep[0] = False
    return ink | keep[labels]


def _stroke_ends(ink: np.ndarray) -> np.ndarray:
    """Mask of the end points (and isolated points) of the skeleton of ``ink``."""
    from skimage.morphology import skeletonize  # deferred: a heavy import, needed only when gaps are bridged

    skel = skeletonize(ink).astype(np.uint8)
    nbrs = cv2.filter2D(skel, cv2.CV_16S, np.ones((3, 3), np.float32), borderType=cv2.BORDER_CONSTANT) - skel
    return (skel > 0) & (nbrs <= 1)


def _dark_surround(ink: np.ndarray, stroke_width: float) -> np.ndarray:
    """Mask of the solid dark areas touching the image border (a table around a photographed sheet).

    An ink component counts when it touches the border, covers more than ``(5 w)**2``
    pixels and is mostly thicker than 4 stroke widths ``w`` (a stroke never is).
    """
    out = np.zeros(ink.shape, bool)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(ink.astype(np.uint8), connectivity=8)
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    cand = [int(lb) for lb in border if lb != 0 and stats[lb, cv2.CC_STAT_AREA] > (5.0 * stroke_width) ** 2]
    if not cand:
        return out
    dt = cv2.distanceTransform(ink.astype(np.uint8), cv2.DIST_L2, 3)
    for lb in cand:
        m = labels == lb
        if np.percentile(dt[m], 50) > 2.0 * stroke_width:
            out |= m
    return out


def _validated_grey(grey, source: str) -> np.ndarray:
    a = np.asarray(grey)
    if a.size == 0:
        raise MapFormatError(f"{source}: empty image (0 pixels)")
    if a.dtype.kind not in "biuf":
        raise MapFormatError(f"{source}: expected a numeric grey image, got dtype {a.dtype}")
    if a.dtype.kind == "f" and not np.all(np.isfinite(a)):
        raise MapFormatError(f"{source}: the image holds non-finite values")
    g = _grey_from_channels(a, source)
    if min(g.shape) < 3:
        raise MapFormatError(f"{source}: image of {g.shape[1]} x {g.shape[0]} pixels is too small for a sketch")
    return g


def sketch_from_image(
    grey: np.ndarray,
    approx_resolution: float,
    *,
    source: str = "sketch",
    config: SketchConfig | None = None,
) -> OccupancyGrid:
    """Occupancy grid of a hand-drawn sketch.

    Parameters
    ----------
    grey
        ``(H, W)`` grey image as stored (row 0 = top of the picture), uint8
        (uint16, bool and float on 0..1 or 0..255 are accepted; ``(H, W, 3|4)``
        is taken as BGR(A)). Ink is dark.
    approx_resolution
        Approximate size of one pixel in the world [m]; the sketch is not to scale.
    source
        Name used in error messages (the file name).
    config
        Processing parameters; defaults to :class:`SketchConfig`.

    Returns
    -------
    OccupancyGrid
        ``(H, W)`` cells, ``GridGeometry(approx_resolution, (0, 0, 0), (H, W))``,
        row 0 = bottom of the picture. Ink is occupied (100), the enclosed
        drawing free (0), the area outside it (free pixels connected to the image
        border, or to a solid dark area at the border such as the table around
        a photographed sheet) unknown (-1). ``meta`` holds ``source``, ``stroke_width_px`` and
        ``bridge_px`` (the longest gap that is closed; below ``keep_open / approx_resolution``).

    Raises
    ------
    ConfigError
        ``approx_resolution`` is not a positive finite number.
    MapFormatError
        No pixels; no strokes (blank or uniform image); no free space (black
        picture or ink over ``max_ink_fraction`` of it); no enclosed free space
        (every free pixel connects to the image border).
    """
    cfg = config if config is not None else SketchConfig()
    try:
        res = float(approx_resolution)
    except (TypeError, ValueError):
        res = float("nan")
    if not (res > 0 and math.isfinite(res)):
        raise ConfigError(
            f"{source}: approx_resolution must be a positive length per pixel [m], got {approx_resolution!r}"
        )
    g8 = _validated_grey(grey, source)
    h, w = g8.shape
    g = g8.astype(np.float32)

    # 1. illumination
    kernel = cfg.background_frac * min(h, w)
    bg = _background(g, max(15.0, kernel))
    paper = float(np.percentile(bg, 99))
    if paper < cfg.min_paper_level:
        raise MapFormatError(f"{source}: no free space: the picture is dark everywhere (no paper visible)")
    t_raw, _ = cv2.threshold(g8, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
    dark = g8 <= t_raw
    if cfg.max_ink_fraction < dark.mean() < 1.0 and g8[dark].mean() < 0.5 * g8[~dark].mean():
        raise MapFormatError(
            f"{source}: no free space: ink (or a dark background) covers {100 * dark.mean():.0f} % of the image"
        )

    def binarise(bg: np.ndarray) -> np.ndarray:
        bgc = np.maximum(bg, cfg.background_floor * paper)
        flat = np.clip(np.round(g / bgc * 255.0), 0, 255).astype(np.uint8)
        if int(flat.max()) - int(flat.min()) < cfg.min_contrast * 255:
            raise MapFormatError(f"{source}: no strokes found (the image is blank or one grey level)")
        t, _ = cv2.threshold(flat, 0, 255, cv2.THRESH_BINARY | cv2.THRESH_OTSU)
        ink = flat <= t
        if ink.all() or not ink.any():
            raise MapFormatError(f"{source}: no strokes found (the image is blank or one grey level)")
        if float(flat[~ink].mean()) - float(flat[ink].mean()) < cfg.min_contrast * 255:
            raise MapFormatError(f"{source}: no strokes found (no dark lines stand out from the paper)")
        return ink

    # 2.-4. binarise, tiny specks, stroke width (re-estimate the background if strokes are thick)
    ink = binarise(bg)
    ink = _drop_small_components(ink, min_area=max(3.0, 1e-5 * h * w))
    if ink.mean() > cfg.max_ink_fraction:
        raise MapFormatError(f"{source}: no free space: ink covers {100 * ink.mean():.0f} % of the image")
    sw = _stroke_width(ink) if ink.any() else 1.0
    if 3.0 * sw > max(15.0, kernel):
        ink = binarise(_background(g, 3.0 * sw))
        ink = _drop_small_components(ink, min_area=max(3.0, 1e-5 * h * w))
        sw = _stroke_width(ink) if ink.any() else 1.0
    ink = _drop_small_components(ink, min_area=sw * sw)
    if not ink.any():
        raise MapFormatError(f"{source}: no strokes found (only specks darker than the paper)")
    if ink.mean() > cfg.max_ink_fraction:
        raise MapFormatError(f"{source}: no free space: ink covers {100 * ink.mean():.0f} % of the image")

    # 5.-6. bridge small gaps, drop specks
    k_bridge = _bridge_length(cfg.bridge_factor * sw, cfg.keep_open / res)
    bridge = float(k_bridge - 1) if k_bridge >= 3 else 0.0
    ink = _bridge_gaps(ink, k_bridge, int(cfg.bridge_orientations), sw)
    ink = _drop_small_components(ink, min_diag=max(cfg.speck_strokes * sw, cfg.speck_frac * math.hypot(h, w)))
    if not ink.any():
        raise MapFormatError(f"{source}: no strokes found (only specks darker than the paper)")
    if ink.mean() > cfg.max_ink_fraction:
        raise MapFormatError(f"{source}: no free space: ink covers {100 * ink.mean():.0f} % of the image")

    # 7. inside / outside (the dark table around a photographed sheet counts as outside)
    surround = _dark_surround(ink, sw)
    free = (~ink).astype(np.uint8)
    n, labels, stats, _ = cv2.connectedComponentsWithStats(free, connectivity=4)
    border = np.unique(np.concatenate([labels[0], labels[-1], labels[:, 0], labels[:, -1]]))
    outside = np.zeros(n, bool)
    outside[border] = True
    if surround.any():
        outside[np.unique(labels[cv2.dilate(surround.astype(np.uint8), np.ones((3, 3), np.uint8)) > 0])] = True
    outside[0] = False  # label 0 is the ink
    small = stats[:, cv2.CC_STAT_AREA] < (cfg.min_room_strokes * sw) ** 2
    small &= ~outside
    small[0] = False
    ink = ink | small[labels]
    inside = np.ones(n, bool)
    inside[0] = False
    inside &= ~outside & ~small
    if not inside.any():
        raise MapFormatError(
            f"{source}: no enclosed free space: every free pixel connects to the image border "
            "(draw closed rooms, not touching the image edge)"
        )

    data = np.full((h, w), FREE, np.int8)
    data[outside[labels]] = UNKNOWN
    data[ink] = OCCUPIED
    data[surround] = UNKNOWN
    data = np.ascontiguousarray(np.flipud(data))
    meta = {"source": str(source), "kind": "sketch", "stroke_width_px": float(sw), "bridge_px": float(bridge)}
    return OccupancyGrid(data, GridGeometry(res, (0.0, 0.0, 0.0), (h, w)), meta=meta)


def import_sketch(path: str | Path, approx_resolution: float, *, config: SketchConfig | None = None) -> OccupancyGrid:
    """:func:`sketch_from_image` of :func:`read_sketch_image` ``(path)``, errors naming ``path``."""
    return sketch_from_image(read_sketch_image(path), approx_resolution, source=str(path), config=config)


# ---------------------------------------------------------------------------------------------
# dominant direction (Sec. III-B)


def _weighted_kmeans(x: np.ndarray, wts: np.ndarray, k: int, iters: int = 100) -> np.ndarray:
    """Labels ``(N,)`` of weighted Lloyd k-means on points ``(N, D)``; deterministic farthest-point seeding."""
    centres = [x[int(np.argmax(wts))]]
    for _ in range(1, k):
        d2 = np.min(((x[:, None, :] - np.asarray(centres)[None]) ** 2).sum(-1), axis=1)
        centres.append(x[int(np.argmax(wts * d2))])
    c = np.asarray(centres, dtype=np.float64)
    labels = np.zeros(len(x), np.int64)
    for it in range(iters):
        new = np.argmin(((x[:, None, :] - c[None]) ** 2).sum(-1), axis=1)
        if it > 0 and np.array_equal(new, labels):
            break
        labels = new
        for j in range(k):
            m = labels == j
            if m.any():
                c[j] = (wts[m, None] * x[m]).sum(0) / wts[m].sum()
    return labels


def dominant_direction(
    grid_or_mask,
    *,
    clusters: int = 2,
    canny_low: float = 50.0,
    canny_high: float = 150.0,
    hough_threshold: int | None = None,
    min_line_length: float | None = None,
    max_line_gap: float | None = None,
) -> float:
    """Most frequent wall direction [rad] of a sketch, in [-pi/2, pi/2).

    Canny edges of the ink, segments from the progressive probabilistic Hough
    transform (``cv2.HoughLinesP``), then length-weighted k-means over the
    segment directions. Directions are axial (defined mod pi), so the k-means
    runs on the doubled-angle unit vectors ``(cos 2t, sin 2t)``, where ``t`` and
    ``t + pi`` coincide. The result is the centroid direction of the cluster
    with the largest total segment length. It is determined mod pi only (as in
    the method); with two orthogonal wall families the answer is the family
    with more drawn length.

    Parameters
    ----------
    grid_or_mask
        An :class:`OccupancyGrid` (its ``occupied`` cells are the ink) or a
        boolean ``(rows, cols)`` ink mask in grid convention (row 0 at the bottom).
    clusters
        Number of k-means clusters (2: walls mostly orthogonal).
    canny_low, canny_high
        Canny hysteresis thresholds on the 0/255 ink image.
    hough_threshold
        Accumulator votes a line needs; default ``max(10, 0.02 * min(rows, cols))``.
    min_line_length
        Shortest segment kept [cells]; default ``max(10, 0.04 * min(rows, cols))``.
    max_line_gap
        Largest gap joined within a segment [cells]; default ``max(3, 0.01 * min(rows, cols))``.

    Returns
    -------
    float
        Angle [rad] in the grid frame (x along columns, y along rows, counter-clockwise).

    Raises
    ------
    ConfigError
        ``clusters`` is not a positive integer, or a Hough parameter is not positive.
    MapFormatError
        The input is not a 2-D mask or grid, or no line segment is found.
    """
    if isinstance(grid_or_mask, OccupancyGrid):
        mask = grid_or_mask.occupied
    else:
        mask = np.asarray(grid_or_mask)
        if mask.ndim != 2:
            raise MapFormatError(
                f"dominant_direction expects a 2-D ink mask or an OccupancyGrid, got shape {mask.shape}"
            )
        mask = mask.astype(bool)
    if isinstance(clusters, bool) or int(clusters) != clusters or clusters < 1:
        raise ConfigError(f"dominant_direction: clusters must be a positive integer, got {clusters!r}")
    rows, cols = mask.shape
    side = min(rows, cols)
    thr = int(hough_threshold) if hough_threshold is not None else int(max(10, round(0.02 * side)))
    mll = float(min_line_length) if min_line_length is not None else max(10.0, 0.04 * side)
    mlg = float(max_line_gap) if max_line_gap is not None else max(3.0, 0.01 * side)
    if thr < 1 or not (mll > 0) or not (mlg >= 0):
        raise ConfigError(
            f"dominant_direction: Hough parameters must be positive, got threshold={thr}, "
            f"min_line_length={mll}, max_line_gap={mlg}"
        )
    if not mask.any():
        raise MapFormatError("dominant_direction: no line segments found (the mask has no ink)")
    img = np.zeros((rows + 2, cols + 2), np.uint8)  # a frame so that ink on the border still has edges
    img[1:-1, 1:-1] = np.where(mask, 255, 0)
    edges = cv2.Canny(img, canny_low, canny_high)
    segs = cv2.HoughLinesP(edges, 1.0, math.pi / 180.0, thr, minLineLength=mll, maxLineGap=mlg)
    if segs is None or len(segs) == 0:
        raise MapFormatError(
            f"dominant_direction: no line segments found (threshold={thr}, "
            f"min_line_length={mll:.0f}, max_line_gap={mlg:.0f})"
        )
    s = segs.reshape(-1, 4).astype(np.float64)
    # x = column, y = row; rows grow with the grid's y, so this is the grid-frame angle.
    dx, dy = s[:, 2] - s[:, 0], s[:, 3] - s[:, 1]
    length = np.hypot(dx, dy)
    ok = length > 0
    if not ok.any():
        raise MapFormatError("dominant_direction: no line segments found (all degenerate)")
    dx, dy, length = dx[ok], dy[ok], length[ok]
    t2 = 2.0 * np.arctan2(dy, dx)
    v = np.stack([np.cos(t2), np.sin(t2)], axis=1)
    k = min(int(clusters), len(v))
    labels = _weighted_kmeans(v, length, k)
    totals = np.bincount(labels, weights=length, minlength=k)
    best = labels == int(np.argmax(totals))
    m = (length[best, None] * v[best]).sum(0)
    ang = 0.5 * math.atan2(m[1], m[0])
    if ang >= math.pi / 2:
        ang -= math.pi
    return float(ang)
