"""Sketch import (illumination, specks, gap bridging, inside / outside) and the dominant wall direction."""

from __future__ import annotations

import math
from collections.abc import Callable

import cv2
import numpy as np
import pytest

from toponav.core.errors import ConfigError, MapFormatError
from toponav.maps.grid import OccupancyGrid
from toponav.maps.sketch import SketchConfig, dominant_direction, import_sketch, read_sketch_image, sketch_from_image

T = 4  # drawn stroke thickness [px]
# Pixel size of the three-rooms drawings: their pen gaps (up to 3 T = 12 px) are 0.3 m, narrower than
# any robot; at 0.05 m/px they would be 0.6 m openings, which the import must leave open.
RES3 = 0.025
SIZE = (440, 520)  # (H, W) of the synthetic pictures


class Drawing:
    """A picture of walls given in a drawing plane (x right, y up) [px], rotated by ``angle_deg``
    counter-clockwise about ``centre`` and placed at the middle of the image."""

    def __init__(self, angle_deg: float, centre: tuple[float, float], size=SIZE, paper: int = 235):
        self.h, self.w = size
        self.a = math.radians(angle_deg)
        self.centre = np.asarray(centre, float)
        self.img = np.full(size, paper, np.uint8)

    def to_image(self, p) -> np.ndarray:
        """Image ``(col, row)`` (row 0 = top) of drawing points ``(N, 2)``."""
        p = np.atleast_2d(np.asarray(p, float)) - self.centre
        c, s = math.cos(self.a), math.sin(self.a)
        x = c * p[:, 0] - s * p[:, 1] + self.w / 2
        y = s * p[:, 0] + c * p[:, 1] + self.h / 2
        return np.stack([x, self.h - 1 - y], axis=1)

    def cell(self, p) -> tuple[int, int]:
        """Grid cell ``(row, col)`` (row 0 = bottom of the picture) of one drawing point."""
        col, row = np.round(self.to_image(p)[0]).astype(int)
        return self.h - 1 - row, col

    def wall(self, p0, p1, rng, gaps=(), amp: float = 1.5):
        """A wobbly stroke from ``p0`` to ``p1`` with visible gaps ``(centre along the wall, width)`` [px]."""
        p0, p1 = np.asarray(p0, float), np.asarray(p1, float)
        length = float(np.linalg.norm(p1 - p0))
        d = (p1 - p0) / length
        cuts = [0.0]
        for g0, width in sorted(gaps):  # thick lines have round caps of radius T / 2
            cuts += [g0 - (width + T) / 2, g0 + (width + T) / 2]
        cuts.append(length)
        for a, b in zip(cuts[::2], cuts[1::2], strict=True):
            self._stroke(p0 + a * d, p0 + b * d, rng, amp)

    def _stroke(self, p0, p1, rng, amp):
        length = float(np.linalg.norm(p1 - p0))
        s = np.linspace(0.0, 1.0, max(2, int(length / 6) + 1))
        d = (p1 - p0) / length
        normal = np.array([-d[1], d[0]])
        ph = rng.uniform(0, 2 * np.pi, 2)
        f = rng.uniform(0.02, 0.05, 2)
        off = amp * (0.6 * np.sin(f[0] * s * length + ph[0]) + 0.4 * np.sin(2.3 * f[1] * s * length + ph[1]))
        off[0] = off[-1] = 0.0
        pts = p0 + s[:, None] * (p1 - p0) + off[:, None] * normal
        ip = np.round(self.to_image(pts) * 16).astype(np.int32)
        cv2.polylines(self.img, [ip.reshape(-1, 1, 2)], False, int(rng.integers(30, 70)), T, cv2.LINE_AA, shift=4)

    def photographed(self, rng, specks: int = 200) -> np.ndarray:
        """Pencil specks, a lighting gradient (paper down to ~50 %) and sensor noise."""
        out = self.img.copy()
        for _ in range(specks):
            xy = (int(rng.integers(0, self.w)), int(rng.integers(0, self.h)))
            cv2.circle(out, xy, int(rng.integers(1, 3)), int(rng.integers(60, 150)), -1)
        yy, xx = np.mgrid[0 : self.h, 0 : self.w]
        light = 1.0 - 0.35 * xx / self.w - 0.15 * yy / self.h
        return np.clip(out * light + rng.normal(0.0, 6.0, out.shape), 0, 255).astype(np.uint8)


