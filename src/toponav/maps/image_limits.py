"""Guards for reading images: a size limit checked from the header, decoder failures made typed.

A crafted or damaged image may claim billions of pixels (a PNG header costs
a few bytes); decoding it would exhaust the memory or make OpenCV raise its
own ``cv2.error``. Every image reader of toponav (plans, sketches, ROS map
images) calls :func:`check_image_size` first and reads with OpenCV through
:func:`cv2_imread`, so the user gets one error naming the file.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from toponav.core.errors import ToponavError

MAX_IMAGE_PIXELS = 150_000_000
"""The most pixels toponav reads from one image (e.g. 12 000 x 12 000; a 0.05 m map of 600 m x 600 m)."""


def check_image_size(path: str | Path, error: type[ToponavError], max_pixels: int = MAX_IMAGE_PIXELS) -> None:
    """Raise ``error`` when the image header at ``path`` claims more than ``max_pixels`` pixels.

    Only the header is read (Pillow opens lazily); a file Pillow cannot
    identify passes here and is left to the decoders, which fail with their
    own typed errors.
    """
    from PIL import Image

    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", Image.DecompressionBombWarning)
            saved, Image.MAX_IMAGE_PIXELS = Image.MAX_IMAGE_PIXELS, None
            try:
                with Image.open(path) as im:
                    w, h = im.size
            finally:
                Image.MAX_IMAGE_PIXELS = saved
    except Exception:  # noqa: BLE001 - not an image Pillow knows: the decoders decide
        return
    if w * h > max_pixels:
        raise error(
            f"{path}: the image claims {w} x {h} pixels, more than toponav reads"
            f" ({max_pixels / 1e6:.0f} million pixels)"
        )


def cv2_imread(path: str | Path, flags: int, error: type[ToponavError]) -> np.ndarray | None:
    """``cv2.imread`` with its exceptions (an image too large, a broken stream) raised as ``error``."""
    import cv2

    try:
        return cv2.imread(str(path), flags)
    except cv2.error as err:
        reason = str(err).strip().splitlines()[-1] if str(err).strip() else "decoder error"
        raise error(f"{path}: OpenCV cannot read the image ({reason})") from None
