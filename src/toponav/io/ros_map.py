"""ROS ``map_server`` maps: a YAML file plus an image.

The YAML keys and their meaning follow ``map_server``::

    image: map.pgm            # relative to the YAML file (absolute allowed)
    resolution: 0.05          # [m/cell]
    origin: [-8.0, -8.0, 0.0] # pose (x, y, yaw) of the lower-left pixel [m, rad]
    negate: 0                 # 1: white is occupied, black is free
    occupied_thresh: 0.65
    free_thresh: 0.196
    mode: trinary             # trinary (default) | scale | raw

Reading a pixel (``map_server`` semantics): the channels are averaged (alpha
included in ``trinary`` mode, as ``map_server`` does); ``p = (255 - v) / 255``,
or ``v / 255`` with ``negate``. Then

- ``trinary``: ``p > occupied_thresh`` -> 100, ``p < free_thresh`` -> 0, else -1;
- ``scale``: the same two, fully transparent pixels -> -1, and in between
  ``int(1 + 98 * (p - free) / (occupied - free))`` (1..99);
- ``raw``: the (rounded) pixel value itself, 0..100 as occupancy, anything
  above 100 -> -1; ``negate`` does not apply.

Images: PGM/PPM (``P2``, ``P5``, ``P3``, ``P6``; 8 or 16 bit, scaled to 0..255
by ``maxval``) read here; PNG (grey, grey+alpha, RGB, RGBA, palette, 16-bit
grey), JPEG and the rest through Pillow, or OpenCV when Pillow cannot. The
image's top row becomes the last grid row.

Writing follows ``map_saver``: a binary PGM with free 254, occupied 0, unknown
205 and a YAML next to it.
"""

from __future__ import annotations

import math
import reprlib
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from toponav.core.errors import ConfigError, MapFormatError
from toponav.core.fileio import atomic_path, atomic_write_bytes, atomic_write_text
from toponav.core.textdoc import load_yaml
from toponav.maps.grid import GridGeometry, OccupancyGrid

MODES = ("trinary", "scale", "raw")
DEFAULT_OCCUPIED_THRESH = 0.65
DEFAULT_FREE_THRESH = 0.196

# map_saver's grey levels
PIXEL_FREE = 254
PIXEL_OCCUPIED = 0
PIXEL_UNKNOWN = 205

_PNM_MAGIC = {b"P2": (1, False), b"P5": (1, True), b"P3": (3, False), b"P6": (3, True)}


# --------------------------------------------------------------------------- reading


def load_ros_map(yaml_path: str | Path) -> OccupancyGrid:
    """Read a ROS ``map_server`` map.

    Parameters
    ----------
    yaml_path
        The map's YAML file.

    Returns
    -------
    OccupancyGrid
        ``data[row, col]`` int8 (0 free, 100 occupied, -1 unknown, 1..99 in
        ``scale`` mode), row 0 at the bottom of the image; geometry from
        ``resolution`` and ``origin`` (yaw honoured); thresholds from the YAML.
        ``meta`` holds ``yaml`` (the YAML mapping as read), ``yaml_path``,
        ``image_path``, ``mode`` and ``negate``.

    Raises
    ------
    MapFormatError
        The YAML or the image is missing, unreadable or malformed; the message
        names the file and the field.
    """
    path = Path(yaml_path)
    doc = _read_yaml(path)
    image = doc.get("image")
    if not isinstance(image, str) or not image.strip():
        raise _field_error(path, "image", "an image file name", image, "image" in doc)
    resolution = _number(doc, "resolution", path, positive=True)
    origin = _origin(doc, path)
    negate = _negate(doc, path)
    occ = _threshold(doc, "occupied_thresh", DEFAULT_OCCUPIED_THRESH, path)
    free = _threshold(doc, "free_thresh", DEFAULT_FREE_THRESH, path)
    if not free < occ:
        raise MapFormatError(
            f"{path}: field 'free_thresh': expected a value below occupied_thresh ({occ!r}), got {free!r}"
        )
    mode = doc.get("mode", "trinary")
    if mode not in MODES:
        raise MapFormatError(f"{path}: field 'mode': expected one of {', '.join(MODES)}, got {mode!r}")

    image_path = Path(image)
    if not image_path.is_absolute():
        image_path = path.parent / image_path
    if not image_path.is_file():
        raise MapFormatError(f"{path}: field 'image': image file {image_path} does not exist")
    channels, has_alpha = read_image(image_path)
    data = pixels_to_occupancy(
        channels, has_alpha, mode=mode, negate=negate, occupied_thresh=occ, free_thresh=free
    )
    data = np.ascontiguousarray(np.flipud(data))
    meta = {
        "yaml": doc,
        "yaml_path": str(path),
        "image_path": str(image_path),
        "mode": mode,
        "negate": negate,
    }
    geometry = GridGeometry(resolution, origin, data.shape)
    return OccupancyGrid(data, geometry, occupied_thresh=occ, free_thresh=free, meta=meta)