def three_rooms(angle_deg: float, seed: int) -> tuple[Drawing, np.ndarray]:
    """Rooms A | B | C (each 120 x 160 px) in a row; a door of 8 stroke widths between A and B;
    pen gaps of 1 to 3 stroke widths everywhere else (outer walls and the B | C wall)."""
    rng = np.random.default_rng(seed)
    d = Drawing(angle_deg, (180, 80))
    d.wall((0, 0), (360, 0), rng, [(40, 1 * T), (200, 2 * T)])
    d.wall((0, 160), (360, 160), rng, [(100, 3 * T), (300, 2 * T)])
    d.wall((0, 0), (0, 160), rng, [(80, 3 * T)])
    d.wall((360, 0), (360, 160), rng, [(60, 1 * T)])
    d.wall((120, 0), (120, 160), rng, [(80, 8 * T)])  # the door
    d.wall((240, 0), (240, 160), rng, [(50, 3 * T), (120, 2 * T)])
    return d, d.photographed(rng)


def free_labels(grid: OccupancyGrid) -> np.ndarray:
    return cv2.connectedComponents(grid.free.astype(np.uint8), connectivity=4)[1]


# ---------------------------------------------------------------------------------------------
# import


@pytest.mark.parametrize(("angle", "seed"), [(12.0, 0), (-33.0, 1), (0.0, 2)])
def test_rooms_stay_closed_door_stays_open_outside_unknown(angle, seed):
    d, img = three_rooms(angle, seed)
    grid = sketch_from_image(img, RES3)
    assert grid.shape == img.shape
    assert grid.geometry.resolution == RES3 and grid.geometry.origin == (0.0, 0.0, 0.0)
    assert 3.0 <= grid.meta["stroke_width_px"] <= 8.0
    lab = free_labels(grid)
    a, b, c = (lab[d.cell(p)] for p in [(60, 80), (180, 80), (300, 80)])
    assert a != 0 and c != 0
    assert a == b == lab[d.cell((120, 80))]  # through the door
    assert c != a  # the B | C wall with its pen gaps holds
    sizes = np.bincount(lab.ravel())[1:]
    assert (sizes > 500).sum() == 2  # A + B, and C: nothing leaks, nothing splits
    for p in [(-30, 80), (180, -40), (180, 200), (400, 80)]:
        assert grid.data[d.cell(p)] == -1  # outside the drawing
    assert grid.unknown[0, 0] and grid.unknown[-1, -1]
    # specks are gone: the interiors are free well away from the walls
    xs, ys = np.meshgrid(np.arange(12, 349, 6.0), np.arange(12, 149, 6.0))
    pts = np.stack([xs.ravel(), ys.ravel()], 1)
    pts = pts[np.min(np.abs(pts[:, :1] - np.array([[120.0, 240.0]])), axis=1) > 12]
    cells = np.array([d.cell(p) for p in pts])
    assert grid.free[cells[:, 0], cells[:, 1]].mean() > 0.99
    # every wall is occupied along its length (the door excepted)
    for p in [(0, 30), (200, 0), (240, 100), (360, 130), (300, 160)]:
        r, col = d.cell(p)
        assert grid.occupied[r - 2 : r + 3, col - 2 : col + 3].any()
    assert not grid.occupied[d.cell((120, 80))]


