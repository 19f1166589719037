"""Camera models: image pixels <-> viewing directions (bearing, elevation).

Pixel coordinates follow OpenCV: ``x`` to the right, ``y`` down, the centre
of pixel ``[row, col]`` at ``(x, y) = (col, row)``. Directions are in the
``camera`` frame (REP 103: x forward, y left, z up): the *bearing* is the
azimuth [rad], zero straight ahead and counter-clockwise positive seen from
above, in ``[-pi, pi)``; the *elevation* [rad] is the angle above the
horizontal plane.

Two models share one interface:

- :class:`CylindricalCamera`: a 360 deg cylindrical panorama. The bearing is
  linear in ``x`` (straight ahead in the middle, behind at both edges, left
  of the robot on the left of the image); ``y`` is linear in
  ``tan(elevation)``, so vertical lines stay vertical and the image of a wall
  of height ``z`` at horizontal distance ``d`` spans ``f * z / d`` pixels.
- :class:`PinholeRing`: ``n`` pinhole cameras facing outwards at equal yaw
  steps, one facing forward, their images side by side in decreasing bearing
  order like the panorama.

Both expose, per image column, its bearing and the factor ``k`` such that a
point at height ``z`` above the optical centre and horizontal distance ``d``
projects to ``y = cy - k * z / d``; the renderer uses these.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.types import CameraSpec

TWO_PI = 2.0 * math.pi


def _wrap(a):
    return (np.asarray(a, dtype=np.float64) + math.pi) % TWO_PI - math.pi


@dataclass(frozen=True)
class CylindricalCamera:
    """A 360 deg cylindrical panorama of ``width`` x ``height`` pixels.

    Parameters
    ----------
    width, height
        Image size [px].
    vfov_deg
        Vertical field of view [deg], symmetric about the horizon.
    """

    width: int = 512
    height: int = 128
    vfov_deg: float = 60.0

    def __post_init__(self) -> None:
        if self.width < 8 or self.height < 8:
            raise ConfigError(f"image must be at least 8 x 8 px, got {self.width} x {self.height}")
        if not 0.0 < self.vfov_deg < 180.0:
            raise ConfigError(f"vfov_deg must be in (0, 180), got {self.vfov_deg!r}")

    @property
    def wraps(self) -> bool:
        """True: the left and right image edges are neighbours."""
        return True

    @property
    def shape(self) -> tuple[int, int]:
        """``(height, width)`` [px]."""
        return (self.height, self.width)

    @property
    def cy(self) -> float:
        """Row coordinate of the horizon [px]."""
        return self.height / 2.0 - 0.5

    @property
    def f(self) -> float:
        """Vertical focal length [px per unit of ``tan(elevation)``]."""
        return (self.height / 2.0) / math.tan(math.radians(self.vfov_deg) / 2.0)

    @property
    def rad_per_px(self) -> float:
        """Bearing step of one column [rad]."""
        return TWO_PI / self.width

    def column_bearings(self) -> np.ndarray:
        """``(width,)`` bearing [rad] of each column's centre."""
        return self.bearing(np.arange(self.width, dtype=np.float64))

    def column_scales(self) -> np.ndarray:
        """``(width,)`` factor ``k`` [px]: ``y = cy - k * z / d`` (see the module docstring)."""
        return np.full(self.width, self.f)

    def bearing(self, x) -> np.ndarray:
        """Bearing [rad] of image column coordinate(s) ``x`` [px]."""
        return _wrap(math.pi - (np.asarray(x, dtype=np.float64) + 0.5) * self.rad_per_px)

    def pixel_to_ray(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Bearing and elevation [rad] of pixel coordinates ``x``, ``y`` [px] (any matching shapes)."""
        x = np.asarray(x, dtype=np.float64)
        y = np.asarray(y, dtype=np.float64)
        return self.bearing(x), np.arctan((self.cy - y) / self.f)

    def ray_to_pixel(self, bearing, elevation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pixel coordinates ``(x, y)`` [px] of directions, and a mask of those inside the image."""
        b = _wrap(bearing)
        el = np.asarray(elevation, dtype=np.float64)
        x = ((math.pi - b) / self.rad_per_px - 0.5) % self.width
        y = self.cy - self.f * np.tan(el)
        ok = (np.abs(el) < math.pi / 2) & (y >= -0.5) & (y < self.height - 0.5)
        return x, y, ok

    def angular_size(self, x, y, size) -> np.ndarray:
        """Bearing extent [rad] of a feature of diameter ``size`` [px] centred at ``(x, y)``."""
        del y
        return np.asarray(size, dtype=np.float64) * self.rad_per_px * np.ones_like(np.asarray(x, dtype=np.float64))


@dataclass(frozen=True)
class PinholeRing:
    """``n_cameras`` outward pinhole cameras, their images side by side.

    Slot ``j`` (left to right) holds the camera with yaw ``(n // 2 - j) * 360 / n``
    deg, so the forward camera sits at slot ``n // 2`` and bearings decrease
    from left to right, as in a panorama.

    Parameters
    ----------
    n_cameras
        Number of cameras.
    cam_width, height
        Size [px] of one camera's image; the strip is ``n_cameras * cam_width`` wide.
    hfov_deg, vfov_deg
        Fields of view [deg] of one camera.
    """

    n_cameras: int = 5
    cam_width: int = 128
    height: int = 96
    hfov_deg: float = 72.0
    vfov_deg: float = 60.0

    def __post_init__(self) -> None:
        if self.n_cameras < 1 or self.cam_width < 8 or self.height < 8:
            raise ConfigError("a pinhole ring needs >= 1 camera of at least 8 x 8 px")
        for name in ("hfov_deg", "vfov_deg"):
            v = getattr(self, name)
            if not 0.0 < v < 180.0:
                raise ConfigError(f"{name} must be in (0, 180), got {v!r}")

    @property
    def wraps(self) -> bool:
        """False: the strip's edges are separate images."""
        return False

    @property
    def width(self) -> int:
        """Width [px] of the whole strip."""
        return self.n_cameras * self.cam_width

    @property
    def shape(self) -> tuple[int, int]:
        """``(height, width)`` [px] of the strip."""
        return (self.height, self.width)

    @property
    def cy(self) -> float:
        return self.height / 2.0 - 0.5

    @property
    def cx(self) -> float:
        """Column of the optical axis inside one camera's image [px]."""
        return self.cam_width / 2.0 - 0.5

    @property
    def fx(self) -> float:
        return (self.cam_width / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)

    @property
    def fy(self) -> float:
        return (self.height / 2.0) / math.tan(math.radians(self.vfov_deg) / 2.0)

    def yaws(self) -> np.ndarray:
        """``(n_cameras,)`` yaw [rad] of the camera in each slot."""
        j = np.arange(self.n_cameras)
        return _wrap((self.n_cameras // 2 - j) * (TWO_PI / self.n_cameras))

    def _split(self, x):
        x = np.asarray(x, dtype=np.float64)
        j = np.clip(np.floor((x + 0.5) / self.cam_width), 0, self.n_cameras - 1).astype(np.int64)
        a = (x - j * self.cam_width - self.cx) / self.fx
        return j, a

    def column_bearings(self) -> np.ndarray:
        return self.bearing(np.arange(self.width, dtype=np.float64))

    def column_scales(self) -> np.ndarray:
        _, a = self._split(np.arange(self.width, dtype=np.float64))
        return self.fy * np.sqrt(1.0 + a * a)

    def bearing(self, x) -> np.ndarray:
        j, a = self._split(x)
        return _wrap(self.yaws()[j] - np.arctan(a))

    def pixel_to_ray(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        j, a = self._split(x)
        y = np.asarray(y, dtype=np.float64)
        b = _wrap(self.yaws()[j] - np.arctan(a))
        el = np.arctan2((self.cy - y) / self.fy, np.sqrt(1.0 + a * a))
        return b, el

    def ray_to_pixel(self, bearing, elevation) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        b = _wrap(bearing)
        el = np.asarray(elevation, dtype=np.float64)
        off = _wrap(b[..., None] - self.yaws())  # (..., n)
        j = np.argmin(np.abs(off), axis=-1)
        o = np.take_along_axis(off, j[..., None], axis=-1)[..., 0]
        a = -np.tan(np.clip(o, -1.5, 1.5))
        xl = self.cx + self.fx * a
        y = self.cy - self.fy * np.tan(el) * np.sqrt(1.0 + a * a)
        ok = (np.abs(o) < math.radians(self.hfov_deg) / 2) & (xl >= -0.5) & (xl < self.cam_width - 0.5)
        ok &= (y >= -0.5) & (y < self.height - 0.5) & (np.abs(el) < math.pi / 2)
        return j * self.cam_width + xl, y, ok

    def angular_size(self, x, y, size) -> np.ndarray:
        del y
        _, a = self._split(x)
        return np.asarray(size, dtype=np.float64) / (self.fx * (1.0 + a * a))


CameraGeometry = CylindricalCamera | PinholeRing
"""Either camera model."""


def camera_model(spec: CameraSpec) -> CameraGeometry:
    """The camera model of a :class:`~toponav.core.types.CameraSpec`."""
    if spec.kind == "panorama":
        return CylindricalCamera(int(spec.width), int(spec.height), float(spec.vfov_deg))
    n = int(spec.n_cameras)
    hfov = spec.hfov_deg if spec.hfov_deg is not None else 360.0 / n
    if hfov >= 180.0:
        raise ConfigError(f"a pinhole camera's hfov must be < 180 deg (n_cameras={n} gives {hfov:.0f})")
    ring = PinholeRing(n, int(spec.width) // n, int(spec.height), float(hfov), float(spec.vfov_deg))
    return ring
