"""Fourier signature of a panorama (Menegatti et al.), a rotation-invariant global descriptor.

The grey panorama is averaged into a few horizontal bands; each band's
discrete Fourier transform along the image columns is taken, and the
magnitudes of its first coefficients form the signature. Turning the robot
shifts the panorama circularly, which changes only the phases, so the
magnitudes do not depend on the heading. The DC term (the band's mean
brightness) is left out and the signature is L2-normalised, so a global
gain change does not alter it either. :func:`fourier_shift` recovers the
heading change between two panoramas from the phases of the first harmonic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np

from toponav.core.errors import ConfigError
from toponav.vision.retrieval import l2_normalise


@dataclass(frozen=True)
class FourierConfig:
    """``bands``: horizontal bands; ``coeffs``: coefficients kept per band (after the DC term)."""

    bands: int = 8
    coeffs: int = 24

    def __post_init__(self) -> None:
        if int(self.bands) < 1 or int(self.coeffs) < 1:
            raise ConfigError("Fourier signature needs bands >= 1 and coeffs >= 1")

    @property
    def dim(self) -> int:
        """Signature length."""
        return int(self.bands) * int(self.coeffs)


def _bands(image: np.ndarray, bands: int) -> np.ndarray:
    a = np.asarray(image)
    g = cv2.cvtColor(a, cv2.COLOR_RGB2GRAY) if a.ndim == 3 else a
    g = g.astype(np.float32)
    h, w = g.shape
    if bands > h:
        raise ConfigError(f"cannot cut a {h}-row image into {bands} bands")
    return cv2.resize(g, (w, bands), interpolation=cv2.INTER_AREA)


def fourier_signature(image: np.ndarray, config: FourierConfig | None = None) -> np.ndarray:
    """Signature ``(bands * coeffs,)`` float32 of one panorama ``(H, W, 3)`` or ``(H, W)``."""
    c = config or FourierConfig()
    b = _bands(image, int(c.bands))
    if int(c.coeffs) >= b.shape[1] // 2:
        raise ConfigError(f"coeffs must be below half the image width ({b.shape[1] // 2})")
    f = np.fft.rfft(b, axis=1)[:, 1 : 1 + int(c.coeffs)]
    return l2_normalise(np.abs(f).ravel())


def fourier_shift(image_a: np.ndarray, image_b: np.ndarray, bands: int = 8) -> float:
    """Circular shift [columns] that best maps panorama ``a`` onto ``b`` (``b[x] ~ a[x - shift]``).

    Found by phase correlation over all bands (whole-pixel resolution);
    the result is in ``[-W/2, W/2)``.
    """
    a, b = _bands(image_a, bands), _bands(image_b, bands)
    if a.shape != b.shape:
        raise ConfigError(f"panoramas differ in size: {a.shape} vs {b.shape}")
    fa, fb = np.fft.fft(a, axis=1), np.fft.fft(b, axis=1)
    cross = (fb * np.conj(fa)).sum(axis=0)
    corr = np.fft.ifft(cross / np.maximum(np.abs(cross), 1e-12)).real
    w = a.shape[1]
    s = int(np.argmax(corr))
    return float(s - w if s >= w / 2 else s)


def shift_to_rotation(shift_px: float, width: int) -> float:
    """Heading change [rad] of the robot for a panorama shift [px] (``b`` turned left -> image moves right)."""
    return float(shift_px) * 2.0 * math.pi / float(width)