def _outline_with_door(res: float, door_m: float, pen_skip_m: float) -> tuple[np.ndarray, Callable]:
    """Two 6 x 5 m rooms drawn with 2 px strokes at ``res`` m/px: a door of ``door_m`` in the wall between
    them (edge to edge), a pen skip of ``pen_skip_m`` in the outer wall."""
    px = lambda v: int(round(v / res))  # noqa: E731
    w, h, o = px(12.0), px(5.0), 20
    img = np.full((h + 2 * o, w + 2 * o), 255, np.uint8)

    def line(x0, y0, x1, y1):
        cv2.line(img, (o + px(x0), o + px(y0)), (o + px(x1), o + px(y1)), 0, 2)

    line(0, 0, 12, 0), line(0, 5, 12, 5), line(12, 0, 12, 5)
    line(0, 0, 0, 2.5 - pen_skip_m / 2), line(0, 2.5 + pen_skip_m / 2, 0, 5)
    half = door_m / 2 + res  # the 2 px stroke reaches a pixel past its end point
    line(6, 0, 6, 2.5 - half), line(6, 2.5 + half, 6, 5)
    return img, lambda x, y: (img.shape[0] - 1 - (o + px(y)), o + px(x))


@pytest.mark.parametrize("res", [0.05, 0.1])
def test_a_door_the_robot_fits_through_stays_open(res):
    """A 0.6 m door in a thin-stroke outline stays open at the import's resolution (it used to be
    bridged, as four stroke widths were more than the door), and the rooms stay connected after
    eroding the free space by 0.2 m; a pen skip narrower than any robot is still closed."""
    img, cell = _outline_with_door(res, 0.6, 0.15)
    grid = sketch_from_image(img, res)
    assert grid.meta["bridge_px"] * res < SketchConfig().keep_open
    lab = free_labels(grid)
    left, right = lab[cell(3.0, 2.5)], lab[cell(9.0, 2.5)]
    assert left != 0 and left == right
    assert grid.data[cell(-0.5, 2.5)] == -1  # the pen skip held: outside is outside
    r = int(round(0.2 / res))
    eroded = cv2.erode(grid.free.astype(np.uint8), cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1)))
    lab2 = cv2.connectedComponents(eroded, connectivity=8)[1]
    assert lab2[cell(3.0, 2.5)] != 0 and lab2[cell(3.0, 2.5)] == lab2[cell(9.0, 2.5)]


def test_keep_open_bounds_the_bridged_gap():
    """``keep_open`` caps the bridged gap whatever the stroke width: 0 closes nothing longer than 1 px."""
    img, cell = _outline_with_door(0.05, 0.6, 0.15)
    with pytest.raises(ConfigError):
        SketchConfig(keep_open=0.0)
    wide = sketch_from_image(img, 0.05, config=SketchConfig(keep_open=2.0, bridge_factor=10.0))
    assert wide.meta["bridge_px"] * 0.05 > 0.6
    lab = free_labels(wide)
    assert lab[cell(3.0, 2.5)] != lab[cell(9.0, 2.5)]  # with the cap lifted the door is bridged


def test_grid_row_zero_is_the_bottom_of_the_picture():
    rng = np.random.default_rng(3)
    d = Drawing(0.0, (180, -60))  # one room, in the upper part of the picture
    for p0, p1 in [((0, 0), (360, 0)), ((0, 160), (360, 160)), ((0, 0), (0, 160)), ((360, 0), (360, 160))]:
        d.wall(p0, p1, rng)
    grid = sketch_from_image(d.img, 0.1, source="room.png")
    rows = np.nonzero(grid.free.any(axis=1))[0]
    assert rows.min() > grid.shape[0] // 2  # free space high up in the grid = top of the picture
    assert np.array_equal(grid.data[::-1], sketch_from_image(d.img[::-1], 0.1).data)
    assert grid.meta["source"] == "room.png"