def pixels_to_occupancy(
    channels: np.ndarray,
    has_alpha: bool,
    *,
    mode: str = "trinary",
    negate: bool = False,
    occupied_thresh: float = DEFAULT_OCCUPIED_THRESH,
    free_thresh: float = DEFAULT_FREE_THRESH,
) -> np.ndarray:
    """Occupancy values of image pixels by the ``map_server`` rules.

    Parameters
    ----------
    channels
        ``(H, W, C)`` float pixel channels on 0..255, image row order (top first);
        the last channel is alpha when ``has_alpha``.
    has_alpha
        Whether the last channel is alpha.
    mode, negate, occupied_thresh, free_thresh
        As in the map YAML.

    Returns
    -------
    numpy.ndarray
        ``(H, W)`` int8 occupancy, still in image row order.
    """
    if mode not in MODES:
        raise ConfigError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    ch = np.asarray(channels, dtype=np.float64)
    if ch.ndim == 2:
        ch = ch[..., None]
    alpha = ch[..., -1] if has_alpha else None
    colour = ch[..., :-1] if has_alpha else ch
    if mode == "raw":
        v = np.rint(colour.mean(axis=-1))
        return np.where((v >= 0) & (v <= 100), v, -1).astype(np.int8)
    # map_server averages alpha in with the colour in trinary mode.
    avg = ch.mean(axis=-1) if mode == "trinary" else colour.mean(axis=-1)
    p = avg / 255.0 if negate else (255.0 - avg) / 255.0
    out = np.full(p.shape, -1, dtype=np.int8)
    occupied = p > occupied_thresh
    free = p < free_thresh
    if mode == "scale":
        between = ~occupied & ~free
        ratio = (p[between] - free_thresh) / (occupied_thresh - free_thresh)
        out[between] = np.clip(np.floor(1.0 + 98.0 * ratio), 1, 99).astype(np.int8)
    out[occupied] = 100
    out[free] = 0
    if mode == "scale" and alpha is not None:
        out[alpha == 0] = -1
    return out


def read_image(path: str | Path) -> tuple[np.ndarray, bool]:
    """Pixels of a map image as ``(H, W, C)`` float64 on 0..255 and whether the last channel is alpha.

    Grey images have ``C = 1``, grey+alpha is expanded to RGBA, colour images
    keep RGB(A). 16-bit images are scaled by their maximum value.

    Raises
    ------
    MapFormatError
        The file is missing, truncated or not an image this function reads.
    """
    path = Path(path)
    try:
        with path.open("rb") as f:
            head = f.read(2)
    except OSError as err:
        raise MapFormatError(f"{path}: cannot read image file ({err.strerror or err})") from None
    if head in _PNM_MAGIC:
        return _read_pnm(path), False
    return _read_with_pillow_or_cv2(path)


