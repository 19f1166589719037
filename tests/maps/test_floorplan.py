"""Floor-plan import: binarising, removing text and marks, inside / outside, scale checks, real plans."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest
from PIL import Image

from toponav.core.errors import ConfigError, FloorPlanError
from toponav.maps.floorplan import (
    FloorPlanConfig,
    import_floorplan,
    read_plan_image,
    resolution_from_scale_points,
)

SHARED_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"
PLANS = SHARED_DATA / "stage-floorplans"

RES = 0.05  # m per pixel of the synthetic plan
W_M, H_M = 24.0, 17.0
FONT = cv2.FONT_HERSHEY_SIMPLEX


def px(x_m: float, y_m: float) -> tuple[int, int]:
    """Image pixel (col, row) of plan point (x, y) [m], y up."""
    return int(round(x_m / RES)), int(round((H_M - y_m) / RES)) - 1


def _rect(img, x0, y0, x1, y1, value=0, thickness=-1):
    cv2.rectangle(img, px(x0, y0), px(x1, y1), value, thickness)


def synthetic_plan() -> tuple[np.ndarray, dict]:
    """A 24 x 17 m sheet at 5 cm/pixel.

    The building spans (2, 3)-(20, 13) m: a corridor along the bottom, two
    rooms above it, each entered by a 0.9 m door; room and corridor labels
    inside; outside, a title, a 5 m scale bar with its figures and a
    dimension line 1.2 m beside the building with its figure.
    """
    img = np.full((int(H_M / RES), int(W_M / RES)), 255, np.uint8)
    t = 0.2
    _rect(img, 2, 3, 20, 3 + t)
    _rect(img, 2, 13 - t, 20, 13)
    _rect(img, 2, 3, 2 + t, 13)
    _rect(img, 20 - t, 3, 20, 13)
    _rect(img, 2, 5.4, 5.5, 5.6)  # corridor wall, doors at x 5.5..6.4 and 14.5..15.4
    _rect(img, 6.4, 5.4, 14.5, 5.6)
    _rect(img, 15.4, 5.4, 20, 5.6)
    _rect(img, 10.9, 5.6, 11.1, 13)  # between the rooms
    text_inside = {"ROOM 101": (4.5, 9.0), "LAB 102": (14.0, 10.5), "CORRIDOR": (9.0, 4.2)}
    for s, xy in text_inside.items():
        cv2.putText(img, s, px(*xy), FONT, 0.3, 0, 1, cv2.LINE_AA)
    cv2.putText(img, "FLOOR 1", px(3.0, 14.6), FONT, 1.2, 0, 3, cv2.LINE_AA)
    _rect(img, 2, 1.0, 7, 1.3, 0, 1)
    for k in range(0, 5, 2):
        _rect(img, 2 + k, 1.0, 3 + k, 1.3)
    cv2.putText(img, "0", px(1.9, 0.4), FONT, 0.3, 0, 1, cv2.LINE_AA)
    cv2.putText(img, "5 m", px(6.8, 0.4), FONT, 0.3, 0, 1, cv2.LINE_AA)
    cv2.line(img, px(21.2, 3), px(21.2, 13), 0, 1)
    for y in (3, 13):
        cv2.line(img, px(20.9, y), px(21.5, y), 0, 1)
    cv2.putText(img, "10.00", px(21.4, 8.0), FONT, 0.3, 0, 1, cv2.LINE_AA)
    info = {"text_inside": text_inside, "scale_bar": (px(2, 1.15), px(7, 1.15), 5.0)}
    return img, info


def _cells(grid, xy) -> tuple[int, int]:
    r, c = grid.geometry.world_to_cell(np.asarray(xy, dtype=float))
    return int(r), int(c)


def _box(grid, x0, y0, x1, y1) -> tuple[slice, slice]:
    r0, c0 = _cells(grid, (x0, y0))
    r1, c1 = _cells(grid, (x1, y1))
    return slice(r0, r1 + 1), slice(c0, c1 + 1)


@pytest.fixture(scope="module")
def plan():
    img, info = synthetic_plan()
    return import_floorplan(img, RES), img, info


def test_text_scale_bar_and_dimensions_removed(plan):
    fp, img, info = plan
    g = fp.grid
    # The text was drawn: ink there in the image, but the grid is free under every label.
    for s, (x, y) in info["text_inside"].items():
        (w, h), _ = cv2.getTextSize(s, FONT, 0.3, 1)
        box = _box(g, x, y, x + w * RES, y + h * RES)
        assert img[::-1][box].min() < 128, s
        assert g.free[box].all(), f"label {s!r} left obstacles in the grid"
        assert fp.marks[box].any()
    # Outside the building nothing is free or occupied: title, scale bar, dimension line, paper.
    for x0, y0, x1, y1 in [(2, 0.2, 7.5, 1.5), (2.5, 13.5, 12, 16.5), (20.5, 2.5, 23.5, 13.5), (0, 0, 24, 2.5)]:
        box = _box(g, x0, y0, x1, y1)
        assert g.unknown[box].all(), (x0, y0, x1, y1)
    assert fp.stats["building_size"] == pytest.approx([18.0, 10.0], abs=0.15)
    assert fp.stats["buildings"] == 1


def test_walls_and_doors_kept(plan):
    fp, _img, _info = plan
    g = fp.grid
    for xy in [(2.1, 8.0), (19.9, 8.0), (10.0, 3.1), (10.0, 12.9), (11.0, 9.0), (9.0, 5.5)]:
        r, c = _cells(g, xy)
        assert g.occupied[r, c], xy
    for xy in [(5.95, 5.5), (14.95, 5.5), (6.0, 9.0), (16.0, 9.0), (10.0, 4.3)]:
        r, c = _cells(g, xy)
        assert g.free[r, c], xy
    # The doors keep the inside one connected free space.
    n, _lab = cv2.connectedComponents(g.free.astype(np.uint8), connectivity=4)
    assert n - 1 == 1
    assert g.free.sum() * g.resolution**2 == pytest.approx(17.6 * 9.6 - 18 * 0.2 - 7.4 * 0.2 + 0.4, rel=0.03)


def test_plan_frame_and_scale_points(plan):
    fp, img, info = plan
    g = fp.grid
    assert g.geometry.origin == (0.0, 0.0, 0.0)
    assert g.shape == img.shape
    # Pixel (col, row) -> plan (x, y): image row 0 is the top of the plan.
    np.testing.assert_allclose(fp.pixel_to_plan([0, img.shape[0] - 1]), [0.5 * RES, 0.5 * RES])
    p1, p2, dist = info["scale_bar"]
    res = resolution_from_scale_points(p1, p2, dist)
    assert res == pytest.approx(RES, rel=1e-9)
    fp2 = import_floorplan(img, scale_points=(*p1, *p2, dist))
    assert fp2.grid.resolution == pytest.approx(RES)
    np.testing.assert_array_equal(fp2.grid.data, g.data)


def test_file_formats(plan, tmp_path):
    fp, img, _info = plan
    ref = fp.grid.free
    Image.fromarray(img).save(tmp_path / "p.png")
    Image.fromarray(img).convert("1").save(tmp_path / "p1.png")
    Image.fromarray(img).save(tmp_path / "p.pgm")
    cv2.imwrite(str(tmp_path / "p.jpg"), img, [cv2.IMWRITE_JPEG_QUALITY, 80])
    Image.fromarray(255 - img).save(tmp_path / "neg.png")  # light lines on a dark ground
    rgba = np.dstack([img, img, img, np.full_like(img, 255)])
    rgba[:40, :, 3] = 0  # a transparent strip reads as paper
    Image.fromarray(rgba, "RGBA").save(tmp_path / "p_rgba.png")
    for name in ("p.png", "p1.png", "p.pgm", "p.jpg", "neg.png", "p_rgba.png"):
        g = import_floorplan(tmp_path / name, RES).grid
        iou = (g.free & ref).sum() / (g.free | ref).sum()
        assert iou > 0.98, (name, iou)
    assert read_plan_image(tmp_path / "p1.png").shape == img.shape


def test_finer_plans_are_pooled():
    img, _info = synthetic_plan()
    big = cv2.resize(img, None, fx=4, fy=4, interpolation=cv2.INTER_NEAREST)
    fp = import_floorplan(big, RES / 4)
    assert fp.downsample == 4 and fp.grid.resolution == pytest.approx(RES)
    assert fp.stats["building_size"] == pytest.approx([18.0, 10.0], abs=0.15)
    r, c = _cells(fp.grid, (5.95, 5.5))
    assert fp.grid.free[r, c]


def test_bad_input_errors(tmp_path):
    img, _info = synthetic_plan()
    with pytest.raises(FloorPlanError, match="no walls"):
        import_floorplan(np.full((200, 300), 255, np.uint8), 0.05)
    with pytest.raises(FloorPlanError, match="no free space"):
        solid = np.full((200, 300), 255, np.uint8)
        solid[50:150, 50:250] = 0
        import_floorplan(solid, 0.05)
    with pytest.raises(FloorPlanError, match="implausibly large.*check the scale"):
        import_floorplan(img, 5.0)
    with pytest.raises(FloorPlanError, match="implausibly wide.*check the scale"):
        import_floorplan(img, 1.5)
    with pytest.raises(FloorPlanError, match="smaller than a building"):
        import_floorplan(img, 0.001)
    with pytest.raises(FloorPlanError, match="implausibly narrow.*check the scale"):
        import_floorplan(img, 0.01)
    with pytest.raises(ConfigError):
        import_floorplan(img)
    with pytest.raises(ConfigError):
        import_floorplan(img, 0.05, scale_points=(0, 0, 10, 0, 1.0))
    with pytest.raises(ConfigError):
        import_floorplan(img, -0.05)
    with pytest.raises(ConfigError):
        resolution_from_scale_points((3, 3), (3, 3), 1.0)
    with pytest.raises(FloorPlanError, match="no such plan image"):
        import_floorplan(tmp_path / "missing.png", 0.05)
    (tmp_path / "junk.png").write_bytes(b"not an image")
    with pytest.raises(FloorPlanError, match="not an image"):
        import_floorplan(tmp_path / "junk.png", 0.05)
    with pytest.raises(ConfigError):
        FloorPlanConfig(building_size=(10.0, 5.0))


# -- the real plans ---------------------------------------------------------------------------

REAL = {
    # file: (m/pixel, expected building size (w, h) [m], tolerance [m])
    "hospital.png": (0.0455, (141.8, 54.1), 1.0),
    "hospital_section.png": (40.0 / 1086, (40.0, 16.3), 1.0),
    "uoa_robotics_lab.png": (6.27 / 566, (5.6, 13.5), 0.5),
    "autolab.png": (20.0 / 809, (20.0, 17.1), 0.5),
}


@pytest.mark.realdata
@pytest.mark.parametrize("name", sorted(REAL))
def test_real_plans(name):
    if not PLANS.is_dir():
        pytest.skip("shared data not present")
    res, size, tol = REAL[name]
    fp = import_floorplan(PLANS / name, res)
    g = fp.grid
    assert fp.stats["building_size"] == pytest.approx(list(size), abs=tol)
    assert g.free.any() and g.occupied.any() and g.unknown.any()
    # The free space is mostly one piece: the rooms open onto each other.
    n, lab, st, _ = cv2.connectedComponentsWithStats(g.free.astype(np.uint8), connectivity=4)
    assert st[1:, cv2.CC_STAT_AREA].max() >= 0.5 * g.free.sum()
    # The paper around the building is unknown, at the four image corners.
    for r, c in [(0, 0), (0, g.shape[1] - 1), (g.shape[0] - 1, 0), (g.shape[0] - 1, g.shape[1] - 1)]:
        assert not g.free[r, c]


@pytest.mark.realdata
def test_hospital_title_and_scale_bar_dropped():
    if not PLANS.is_dir():
        pytest.skip("shared data not present")
    fp = import_floorplan(PLANS / "hospital.png", 0.0455)
    g = fp.grid
    # Image boxes (x0, y0, x1, y1) [px] of the scale bar with its figures, and of the title "FLOOR 4".
    for x0, y0, x1, y1 in [(2020, 280, 2440, 390), (530, 240, 830, 310)]:
        corners = fp.pixel_to_plan(np.array([[x0, y1], [x1, y0]], dtype=float))
        box = _box(g, *corners[0], *corners[1])
        assert g.unknown[box].all()
        assert (read_plan_image(PLANS / "hospital.png")[y0:y1, x0:x1] < 128).any()