def test_photographed_sheet_on_a_dark_table():
    """The blank margin of the sheet, enclosed by the dark table, is outside the drawing too."""
    d, img = three_rooms(8.0, 5)
    photo = img.copy()
    photo[:45], photo[-45:], photo[:, :50], photo[:, -50:] = 25, 25, 25, 25
    grid = sketch_from_image(photo, RES3)
    lab = free_labels(grid)
    assert lab[d.cell((60, 80))] == lab[d.cell((180, 80))] != lab[d.cell((300, 80))]
    assert (np.bincount(lab.ravel())[1:] > 500).sum() == 2
    for p in [(-30, 80), (180, -40), (180, 200)]:  # on the sheet, outside the drawing
        assert grid.data[d.cell(p)] == -1
    assert grid.data[10, 10] == -1 and grid.data[220, 5] == -1  # the table


def test_import_from_files_grey_rgba_16bit(tmp_path):
    d, img = three_rooms(5.0, 4)
    ref = sketch_from_image(img, RES3)
    grey_png = tmp_path / "sketch.png"
    cv2.imwrite(str(grey_png), img)
    assert np.array_equal(read_sketch_image(grey_png), img)
    g = import_sketch(grey_png, RES3)
    assert np.array_equal(g.data, ref.data) and g.meta["source"] == str(grey_png)

    # an app drawing: strokes opaque, canvas transparent (its colour is black, and must read as paper)
    rgba = np.zeros(img.shape + (4,), np.uint8)
    rgba[..., 3] = np.clip((235.0 - d.img) * 255.0 / 200.0, 0, 255).astype(np.uint8)
    app = tmp_path / "app.png"
    cv2.imwrite(str(app), rgba)
    grey = read_sketch_image(app)
    assert grey.dtype == np.uint8 and grey.shape == img.shape
    assert grey[0, 0] == 255 and grey.min() < 80
    lab = free_labels(import_sketch(app, RES3))
    assert lab[d.cell((60, 80))] == lab[d.cell((180, 80))] != lab[d.cell((300, 80))]

    deep = tmp_path / "deep.png"
    cv2.imwrite(str(deep), img.astype(np.uint16) * 257)
    assert np.array_equal(read_sketch_image(deep), img)


# ---------------------------------------------------------------------------------------------
# dominant direction


@pytest.mark.parametrize("angle", [17.0, -33.0, 5.0, 80.0])
def test_dominant_direction_of_a_rotated_sketch(angle):
    """Three rooms 150 x 90 px in a row: the long walls (900 px) outweigh the short ones (360 px),
    so the answer is unique mod pi; checked through the import, so the picture's flip is covered."""
    rng = np.random.default_rng(int(angle) % 7)
    d = Drawing(angle, (225, 45), size=(480, 560))
    d.wall((0, 0), (450, 0), rng, [(200, 2 * T)], amp=2.5)
    d.wall((0, 90), (450, 90), rng, amp=2.5)
    for x in (0, 150, 300, 450):
        d.wall((x, 0), (x, 90), rng, [(45, 8 * T)] if x == 150 else (), amp=2.5)
    grid = sketch_from_image(d.photographed(rng), 0.05)
    got = dominant_direction(grid)
    assert -math.pi / 2 <= got < math.pi / 2
    err = (math.degrees(got) - angle + 90.0) % 180.0 - 90.0
    assert abs(err) < 2.0


def test_dominant_direction_on_a_mask_is_in_the_grid_frame():
    mask = np.zeros((200, 300), bool)
    img = np.zeros_like(mask, dtype=np.uint8)
    cv2.line(img, (20, 30), (270, 130), 1, 3)  # (col, row): rises with the row index = grid y
    cv2.line(img, (40, 150), (100, 170), 1, 3)  # a shorter one, other direction
    mask[img > 0] = True
    want = math.atan2(100, 250)
    assert dominant_direction(mask) == pytest.approx(want, abs=math.radians(1.5))
    assert dominant_direction(mask[::-1]) == pytest.approx(-want, abs=math.radians(1.5))
    grid = OccupancyGrid.from_masks(mask, 0.1)
    assert dominant_direction(grid) == dominant_direction(mask)