def _read_pnm(path: Path) -> np.ndarray:
    raw = path.read_bytes()
    magic = raw[:2]
    n_ch, binary = _PNM_MAGIC[magic]
    pos = 2
    tokens: list[int] = []
    while len(tokens) < 3:
        while pos < len(raw) and raw[pos : pos + 1].isspace():
            pos += 1
        if pos < len(raw) and raw[pos : pos + 1] == b"#":
            while pos < len(raw) and raw[pos : pos + 1] not in (b"\n", b"\r"):
                pos += 1
            continue
        start = pos
        while pos < len(raw) and raw[pos : pos + 1].isdigit():
            pos += 1
        if start == pos:
            raise MapFormatError(
                f"{path}: malformed {magic.decode()} header (expected width, height, maxval)"
            )
        tokens.append(int(raw[start:pos]))
    width, height, maxval = tokens
    if width < 1 or height < 1 or not 1 <= maxval <= 65535:
        raise MapFormatError(
            f"{path}: bad {magic.decode()} header: width {width}, height {height}, maxval {maxval}"
        )
    count = width * height * n_ch
    if binary:
        pos += 1  # exactly one whitespace byte before the raster
        dtype = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
        need = count * dtype.itemsize
        if len(raw) - pos < need:
            raise MapFormatError(
                f"{path}: truncated {magic.decode()} image: {len(raw) - pos} of {need} raster bytes"
            )
        values = np.frombuffer(raw, dtype=dtype, count=count, offset=pos).astype(np.float64)
    else:
        body = raw[pos:]
        body = b"\n".join(line.split(b"#", 1)[0] for line in body.splitlines())
        try:
            values = np.array(body.split()[:count], dtype=np.float64)
        except ValueError:
            raise MapFormatError(f"{path}: non-numeric pixel in {magic.decode()} image") from None
        if values.size < count:
            raise MapFormatError(f"{path}: truncated {magic.decode()} image: {values.size} of {count} pixels")
    if values.size and values.max() > maxval:
        raise MapFormatError(f"{path}: pixel value {values.max():.0f} above maxval {maxval}")
    if maxval != 255:
        values = values * 255.0 / maxval  # multiply first: 16-bit v * 257 maps back to v exactly
    return values.reshape(height, width, n_ch)


def _read_with_pillow_or_cv2(path: Path) -> tuple[np.ndarray, bool]:
    from PIL import Image

    from toponav.maps.image_limits import check_image_size, cv2_imread

    check_image_size(path, MapFormatError)
    try:
        with Image.open(path) as im:
            im.load()
            return _pillow_channels(im, path)
    except MapFormatError:
        raise
    except Exception:  # noqa: BLE001 - any decoder failure: let OpenCV try
        pass
    import cv2

    arr = cv2_imread(path, cv2.IMREAD_UNCHANGED, MapFormatError)
    if arr is None:
        raise MapFormatError(f"{path}: not an image that Pillow or OpenCV can read")
    if arr.dtype not in (np.uint8, np.uint16):
        raise MapFormatError(f"{path}: unsupported image sample type {arr.dtype}")
    a = arr.astype(np.float64)
    if arr.dtype == np.uint16:
        a = a * 255.0 / 65535.0
    if a.ndim == 2:
        return a[..., None], False
    if a.shape[2] == 4:
        return a[..., [2, 1, 0, 3]], True
    if a.shape[2] == 3:
        return a[..., ::-1], False
    raise MapFormatError(f"{path}: unsupported number of image channels {a.shape[2]}")


def _pillow_channels(im, path: Path) -> tuple[np.ndarray, bool]:
    mode = im.mode
    if mode == "1":
        im = im.convert("L")
        mode = "L"
    if mode in ("I;16", "I;16B", "I;16L", "I;16N", "I"):
        a = np.asarray(im).astype(np.float64)
        if a.size and (a.min() < 0 or a.max() > 65535):
            raise MapFormatError(f"{path}: 32-bit integer image with values outside 0..65535")
        return (a * 255.0 / 65535.0)[..., None], False
    if mode == "P":
        transparent = "transparency" in im.info
        im = im.convert("RGBA" if transparent else "RGB")
        mode = im.mode
    elif mode in ("La", "PA"):
        im = im.convert("LA")
        mode = "LA"
    elif mode == "RGBa":
        im = im.convert("RGBA")
        mode = "RGBA"
    elif mode not in ("L", "LA", "RGB", "RGBA"):
        if mode == "F":
            raise MapFormatError(f"{path}: floating-point images are not map images")
        im = im.convert("RGB")
        mode = "RGB"
    a = np.asarray(im).astype(np.float64)
    if mode == "L":
        return a[..., None], False
    if mode == "LA":  # grey + alpha reads as RGBA, as map_server's loader does
        return np.stack([a[..., 0], a[..., 0], a[..., 0], a[..., 1]], axis=-1), True
    return a, mode == "RGBA"


