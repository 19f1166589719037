"""Architectural floor plans -> clean navigable occupancy grids.

A plan image (PNG, JPG, PGM, 1-bit, any size) drawn to scale becomes an
:class:`~toponav.maps.grid.OccupancyGrid` in the plan frame: x to the right,
y up, metres, the lower-left corner of the image at the origin. Cells
inside the building are free or occupied (walls); the paper around the
building is unknown, so nothing navigates or plans there.

The steps (:func:`import_floorplan`), every length in metres and turned
into pixels by the plan's scale:

1. **Binarise**: grey levels below a threshold (Otsu's, or the midpoint of
   a two-level image) are ink; a plan drawn light-on-dark is inverted.
2. **Down-sample** plans finer than ``min_cell`` by an integer factor; a
   coarse cell is ink when any of its pixels is, so thin lines survive.
3. **Remove marks**: 8-connected ink components that are specks, or small
   and thin-stroked (text, dimension figures, symbols), unless they are
   hollow outlines (columns, boxes).
4. **Close narrow gaps** between walls (hollow wall outlines, hatching)
   by a morphological closing of ``gap_close``.
5. **Separate inside from outside**: the ink that outlines a building
   (it encloses a room, or is the largest piece: not a dimension line or
   lettering beside the building), closed by half of ``door_width_max``, shuts
   the openings of the outside wall; the ground
   connected to the image border is outside; of the rest, the parts whose
   area is at least ``building_fraction`` of the largest are the
   building(s). Everything outside them — the scale bar, the title, the
   dimension lines, the paper — is dropped.
6. **Fill enclosed slivers**: regions of ground narrower than
   ``min_space_width`` that no way leads into (stair treads, hollow walls)
   become wall, or outside where they touch the outside.

Door gaps survive: only gaps narrower than ``gap_close`` close inside the
building, and nothing a robot can pass is that narrow.

Before any of this, an image that looks like a photograph rather than a
drawing is refused (:func:`plan_image_statistics`, :func:`photo_reason`;
``force=True`` imports it anyway): a drawn plan is paper and ink, a photo
spreads over the grey levels and has few long straight strokes.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from toponav.core.errors import ConfigError, FloorPlanError
from toponav.maps import _floorplan_kernels as K
from toponav.maps.grid import OCCUPIED, UNKNOWN, GridGeometry, OccupancyGrid


@dataclass(frozen=True)
class FloorPlanConfig:
    """Parameters of :func:`import_floorplan` (lengths in metres on the floor).

    Parameters
    ----------
    threshold
        Grey level (0..255) below which a pixel is ink; None: Otsu's
        threshold (the midpoint for a two-level image).
    invert
        Read the plan as light lines on a dark ground; None: decide from the
        image (ink is the minority).
    min_cell
        Plans whose pixels are finer than this are down-sampled by the
        largest integer factor that keeps cells at most this size [m].
    speck_size
        Ink components smaller than this on both sides are noise [m].
    mark_size
        Thin-stroked ink components smaller than this on both sides are text
        or symbols [m].
    mark_stroke
        Strokes at most this wide count as thin [m] (at least 1.5 pixels).
    hollow_fraction
        A small component whose holes fill at least this share of its outline
        is a hollow column or box, kept as an obstacle.
    gap_close
        Gaps between walls narrower than this close [m] (hollow walls, hatching).
    min_space_width
        Enclosed regions of ground narrower than this become wall [m].
    door_width_max
        Openings in the outside wall up to this wide are shut when separating
        the inside from the outside [m].
    outline_hole_area
        Only ink that encloses ground of at least this area [m²] (a room),
        and the largest connected piece of ink, outline a building:
        dimension lines, lettering and other line work beside the building
        do not shut the paper in.
    building_fraction
        Enclosed parts with at least this share of the largest one's area are
        buildings too (a campus plan); smaller ones (a boxed title) are not.
    building_size
        ``(min, max)`` plausible length [m] of the building's longer side; a
        scale that puts it outside this range is an error.
    typical_width
        ``(min, max)`` [m]: twice the 90th percentile of the free space's
        clearance (how wide the widest tenth of the rooms and corridors is)
        must lie in this range; a plan scaled so that they are narrower or
        wider is an error.
    """

    threshold: float | None = None
    invert: bool | None = None
    min_cell: float = 0.05
    speck_size: float = 0.15
    mark_size: float = 0.6
    mark_stroke: float = 0.1
    hollow_fraction: float = 0.6
    gap_close: float = 0.3
    min_space_width: float = 0.5
    door_width_max: float = 2.5
    outline_hole_area: float = 2.0
    building_fraction: float = 0.05
    building_size: tuple[float, float] = (2.0, 1000.0)
    typical_width: tuple[float, float] = (1.4, 100.0)

    def __post_init__(self) -> None:
        if self.threshold is not None and not 0.0 < float(self.threshold) <= 255.0:
            raise ConfigError(f"threshold must be a grey level in (0, 255], got {self.threshold!r}")
        for name in ("min_cell", "speck_size", "mark_size", "door_width_max"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and v > 0 and math.isfinite(v)):
                raise ConfigError(f"{name} must be a positive length [m], got {v!r}")
        for name in ("mark_stroke", "gap_close", "min_space_width"):
            v = getattr(self, name)
            if not (isinstance(v, int | float) and v >= 0 and math.isfinite(v)):
                raise ConfigError(f"{name} must be a length >= 0 [m], got {v!r}")
        if not (self.outline_hole_area > 0 and math.isfinite(self.outline_hole_area)):
            raise ConfigError(f"outline_hole_area must be a positive area [m²], got {self.outline_hole_area!r}")
        for name in ("hollow_fraction", "building_fraction"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ConfigError(f"{name} must lie in [0, 1], got {v!r}")
        lo, hi = (float(v) for v in self.building_size)
        if not 0.0 < lo < hi:
            raise ConfigError(f"building_size must be (min, max) with 0 < min < max, got {self.building_size!r}")
        object.__setattr__(self, "building_size", (lo, hi))
        lo, hi = (float(v) for v in self.typical_width)
        if not 0.0 < lo < hi:
            raise ConfigError(f"typical_width must be (min, max) with 0 < min < max, got {self.typical_width!r}")
        object.__setattr__(self, "typical_width", (lo, hi))


@dataclass(frozen=True, eq=False)
class FloorPlan:
    """A floor plan imported as a grid.

    Attributes
    ----------
    grid
        The navigable grid in the plan frame: free inside, walls occupied,
        outside unknown. ``grid.meta`` holds the import figures.
    plan_resolution
        Floor length [m] of one image pixel.
    downsample
        Image pixels per grid cell side.
    marks
        ``(rows, cols)`` bool, grid orientation: ink removed as not wall.
    footprint
        ``(rows, cols)`` bool, grid orientation: inside the building(s).
    image_shape
        ``(H, W)`` of the plan image [px].
    """

    grid: OccupancyGrid
    plan_resolution: float
    downsample: int
    marks: np.ndarray
    footprint: np.ndarray
    image_shape: tuple[int, int]
    stats: dict = field(default_factory=dict)

    def pixel_to_plan(self, xy_px) -> np.ndarray:
        """Plan-frame points ``(..., 2)`` [m] of image pixel coordinates ``(..., 2)`` ``(x right, y down)``."""
        p = np.asarray(xy_px, dtype=np.float64)
        h = self.image_shape[0]
        return np.stack([(p[..., 0] + 0.5) * self.plan_resolution, (h - p[..., 1] - 0.5) * self.plan_resolution], -1)


def resolution_from_scale_points(p1, p2, distance: float) -> float:
    """Metres per pixel from two image points ``(x, y)`` [px] that lie ``distance`` [m] apart on the floor."""
    a = np.asarray(p1, dtype=np.float64).reshape(-1)
    b = np.asarray(p2, dtype=np.float64).reshape(-1)
    if a.shape != (2,) or b.shape != (2,) or not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        raise ConfigError(f"scale points must be two (x, y) pixel positions, got {p1!r} and {p2!r}")
    d = float(distance)
    if not (d > 0 and math.isfinite(d)):
        raise ConfigError(f"the distance between the scale points must be a positive length [m], got {distance!r}")
    px = math.hypot(*(b - a))
    if px < 1.0:
        raise ConfigError(f"the scale points {tuple(a)} and {tuple(b)} are less than a pixel apart")
    return d / px


def read_plan_image(path: str | Path) -> np.ndarray:
    """Grey levels ``(H, W)`` (float) on 0..255 of a plan image (transparent pixels read as paper).

    Raises
    ------
    FloorPlanError
        The file is missing or not an image Pillow or OpenCV can read.
    """
    path = Path(path)
    if not path.is_file():
        raise FloorPlanError(f"{path}: no such plan image")
    from toponav.maps.image_limits import check_image_size, cv2_imread

    check_image_size(path, FloorPlanError)
    try:
        from PIL import Image

        with Image.open(path) as im:
            im.load()
            if im.mode in ("I;16", "I;16B", "I;16L", "I;16N", "I"):
                a = np.asarray(im).astype(np.float64)
                return a * (255.0 / max(float(a.max()), 1.0)) if a.max() > 255 else a
            if im.mode in ("1", "L", "RGB", "CMYK", "YCbCr") or (im.mode == "P" and "transparency" not in im.info):
                return np.asarray(im.convert("L"), dtype=np.float32)
            la = np.asarray(im.convert("LA"), dtype=np.float32)
    except Exception:  # noqa: BLE001 - any decoder failure: let OpenCV try
        import cv2

        arr = cv2_imread(path, cv2.IMREAD_GRAYSCALE, FloorPlanError)
        if arr is None:
            raise FloorPlanError(f"{path}: not an image that Pillow or OpenCV can read") from None
        return arr.astype(np.float64)
    alpha = la[..., 1] / 255.0
    return la[..., 0] * alpha + 255.0 * (1.0 - alpha)


def _as_grey(image) -> tuple[np.ndarray, str]:
    if isinstance(image, str | Path):
        return read_plan_image(image), str(image)
    a = np.asarray(image)
    if a.ndim == 3 and a.shape[2] in (3, 4):
        g = a[..., :3].astype(np.float64) @ np.array([0.299, 0.587, 0.114])
        if a.shape[2] == 4:
            al = a[..., 3].astype(np.float64) / 255.0
            g = g * al + 255.0 * (1.0 - al)
        a = g
    elif a.ndim == 3 and a.shape[2] == 1:
        a = a[..., 0]
    if a.ndim != 2 or min(a.shape) < 2:
        raise FloorPlanError(f"a plan image must be (H, W) grey or (H, W, 3|4) colour, got shape {a.shape}")
    if a.dtype == bool:
        a = np.where(a, 255.0, 0.0)
    a = a.astype(np.float32)
    if not np.all(np.isfinite(a)):
        raise FloorPlanError("the plan image holds non-finite values")
    return a, "array"


PHOTO_ENTROPY_BITS = 3.5
"""A plan image is a photograph when its grey-level entropy (32 levels) reaches this [bits] ..."""
PHOTO_PAPER_SHARE = 0.5
"""... and less than this share of its pixels lies in its 3 most common grey levels (paper, ink, grey) ..."""
PHOTO_STROKE_SHARE = 0.35
"""... and less than this share of its edge pixels lies on long straight strokes (walls).

