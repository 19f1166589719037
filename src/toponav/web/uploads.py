"""Uploaded images: bounded in size, decoded with Pillow (never trusted by name), names sanitised.

An upload is accepted only when Pillow decodes it as one of :data:`IMAGE_FORMATS`, within
:data:`MAX_UPLOAD_BYTES` and :data:`MAX_PIXELS`; it is then re-encoded as PNG, so what reaches the
map's folder is always a fresh PNG named by the server, never the client's bytes or file name.
"""

from __future__ import annotations

import io
import re
import warnings

import numpy as np

from toponav.core.errors import ConfigError

#: Largest upload accepted [bytes].
MAX_UPLOAD_BYTES = 20 * 1024 * 1024
#: Largest image accepted [pixels]: above this Pillow would decompress a bomb.
MAX_PIXELS = 40_000_000
#: Image formats accepted, as Pillow names them (decided from the content).
IMAGE_FORMATS = ("PNG", "JPEG", "BMP", "TIFF", "PPM", "GIF", "WEBP")


def safe_name(name: str | None, default: str = "upload") -> str:
    """A display name from a client's file name: its last path part, letters, digits, ``._-`` only,
    at most 64 characters (``../../etc/passwd`` -> ``passwd``). Never used as a path."""
    base = re.split(r"[\\/]", str(name or ""))[-1]
    base = re.sub(r"[^A-Za-z0-9._-]", "_", base).lstrip(".")[:64]
    return base or default


def decode_image(data: bytes, field: str = "file") -> tuple[np.ndarray, str]:
    """Decode an uploaded image: ``(H, W)`` grey or ``(H, W, 3|4)`` uint8 pixels and Pillow's format name.

    Raises
    ------
    ConfigError
        Empty, over :data:`MAX_UPLOAD_BYTES`, not an image Pillow reads (a PDF renamed ``.png``),
        a format not in :data:`IMAGE_FORMATS`, or over :data:`MAX_PIXELS`.
    """
    from PIL import Image, UnidentifiedImageError

    if len(data) == 0:
        raise ConfigError(f"{field}: the file is empty (0 bytes); expected a PNG, JPEG, ... image")
    if len(data) > MAX_UPLOAD_BYTES:
        raise ConfigError(f"{field}: {len(data)} bytes is over the limit of {MAX_UPLOAD_BYTES // (1024 * 1024)} MB")
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(io.BytesIO(data)) as im:
                fmt = im.format or "?"
                if fmt not in IMAGE_FORMATS:
                    raise ConfigError(f"{field}: a {fmt} image; expected one of {', '.join(IMAGE_FORMATS)}")
                w, h = im.size
                if w * h > MAX_PIXELS:
                    raise ConfigError(f"{field}: {w} x {h} pixels is over the limit of {MAX_PIXELS} pixels")
                im.load()
                if im.mode not in ("L", "RGB", "RGBA"):
                    im = im.convert("RGBA" if "A" in im.getbands() else "L" if im.mode in ("1", "I", "I;16") else "RGB")
                arr = np.asarray(im, dtype=np.uint8).copy()
    except ConfigError:
        raise
    except (UnidentifiedImageError, Image.DecompressionBombError, Image.DecompressionBombWarning):
        raise ConfigError(
            f"{field}: not an image (its content is no PNG, JPEG, BMP, TIFF, PGM, GIF or WebP, whatever its name)"
        ) from None
    except (OSError, ValueError, SyntaxError) as err:
        raise ConfigError(f"{field}: a damaged image ({err})") from None
    return arr, fmt


def encode_png(pixels: np.ndarray) -> bytes:
    """PNG bytes of ``pixels`` (grey or RGB(A) uint8)."""
    from PIL import Image

    buf = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(pixels)).save(buf, format="PNG")
    return buf.getvalue()