def _read_yaml(path: Path) -> dict[str, Any]:
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise MapFormatError(f"{path}: map YAML file does not exist") from None
    except (OSError, UnicodeDecodeError) as err:
        raise MapFormatError(f"{path}: cannot read map YAML ({_one_line(err)})") from None
    try:
        doc = load_yaml(text, str(path), MapFormatError)
    except yaml.YAMLError as err:
        where = ""
        mark = getattr(err, "problem_mark", None)
        if mark is not None:
            where = f" at line {mark.line + 1}, column {mark.column + 1}"
        problem = getattr(err, "problem", None) or type(err).__name__
        raise MapFormatError(f"{path}: not valid YAML{where}: {_one_line(problem)}") from None
    if not isinstance(doc, dict):
        raise MapFormatError(
            f"{path}: expected a YAML mapping with image, resolution, origin, ...; got {type(doc).__name__}"
        )
    return doc


def _one_line(x) -> str:
    return " ".join(str(x).split())


def _is_number(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _field_error(path: Path, key: str, expected: str, value, present: bool = True) -> MapFormatError:
    if not present:
        return MapFormatError(f"{path}: missing field '{key}': expected {expected}")
    return MapFormatError(f"{path}: field '{key}': expected {expected}, got {_one_line(reprlib.repr(value))}")


def _number(doc: dict, key: str, path: Path, *, positive: bool = False) -> float:
    v = doc.get(key)
    ok = _is_number(v) and (v > 0 or not positive)
    if not ok:
        what = "a positive number" if positive else "a number"
        raise _field_error(path, key, what, v, key in doc)
    return float(v)


def _origin(doc: dict, path: Path) -> tuple[float, float, float]:
    v = doc.get("origin")
    if not (isinstance(v, list | tuple) and len(v) == 3 and all(_is_number(x) for x in v)):
        raise _field_error(path, "origin", "[x, y, yaw] (3 numbers, metres and radians)", v, "origin" in doc)
    return float(v[0]), float(v[1]), float(v[2])


def _negate(doc: dict, path: Path) -> bool:
    if "negate" not in doc:
        return False
    v = doc["negate"]
    if isinstance(v, bool):
        return v
    if isinstance(v, int) and v in (0, 1):
        return bool(v)
    raise _field_error(path, "negate", "0 or 1", v)


def _threshold(doc: dict, key: str, default: float, path: Path) -> float:
    if key not in doc:
        return default
    v = doc[key]
    if not (_is_number(v) and 0.0 <= v <= 1.0):
        raise _field_error(path, key, "a number in [0, 1]", v)
    return float(v)


# --------------------------------------------------------------------------- writing


def save_ros_map(
    grid: OccupancyGrid,
    yaml_path: str | Path,
    image_name: str | None = None,
    mode: str = "trinary",
) -> Path:
    """Write ``grid`` as a ROS map (image + YAML), the way ``map_saver`` does.

    Parameters
    ----------
    grid
        The grid; its thresholds go into the YAML and decide which cells are
        free (``grid.free``) and occupied (``grid.occupied``).
    yaml_path
        Where the YAML goes; parent folders are created.
    image_name
        Image file name, relative to the YAML's folder (absolute allowed);
        default the YAML's stem with ``.pgm`` (``.png`` in ``scale`` mode). A
        ``.pgm`` name gives a binary PGM, ``.png`` a PNG.
    mode
        ``trinary``: free 254, occupied 0, unknown 205 (loads back to the same
        grid); ``raw``: the cell values 0..100 themselves, unknown 255 (exact for
        any values); ``scale``: grey+alpha PNG, unknown transparent, values in
        between as grey levels (loads back within one level).

    Returns
    -------
    pathlib.Path
        The YAML path. Both files are written atomically.
    """
    if mode not in MODES:
        raise ConfigError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    yaml_path = Path(yaml_path)
    if image_name is None:
        image_name = yaml_path.stem + (".png" if mode == "scale" else ".pgm")
    image_path = Path(image_name) if Path(image_name).is_absolute() else yaml_path.parent / image_name
    ext = image_path.suffix.lower()
    if ext not in (".pgm", ".png"):
        raise ConfigError(f"image_name must end in .pgm or .png, got {image_name!r}")
    if mode == "scale" and ext != ".png":
        raise ConfigError(
            f"scale mode marks unknown cells transparent and needs a .png image, got {image_name!r}"
        )

    occ_t, free_t = float(grid.occupied_thresh), float(grid.free_thresh)
    alpha = None
    if mode == "trinary":
        pixels = np.full(grid.shape, _unknown_grey(occ_t, free_t, yaml_path), dtype=np.uint8)
        pixels[grid.free] = _free_grey(free_t, yaml_path)
        pixels[grid.occupied] = _occupied_grey(occ_t, yaml_path)
    elif mode == "raw":
        d = grid.data
        pixels = np.where((d >= 0) & (d <= 100), d, 255).astype(np.uint8)
    else:
        pixels, alpha = _scale_pixels(grid.data, occ_t, free_t, yaml_path)
    pixels = np.ascontiguousarray(np.flipud(pixels))

    if ext == ".pgm":
        header = f"P5\n# CREATOR: toponav {grid.resolution:.3f} m/pix\n{grid.shape[1]} {grid.shape[0]}\n255\n"
        atomic_write_bytes(image_path, header.encode("ascii") + pixels.tobytes())
    else:
        _write_png(image_path, pixels, None if alpha is None else np.flipud(alpha))

    x, y, yaw = grid.geometry.origin
    text = (
        f"image: {_yaml_str(image_name)}\n"
        f"mode: {mode}\n"
        f"resolution: {grid.resolution!r}\n"
        f"origin: [{x!r}, {y!r}, {yaw!r}]\n"
        f"negate: 0\n"
        f"occupied_thresh: {occ_t!r}\n"
        f"free_thresh: {free_t!r}\n"
    )
    atomic_write_text(yaml_path, text)
    return yaml_path


def _yaml_str(s: str) -> str:
    dumped = yaml.safe_dump(s, default_flow_style=True, width=1 << 30).strip()
    return dumped.removesuffix("\n...").removesuffix("...").strip()


def _p(grey: float) -> float:
    return (255.0 - grey) / 255.0


def _free_grey(free_t: float, where: Path) -> int:
    for g in (PIXEL_FREE, 255):
        if _p(g) < free_t:
            return g
    raise MapFormatError(f"{where}: free_thresh {free_t!r} leaves no grey level that reads as free")


def _occupied_grey(occ_t: float, where: Path) -> int:
    if _p(PIXEL_OCCUPIED) > occ_t:
        return PIXEL_OCCUPIED
    raise MapFormatError(f"{where}: occupied_thresh {occ_t!r} leaves no grey level that reads as occupied")


def _unknown_grey(occ_t: float, free_t: float, where: Path) -> int:
    def ok(g: int) -> bool:
        return free_t <= _p(g) <= occ_t

    if ok(PIXEL_UNKNOWN):
        return PIXEL_UNKNOWN
    g = int(round(255.0 * (1.0 - 0.5 * (free_t + occ_t))))
    for cand in (g, g - 1, g + 1):
        if 0 <= cand <= 255 and ok(cand):
            return cand
    raise MapFormatError(
        f"{where}: thresholds free {free_t!r} / occupied {occ_t!r} leave no grey level that reads as unknown"
    )


def _scale_pixels(d: np.ndarray, occ_t: float, free_t: float, where: Path) -> tuple[np.ndarray, np.ndarray]:
    grey = np.full(d.shape, PIXEL_UNKNOWN, dtype=np.float64)
    alpha = np.full(d.shape, 255, dtype=np.uint8)
    grey[d == 0] = _free_grey(free_t, where)
    grey[d >= 100] = _occupied_grey(occ_t, where)
    between = (d > 0) & (d < 100)
    # The middle of the grey band that reads back as this value.
    p = free_t + (occ_t - free_t) * (d[between].astype(np.float64) - 0.5) / 98.0
    g = np.rint(255.0 * (1.0 - np.clip(p, free_t, occ_t)))
    lo, hi = math.ceil(255.0 * (1.0 - occ_t)), math.floor(255.0 * (1.0 - free_t))
    grey[between] = np.clip(g, lo, hi)
    alpha[d < 0] = 0
    return grey.astype(np.uint8), alpha


def _write_png(path: Path, grey: np.ndarray, alpha: np.ndarray | None) -> None:
    from PIL import Image

    if alpha is None:
        im = Image.fromarray(np.ascontiguousarray(grey, dtype=np.uint8))  # (H, W) uint8 -> "L"
    else:
        im = Image.fromarray(np.ascontiguousarray(np.stack([grey, alpha], axis=-1), dtype=np.uint8))  # "LA"
    with atomic_path(path) as tmp:
        im.save(tmp, format="PNG")