Measured (docs/floorplans.md): the plans of the shared data and the bundled worlds, also as
JPEG and as simulated scans, have an entropy <= 2.7 bits (3.7 for CMU Wean Hall's grey
occupancy map) and a paper share >= 0.78 (0.50); skimage's photographs (coffee, astronaut,
camera, chelsea, rocket, grass, gravel, coins, page, immunohistochemistry) >= 3.6 bits and <= 0.42."""


def plan_image_statistics(grey: np.ndarray) -> dict:
    """What tells a drawn plan from a photograph, on a grey image ``(H, W)`` of levels 0..255.

    Returns ``entropy_bits`` (of the 32-level histogram after a 3 x 3 median,
    which a scan's noise and JPEG ringing barely move), ``paper_share`` (share
    of the pixels in the 3 most common of those levels) and ``stroke_share``
    (share of the Canny edge pixels on straight segments at least 2 % of the
    image's longer side long, probabilistic Hough). Images are measured at
    most 1000 px on their longer side.
    """
    import cv2

    g = np.clip(np.rint(np.asarray(grey, dtype=np.float64)), 0, 255).astype(np.uint8)
    H, W = g.shape
    scale = 1000.0 / max(H, W)
    if scale < 1.0:
        g = cv2.resize(g, (max(2, int(W * scale)), max(2, int(H * scale))), interpolation=cv2.INTER_AREA)
    m = cv2.medianBlur(g, 3)
    hist = np.bincount((m >> 3).ravel(), minlength=32).astype(np.float64)
    p = hist[hist > 0] / hist.sum()
    entropy = float(-(p * np.log2(p)).sum())
    paper = float(np.sort(hist)[-3:].sum() / hist.sum())
    edges = cv2.Canny(g, 50, 150)
    n_edges = int(np.count_nonzero(edges))
    stroke = 0.0
    if n_edges:
        length = max(15, int(0.02 * max(g.shape)))
        lines = cv2.HoughLinesP(edges, 1, np.pi / 180, threshold=length // 2, minLineLength=length, maxLineGap=1)
        on = np.zeros_like(edges)
        if lines is not None:
            for x1, y1, x2, y2 in lines.reshape(-1, 4):
                cv2.line(on, (int(x1), int(y1)), (int(x2), int(y2)), 255, 3)
        stroke = float(np.count_nonzero(edges & on)) / n_edges
    return {"entropy_bits": entropy, "paper_share": paper, "stroke_share": stroke}


def photo_reason(stats: dict) -> str | None:
    """Why an image with :func:`plan_image_statistics` ``stats`` looks like a photograph, or ``None``."""
    e, paper, stroke = stats["entropy_bits"], stats["paper_share"], stats["stroke_share"]
    if e >= PHOTO_ENTROPY_BITS and paper < PHOTO_PAPER_SHARE and stroke < PHOTO_STROKE_SHARE:
        return (
            f"it looks like a photograph, not a drawn floor plan: grey-level entropy {e:.2f} bits"
            f" (plans < {PHOTO_ENTROPY_BITS:g}), {100 * paper:.0f} % of the pixels in its 3 main grey levels"
            f" (plans >= {100 * PHOTO_PAPER_SHARE:.0f} %), {100 * stroke:.0f} % of its edges on long straight"
            f" strokes (plans >= {100 * PHOTO_STROKE_SHARE:.0f} %)"
        )
    return None


def import_floorplan(
    image,
    resolution: float | None = None,
    *,
    scale_points=None,
    config: FloorPlanConfig | None = None,
    force: bool = False,
) -> FloorPlan:
    """Read a floor plan and clean it into a navigable grid.

    Parameters
    ----------
    image
        Path of the plan image, or its pixels: ``(H, W)`` grey on 0..255,
        ``(H, W, 3|4)`` RGB(A) uint8, or ``(H, W)`` bool (True = paper).
        Row 0 is the top of the plan.
    resolution
        Floor length [m] of one pixel.
    scale_points
        Instead of ``resolution``: ``(x1, y1, x2, y2, distance)``, two image
        points [px] (x right, y down) and their distance on the floor [m],
        e.g. the ends of the scale bar.
    config
        Cleaning parameters.
    force
        Import an image that looks like a photograph (:func:`photo_reason`) anyway.

    Returns
    -------
    FloorPlan
        The grid (origin ``(0, 0, 0)`` at the image's lower-left corner) and
        what the cleaning removed.

    Raises
    ------
    ConfigError
        Neither or both of ``resolution`` and ``scale_points``, or bad values.
    FloorPlanError
        Unreadable image; an image that looks like a photograph (unless
        ``force``); no walls; at this scale the building is
        implausibly small or large (``config.building_size``), or its rooms
        and corridors implausibly narrow or wide (``config.typical_width``);
        no free space inside the building.
    """
    cfg = config or FloorPlanConfig()
    if (resolution is None) == (scale_points is None):
        raise ConfigError("give the plan's scale either as resolution [m/pixel] or as scale points, not both")
    if scale_points is not None:
        sp = [float(v) for v in scale_points]
        if len(sp) != 5:
            raise ConfigError(f"scale points must be (x1, y1, x2, y2, distance), got {scale_points!r}")
        res = resolution_from_scale_points(sp[:2], sp[2:4], sp[4])
    else:
        res = float(resolution)
        if not (res > 0 and math.isfinite(res)):
            raise ConfigError(f"resolution must be a positive length per pixel [m], got {resolution!r}")
    grey, source = _as_grey(image)
    H, W = grey.shape
    longest = max(H, W) * res
    lo, hi = cfg.building_size
    if longest < lo:
        raise FloorPlanError(
            f"{source}: at {res:.4g} m/pixel the whole {W} x {H} px plan is {W * res:.3g} x {H * res:.3g} m,"
            f" smaller than a building ({lo:g} m at least); check the scale"
        )

    looks = plan_image_statistics(grey)
    reason = photo_reason(looks)
    if reason is not None and not force:
        raise FloorPlanError(f"{source}: {reason}; import it anyway with --force (force=True)")

    ink, threshold, inverted = K.binarise(grey, cfg.threshold, cfg.invert)
    k = max(1, int(cfg.min_cell / res + 1e-9))
    ink = K.max_pool(ink, k)
    cell = res * k
    if not ink.any():
        raise FloorPlanError(f"{source}: the plan holds no walls (no pixel darker than grey level {threshold:.0f})")

    def px(length: float) -> float:
        return length / cell

    marks = K.remove_marks(
        ink,
        speck_px=px(cfg.speck_size),
        mark_px=px(cfg.mark_size),
        stroke_px=max(px(cfg.mark_stroke), 1.5),
        hollow_fraction=cfg.hollow_fraction,
    )
    walls = ink & ~marks
    if not walls.any():
        raise FloorPlanError(f"{source}: everything drawn on the plan is text or specks at {res:.4g} m/pixel")
    walls = K.close_gaps(walls, 0.5 * px(cfg.gap_close))
    footprint, buildings = K.building_footprint(
        walls,
        0.5 * px(cfg.door_width_max),
        cfg.building_fraction,
        hole_px=cfg.outline_hole_area / (cell * cell),
    )
    if buildings == 0:
        raise FloorPlanError(f"{source}: no enclosed building found on the plan")
    rr, cc = np.nonzero(footprint)
    size = ((rr.max() - rr.min() + 1) * cell, (cc.max() - cc.min() + 1) * cell)
    if not lo <= max(size) <= hi:
        raise FloorPlanError(
            f"{source}: at {res:.4g} m/pixel the building is {size[1]:.3g} x {size[0]:.3g} m, implausibly"
            f" {'small' if max(size) < lo else 'large'} (its longer side should be {lo:g}..{hi:g} m); check the scale"
        )
    walls &= footprint
    as_wall, as_outside = K.fill_enclosed(walls, footprint, px(cfg.min_space_width))
    walls |= as_wall
    footprint &= ~as_outside
    free = footprint & ~walls
    if not free.any():
        raise FloorPlanError(
            f"{source}: at {res:.4g} m/pixel the building has no free space inside its walls; check the scale"
        )
    # Twice the 90th percentile of the clearance: how wide the widest tenth of the free space is.
    clear = K.inside_width(free)[free]
    typical = 2.0 * float(np.percentile(clear, 90)) * cell
    if not cfg.typical_width[0] <= typical <= cfg.typical_width[1]:
        narrow = typical < cfg.typical_width[0]
        raise FloorPlanError(
            f"{source}: at {res:.4g} m/pixel the rooms and corridors are implausibly"
            f" {'narrow' if narrow else 'wide'}: the widest tenth of the free space is {typical:.3g} m across"
            f" ({cfg.typical_width[0]:g}..{cfg.typical_width[1]:g} m expected); check the scale"
        )

    data = np.full(walls.shape, UNKNOWN, dtype=np.int8)
    data[free] = 0
    data[walls & footprint] = OCCUPIED
    # Image row 0 is the top; grid row 0 is at the origin (lowest y).
    pad_h = walls.shape[0] * k - H
    origin_y = -pad_h * res  # a padded bottom row of cells hangs below the image
    geometry = GridGeometry(cell, (0.0, origin_y, 0.0), walls.shape)
    stats = {
        "source": source,
        "plan_resolution": res,
        "downsample": k,
        "threshold": threshold,
        "inverted": inverted,
        "image_shape": [H, W],
        "buildings": buildings,
        "building_size": [float(size[1]), float(size[0])],
        "mark_pixels": int(marks.sum()),
        "free_area": float(free.sum() * cell * cell),
        "typical_width": typical,
        "looks": looks,
        "forced": bool(reason is not None and force),
        "config": _plain(asdict(cfg)),
    }
    grid = OccupancyGrid(data[::-1].copy(), geometry, meta=dict(stats))
    marks_g = np.ascontiguousarray(marks[::-1])
    foot_g = np.ascontiguousarray(footprint[::-1])
    for m in (marks_g, foot_g):
        m.setflags(write=False)
    return FloorPlan(grid, res, k, marks_g, foot_g, (H, W), stats)


def _plain(d: dict) -> dict:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}
