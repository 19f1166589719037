"""An image header claiming billions of pixels is one typed error, for every image reader."""

from __future__ import annotations

import struct
import zlib

import pytest

from toponav.core.errors import FloorPlanError, MapFormatError


def _png_claiming(w: int, h: int) -> bytes:
    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(b"\0" + b"\xff" * w)) + chunk(
        b"IEND", b""
    )


@pytest.fixture
def bomb(tmp_path):
    p = tmp_path / "bomb.png"
    p.write_bytes(_png_claiming(60000, 60000))
    return p


def test_plan_sketch_and_map_images_refuse_a_bomb(bomb, tmp_path):
    from toponav.io.ros_map import load_ros_map
    from toponav.maps.floorplan import import_floorplan
    from toponav.maps.sketch import import_sketch

    with pytest.raises(FloorPlanError, match="60000 x 60000 pixels, more than toponav reads"):
        import_floorplan(bomb, 0.1)
    with pytest.raises(MapFormatError, match="60000 x 60000 pixels"):
        import_sketch(bomb, 0.05)
    (tmp_path / "m.yaml").write_text("image: bomb.png\nresolution: 0.1\norigin: [0, 0, 0]\nnegate: 0\n"
                                     "occupied_thresh: 0.65\nfree_thresh: 0.2\n")  # fmt: skip
    with pytest.raises(MapFormatError, match="60000 x 60000 pixels"):
        load_ros_map(tmp_path / "m.yaml")


def test_opencv_errors_are_typed(tmp_path, monkeypatch):
    import cv2

    from toponav.maps.image_limits import cv2_imread

    def boom(*_a, **_k):
        raise cv2.error("OpenCV(5): error: (-215:Assertion failed) pixels <= CV_IO_MAX_IMAGE_PIXELS")

    monkeypatch.setattr(cv2, "imread", boom)
    with pytest.raises(MapFormatError, match="x.png: OpenCV cannot read the image"):
        cv2_imread(tmp_path / "x.png", cv2.IMREAD_UNCHANGED, MapFormatError)
