"""ROS map_server YAML + image: reading semantics, writing like map_saver, errors."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from PIL import Image

from toponav.core.errors import ConfigError, MapFormatError
from toponav.io import load_ros_map, save_ros_map
from toponav.maps.grid import GridGeometry, OccupancyGrid

SHARED_DATA = Path(__file__).resolve().parents[2].parent / "shared" / "data"

# grey levels and what trinary mode makes of them with occupied 0.65 / free 0.196
# p = (255 - v) / 255: 0 -> 1.0, 50 -> 0.804, 100 -> 0.608, 200 -> 0.216, 205 -> 0.19608, 210 -> 0.176
LEVELS = np.array([[0, 50, 100, 200], [205, 210, 254, 255]], dtype=np.uint8)
TRINARY = np.array([[100, 100, -1, -1], [-1, 0, 0, 0]], dtype=np.int8)  # image row order


def write_p5(path: Path, img: np.ndarray, maxval: int = 255) -> None:
    h, w = img.shape
    head = f"P5\n# a comment\n{w} {h}\n{maxval}\n".encode()
    body = img.astype(">u2").tobytes() if maxval > 255 else img.astype(np.uint8).tobytes()
    path.write_bytes(head + body)


def write_p2(path: Path, img: np.ndarray, maxval: int = 255) -> None:
    h, w = img.shape
    rows = "\n".join(" ".join(str(int(v)) for v in row) + "  # row comment" for row in img)
    path.write_text(f"P2\n# CREATOR: test\n{w} {h}\n# between\n{maxval}\n{rows}\n")


def write_yaml(path: Path, image: str = "map.pgm", **overrides) -> Path:
    doc = {
        "image": image,
        "resolution": 0.05,
        "origin": [-1.0, 2.0, 0.0],
        "negate": 0,
        "occupied_thresh": 0.65,
        "free_thresh": 0.196,
    }
    doc.update(overrides)
    doc = {k: v for k, v in doc.items() if v is not None}
    path.write_text(yaml.safe_dump(doc))
    return path


def flip(a):
    return np.flipud(np.asarray(a))


def test_trinary_pgm_p5_and_the_vertical_flip(tmp_path):
    write_p5(tmp_path / "map.pgm", LEVELS)
    g = load_ros_map(write_yaml(tmp_path / "map.yaml"))
    assert g.shape == (2, 4) and g.data.dtype == np.int8
    np.testing.assert_array_equal(g.data, flip(TRINARY))
    # the image's top-left pixel (black) is the last grid row
    assert g.data[-1, 0] == 100 and g.data[0, 0] == -1
    assert g.resolution == 0.05 and g.geometry.origin == (-1.0, 2.0, 0.0)
    assert g.occupied_thresh == 0.65 and g.free_thresh == 0.196
    assert g.meta["yaml"]["image"] == "map.pgm"
    assert g.meta["image_path"] == str(tmp_path / "map.pgm")
    assert g.meta["mode"] == "trinary"


def test_negate(tmp_path):
    write_p5(tmp_path / "map.pgm", LEVELS)
    g = load_ros_map(write_yaml(tmp_path / "map.yaml", negate=1))
    # p = v / 255: 0, 0.196, 0.392, 0.784 / 0.804, 0.824, 0.996, 1
    expect = np.array([[0, -1, -1, 100], [100, 100, 100, 100]], dtype=np.int8)
    np.testing.assert_array_equal(g.data, flip(expect))
    g_true = load_ros_map(write_yaml(tmp_path / "b.yaml", negate=True))
    np.testing.assert_array_equal(g_true.data, g.data)


def test_thresholds_from_the_yaml(tmp_path):
    write_p5(tmp_path / "map.pgm", LEVELS)
    g = load_ros_map(write_yaml(tmp_path / "map.yaml", occupied_thresh=0.5, free_thresh=0.25))
    # 100 -> 0.608 > 0.5 occupied; 200 -> 0.216 < 0.25 free; 205 free too
    expect = np.array([[100, 100, 100, 0], [0, 0, 0, 0]], dtype=np.int8)
    np.testing.assert_array_equal(g.data, flip(expect))
    assert g.free_thresh == 0.25


def test_scale_mode(tmp_path):
    write_p5(tmp_path / "map.pgm", LEVELS)
    g = load_ros_map(write_yaml(tmp_path / "map.yaml", mode="scale"))
    # between: int(1 + 98 (p - 0.196) / 0.454): 100 -> 89, 200 -> 5, 205 -> 1
    expect = np.array([[100, 100, 89, 5], [1, 0, 0, 0]], dtype=np.int8)
    np.testing.assert_array_equal(g.data, flip(expect))


def test_scale_mode_png_alpha_is_unknown(tmp_path):
    grey = np.array([[0, 100, 254], [0, 100, 254]], dtype=np.uint8)
    alpha = np.array([[255, 255, 255], [0, 0, 0]], dtype=np.uint8)
    Image.fromarray(np.stack([grey, alpha], axis=-1)).save(tmp_path / "m.png")  # LA
    g = load_ros_map(write_yaml(tmp_path / "m.yaml", image="m.png", mode="scale"))
    np.testing.assert_array_equal(g.data, flip([[100, 89, 0], [-1, -1, -1]]))
    rgba = np.stack([grey, grey, grey, alpha], axis=-1)
    Image.fromarray(rgba).save(tmp_path / "c.png")  # RGBA
    g2 = load_ros_map(write_yaml(tmp_path / "c.yaml", image="c.png", mode="scale"))
    np.testing.assert_array_equal(g2.data, g.data)


def test_trinary_png_rgb_mean_and_alpha_averaged_in(tmp_path):
    rgb = np.array([[[255, 0, 0], [255, 255, 0], [254, 254, 254]]], dtype=np.uint8)
    Image.fromarray(rgb).save(tmp_path / "rgb.png")
    g = load_ros_map(write_yaml(tmp_path / "rgb.yaml", image="rgb.png"))
    # means 85 (p 0.667), 170 (p 0.333), 254
    np.testing.assert_array_equal(g.data, [[100, -1, 0]])
    # map_server averages alpha into the grey in trinary mode: opaque 205 -> 217.5 -> free
    rgba = np.array([[[205, 205, 205, 255], [0, 0, 0, 255], [255, 255, 255, 0]]], dtype=np.uint8)
    Image.fromarray(rgba).save(tmp_path / "rgba.png")
    g = load_ros_map(write_yaml(tmp_path / "rgba.yaml", image="rgba.png"))
    np.testing.assert_array_equal(g.data, [[0, 100, -1]])  # 217.5, 63.75, 191.25 (p 0.25)


def test_grey_png_matches_pgm(tmp_path):
    write_p5(tmp_path / "map.pgm", LEVELS)
    Image.fromarray(LEVELS).save(tmp_path / "map.png")
    a = load_ros_map(write_yaml(tmp_path / "a.yaml"))
    b = load_ros_map(write_yaml(tmp_path / "b.yaml", image="map.png"))
    np.testing.assert_array_equal(a.data, b.data)


def test_raw_mode(tmp_path):
    img = np.array([[0, 1, 50, 100], [101, 200, 254, 255]], dtype=np.uint8)
    write_p5(tmp_path / "map.pgm", img)
    g = load_ros_map(write_yaml(tmp_path / "map.yaml", mode="raw", negate=1))
    np.testing.assert_array_equal(g.data, flip([[0, 1, 50, 100], [-1, -1, -1, -1]]))


def test_p2_and_16_bit_pgm_read_like_p5(tmp_path):
    write_p5(tmp_path / "map.pgm", LEVELS)
    ref = load_ros_map(write_yaml(tmp_path / "ref.yaml")).data
    write_p2(tmp_path / "p2.pgm", LEVELS)
    np.testing.assert_array_equal(load_ros_map(write_yaml(tmp_path / "p2.yaml", image="p2.pgm")).data, ref)
    wide = LEVELS.astype(np.uint16) * 257  # 16-bit, maxval 65535
    write_p5(tmp_path / "p5w.pgm", wide, maxval=65535)
    np.testing.assert_array_equal(load_ros_map(write_yaml(tmp_path / "w.yaml", image="p5w.pgm")).data, ref)
    write_p2(tmp_path / "p2w.pgm", wide, maxval=65535)
    np.testing.assert_array_equal(load_ros_map(write_yaml(tmp_path / "w2.yaml", image="p2w.pgm")).data, ref)
    # a small maxval scales too: 0..15
    small = np.array([[0, 15, 8]], dtype=np.uint8)  # p = 1, 0, 0.467
    write_p5(tmp_path / "s.pgm", small, maxval=15)
    np.testing.assert_array_equal(
        load_ros_map(write_yaml(tmp_path / "s.yaml", image="s.pgm")).data, [[100, 0, -1]]
    )
    Image.fromarray(wide).save(tmp_path / "w16.png")  # 16-bit grey PNG
    np.testing.assert_array_equal(load_ros_map(write_yaml(tmp_path / "w3.yaml", image="w16.png")).data, ref)


def test_jpeg(tmp_path):
    img = np.full((16, 16), 254, dtype=np.uint8)
    img[:8, :8] = 0
    Image.fromarray(img).save(tmp_path / "m.jpg", quality=95)
    g = load_ros_map(write_yaml(tmp_path / "m.yaml", image="m.jpg"))
    assert (g.data[8:, :8] == 100).all() and (g.data[:8, :] == 0).all()


def test_origin_with_yaw_and_absolute_image_path(tmp_path):
    write_p5(tmp_path / "map.pgm", LEVELS)
    sub = tmp_path / "sub"
    sub.mkdir()
    y = write_yaml(sub / "map.yaml", image=str(tmp_path / "map.pgm"), origin=[1.0, -2.0, 0.5], resolution=0.1)
    g = load_ros_map(y)
    assert g.geometry.origin == (1.0, -2.0, 0.5)
    # cell [0, 0] is the lower-left pixel; its centre sits at (0.05, 0.05) rotated by 0.5 from the origin
    c, s = np.cos(0.5), np.sin(0.5)
    np.testing.assert_allclose(
        g.geometry.cell_to_world([0, 0]), [1.0 + 0.05 * (c - s), -2.0 + 0.05 * (s + c)]
    )
    # integer origins and resolutions are fine
    g = load_ros_map(write_yaml(tmp_path / "i.yaml", origin=[0, 0, 0], resolution=1))
    assert g.geometry.origin == (0.0, 0.0, 0.0) and g.resolution == 1.0


def test_defaults_for_optional_keys(tmp_path):
    write_p5(tmp_path / "map.pgm", LEVELS)
    y = write_yaml(tmp_path / "map.yaml", negate=None, occupied_thresh=None, free_thresh=None)
    g = load_ros_map(y)
    np.testing.assert_array_equal(g.data, flip(TRINARY))


def random_grid(seed: int, origin=(1.25, -3.5, 0.3)) -> OccupancyGrid:
    rng = np.random.default_rng(seed)
    u = rng.random((23, 31))
    data = np.where(u < 0.6, 0, np.where(u < 0.8, 100, -1)).astype(np.int8)
    return OccupancyGrid(data, GridGeometry(0.05, origin, data.shape))


def test_round_trip_trinary(tmp_path):
    grid = random_grid(0)
    out = save_ros_map(grid, tmp_path / "deep" / "er" / "world.yaml")
    assert out == tmp_path / "deep" / "er" / "world.yaml"
    pgm = tmp_path / "deep" / "er" / "world.pgm"
    raw = pgm.read_bytes()
    assert raw.startswith(b"P5\n")
    pixels = np.frombuffer(raw[-grid.data.size :], dtype=np.uint8)
    assert set(np.unique(pixels)) == {0, 205, 254}
    doc = yaml.safe_load(out.read_text())
    assert doc["image"] == "world.pgm" and doc["negate"] == 0 and doc["mode"] == "trinary"
    assert doc["occupied_thresh"] == 0.65 and doc["free_thresh"] == 0.196
    back = load_ros_map(out)
    np.testing.assert_array_equal(back.data, grid.data)
    assert back.geometry == grid.geometry
    assert (back.occupied_thresh, back.free_thresh) == (grid.occupied_thresh, grid.free_thresh)
    assert sorted(p.name for p in pgm.parent.iterdir()) == ["world.pgm", "world.yaml"]  # no temp files


def test_round_trip_with_wider_free_threshold(tmp_path):
    # free_thresh 0.25 would read map_saver's 205 as free; the writer picks a grey that reads unknown
    g0 = random_grid(1, origin=(-8.0, -8.0, 0.0))
    grid = OccupancyGrid(g0.data, g0.geometry, occupied_thresh=0.65, free_thresh=0.25)
    back = load_ros_map(save_ros_map(grid, tmp_path / "m.yaml", image_name="img/m.pgm"))
    assert (tmp_path / "img" / "m.pgm").is_file()
    np.testing.assert_array_equal(back.data, grid.data)
    assert back.free_thresh == 0.25


def test_round_trip_raw_and_scale(tmp_path):
    rng = np.random.default_rng(2)
    data = rng.integers(-1, 101, (17, 19)).astype(np.int8)
    grid = OccupancyGrid(data, GridGeometry(0.1, (0.0, 0.0, 0.0), data.shape))
    back = load_ros_map(save_ros_map(grid, tmp_path / "raw.yaml", mode="raw"))
    np.testing.assert_array_equal(back.data, data)
    y = save_ros_map(grid, tmp_path / "scale.yaml", mode="scale")
    assert yaml.safe_load(y.read_text())["image"] == "scale.png"
    back = load_ros_map(y)
    np.testing.assert_array_equal(back.data < 0, data < 0)
    np.testing.assert_array_equal(back.data == 0, data == 0)
    np.testing.assert_array_equal(back.data == 100, data == 100)
    assert np.abs(back.data.astype(int) - data).max() <= 1
    with pytest.raises(ConfigError):
        save_ros_map(grid, tmp_path / "s.yaml", image_name="s.pgm", mode="scale")
    with pytest.raises(ConfigError):
        save_ros_map(grid, tmp_path / "s.yaml", mode="fancy")


def test_png_output_and_overwrite(tmp_path):
    grid = random_grid(3)
    y = save_ros_map(grid, tmp_path / "m.yaml", image_name="m.png")
    with Image.open(tmp_path / "m.png") as im:
        assert im.mode == "L" and im.size == (31, 23)
    np.testing.assert_array_equal(load_ros_map(y).data, grid.data)
    grid2 = random_grid(4)
    save_ros_map(grid2, y, image_name="m.png")
    np.testing.assert_array_equal(load_ros_map(y).data, grid2.data)


# --------------------------------------------------------------------------- errors


def assert_map_error(path: Path, *words: str):
    with pytest.raises(MapFormatError) as info:
        load_ros_map(path)
    msg = str(info.value)
    assert "\n" not in msg
    for w in (str(path), *words):
        assert w in msg, (w, msg)
    return msg


def test_missing_yaml(tmp_path):
    assert_map_error(tmp_path / "nope.yaml", "does not exist")


def test_yaml_not_a_mapping(tmp_path):
    p = tmp_path / "list.yaml"
    p.write_text("- a\n- b\n")
    assert_map_error(p, "mapping")
    p.write_text("")
    assert_map_error(p, "mapping")
    p.write_text("image: [unclosed\nresolution: 0.05\n")
    assert_map_error(p, "YAML", "line")


@pytest.mark.parametrize(
    ("field", "value", "words"),
    [
        ("image", None, ("missing", "'image'")),
        ("image", 3, ("'image'",)),
        ("resolution", None, ("missing", "'resolution'", "positive")),
        ("resolution", 0, ("'resolution'", "positive")),
        ("resolution", -0.05, ("'resolution'", "positive")),
        ("resolution", "0.05", ("'resolution'", "positive")),
        ("resolution", True, ("'resolution'",)),
        ("origin", None, ("missing", "'origin'", "3 numbers")),
        ("origin", [0.0, 0.0], ("'origin'", "3 numbers")),
        ("origin", [0.0, "a", 0.0], ("'origin'", "3 numbers")),
        ("origin", 5, ("'origin'", "3 numbers")),
        ("mode", "binary", ("'mode'", "trinary", "binary")),
        ("negate", 2, ("'negate'", "0 or 1")),
        ("occupied_thresh", 1.5, ("'occupied_thresh'", "[0, 1]")),
        ("free_thresh", -0.1, ("'free_thresh'", "[0, 1]")),
        ("free_thresh", "low", ("'free_thresh'", "[0, 1]")),
        ("free_thresh", 0.7, ("'free_thresh'", "below occupied_thresh")),
        ("free_thresh", 0.65, ("'free_thresh'", "below occupied_thresh")),
    ],
)
def test_bad_fields(tmp_path, field, value, words):
    write_p5(tmp_path / "map.pgm", LEVELS)
    p = tmp_path / "map.yaml"
    doc = {"image": "map.pgm", "resolution": 0.05, "origin": [0.0, 0.0, 0.0]}
    if value is None:
        doc.pop(field)
    else:
        doc[field] = value
    p.write_text(yaml.safe_dump(doc))
    assert_map_error(p, *words)


def test_image_missing(tmp_path):
    p = write_yaml(tmp_path / "map.yaml", image="gone.pgm")
    assert_map_error(p, "'image'", "gone.pgm", "does not exist")


@pytest.mark.parametrize(
    ("name", "content"),
    [
        ("bad.png", b"\x89PNG not really"),
        ("bad.pgm", b"P5\n4 2\n255\n\x00\x01"),  # truncated raster
        ("bad2.pgm", b"P5\n4 x\n255\n"),  # malformed header
        ("bad3.pgm", b"P2\n2 1\n10\n3 11\n"),  # above maxval
        ("bad4.pgm", b"P2\n2 2\n255\n1 2 3\n"),  # too few pixels
    ],
)
def test_image_unreadable(tmp_path, name, content):
    (tmp_path / name).write_bytes(content)
    p = write_yaml(tmp_path / "map.yaml", image=name)
    with pytest.raises(MapFormatError) as info:
        load_ros_map(p)
    msg = str(info.value)
    assert name in msg and "\n" not in msg


# --------------------------------------------------------------------------- real maps


def reference_trinary(image: Path, occ=0.65, free=0.196) -> np.ndarray:
    """An independent decode: Pillow grey levels through the map_server rule, flipped."""
    with Image.open(image) as im:
        v = np.asarray(im.convert("RGB"), dtype=np.float64).mean(axis=-1)
    p = (255.0 - v) / 255.0
    out = np.full(p.shape, -1, dtype=np.int8)
    out[p > occ] = 100
    out[p < free] = 0
    return np.flipud(out)


@pytest.mark.realdata
def test_real_map_hbrs_c069():
    y = SHARED_DATA / "hbrs-brsu-c069" / "map.yaml"
    if not y.is_file():
        pytest.skip("shared data not present")
    g = load_ros_map(y)
    assert g.shape == (544, 576)
    assert g.resolution == 0.05
    assert g.geometry.origin == (-8.0, -8.0, 0.0)
    np.testing.assert_array_equal(g.data, reference_trinary(y.parent / "map.pgm"))
    assert g.free.sum() > 10_000 and g.occupied.sum() > 1_000


@pytest.mark.realdata
def test_real_map_aws_warehouse_png():
    y = SHARED_DATA / "aws-robomaker-small-warehouse" / "005" / "map.yaml"
    if not y.is_file():
        pytest.skip("shared data not present")
    g = load_ros_map(y)
    assert g.meta["image_path"].endswith("map_rotated.png")
    assert g.shape == (423, 286)
    assert g.resolution == 0.05 and g.geometry.origin == (-7.0, -10.5, 0.0)
    np.testing.assert_array_equal(g.data, reference_trinary(y.parent / "map_rotated.png"))
    assert g.free.sum() > 10_000 and g.occupied.sum() > 1_000