def test_dominant_direction_vertical_walls_wrap_to_minus_half_pi():
    mask = np.zeros((200, 200), bool)
    mask[10:190, 50:53] = True
    mask[10:190, 140:143] = True
    got = dominant_direction(mask, clusters=1)
    assert -math.pi / 2 <= got < -math.pi / 2 + math.radians(1.0)


def test_dominant_direction_errors():
    with pytest.raises(MapFormatError, match="no line segments") as e:
        dominant_direction(np.zeros((100, 100), bool))
    assert "\n" not in str(e.value)
    dots = np.zeros((100, 100), bool)
    dots[::10, ::10] = True
    with pytest.raises(MapFormatError, match="no line segments"):
        dominant_direction(dots)
    with pytest.raises(ConfigError, match="clusters"):
        dominant_direction(np.eye(50, dtype=bool), clusters=0)
    with pytest.raises(MapFormatError, match="2-D"):
        dominant_direction(np.zeros(10, bool))


# ---------------------------------------------------------------------------------------------
# errors


def _one_line(err: pytest.ExceptionInfo, source: str) -> str:
    msg = str(err.value)
    assert "\n" not in msg
    assert source in msg
    return msg


@pytest.mark.parametrize(
    ("image", "expect"),
    [
        (np.zeros((0, 0), np.uint8), "empty image"),
        (np.zeros((5, 0), np.uint8), "empty image"),
        (np.full((120, 160), 255, np.uint8), "no strokes found"),
        (np.full((120, 160), 128, np.uint8), "no strokes found"),
        (np.clip(np.random.default_rng(0).normal(230, 4, (120, 160)), 0, 255).astype(np.uint8), "no strokes found"),
        (np.zeros((120, 160), np.uint8), "no free space"),
    ],
    ids=["0x0", "5x0", "white", "grey", "noise", "black"],
)
def test_images_without_a_sketch_are_refused(image, expect):
    with pytest.raises(MapFormatError, match=expect) as e:
        sketch_from_image(image, 0.05, source="paper.jpg")
    _one_line(e, "paper.jpg")


def test_mostly_ink_is_no_free_space():
    img = np.full((200, 200), 30, np.uint8)
    for k in range(6):
        cv2.circle(img, (30 + 28 * k, 100), 6, 240, -1)
    with pytest.raises(MapFormatError, match="no free space") as e:
        sketch_from_image(img, 0.05, source="blot.png")
    _one_line(e, "blot.png")


def test_open_drawing_has_no_enclosed_free_space():
    img = np.full((200, 200), 240, np.uint8)
    cv2.line(img, (20, 100), (180, 100), 20, 4)
    cv2.polylines(img, [np.array([[30, 30], [170, 30], [170, 80]], np.int32)], False, 20, 4)
    with pytest.raises(MapFormatError, match="no enclosed free space") as e:
        sketch_from_image(img, 0.05, source="lines.png")
    _one_line(e, "lines.png")


@pytest.mark.parametrize("res", [0.0, -0.1, float("nan"), float("inf"), "a lot"])
def test_bad_resolution(res):
    img = np.full((50, 50), 255, np.uint8)
    with pytest.raises(ConfigError, match="approx_resolution") as e:
        sketch_from_image(img, res, source="s.png")
    _one_line(e, "s.png")


def test_missing_or_unreadable_file(tmp_path):
    missing = tmp_path / "nope.png"
    with pytest.raises(MapFormatError, match="no such") as e:
        import_sketch(missing, 0.05)
    _one_line(e, str(missing))
    text = tmp_path / "notes.png"
    text.write_text("not an image\n")
    with pytest.raises(MapFormatError, match="not an image") as e:
        read_sketch_image(text)
    _one_line(e, str(text))
    empty = tmp_path / "empty.png"
    empty.write_bytes(b"")
    with pytest.raises(MapFormatError) as e:
        import_sketch(empty, 0.05)
    _one_line(e, str(empty))
    with pytest.raises(MapFormatError, match="folder") as e:
        read_sketch_image(tmp_path)
    _one_line(e, str(tmp_path))
