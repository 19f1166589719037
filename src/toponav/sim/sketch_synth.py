"""Synthetic hand-drawn sketches of a world, for evaluating navigation on sketched maps.

A person sketching a building draws its walls only, topologically right but
metrically wrong: some parts stretched, others squeezed, the whole slightly
rotated, long walls a little bent, every stroke wobbling and drawn with the
same pen whatever the local scale. :func:`synthesize_sketch` draws such a
sketch of a world and keeps the exact map between the two, a
:class:`SketchWarp`::

    p_sketch = R(rotation) @ F(p_world - world_origin) + offset
    F(x, y)  = (f(x) + bend_x(y), g(y) + bend_y(x))

``f`` and ``g`` are piecewise linear and increasing (their slopes are the local
scale factors ``a`` and ``b`` of the sketch model ``dPhi ~ R(phi) diag(a, b)``,
with jumps between regions), ``bend_*`` are small long-wavelength sinusoids. The
map is a bijection of the plane (a diffeomorphism away from the knots), so the
sketch keeps the world's topology: rooms that walls close in the world are
closed in the sketch and doors that are open stay open (gaps narrower than a
robot may close). :func:`write_sketch_scenario` writes the sketch as a ROS map
with a scenario whose places carry both frames.
"""

from __future__ import annotations

import json
import logging
import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from scipy import ndimage as ndi

from toponav.core.errors import ConfigError, MapFormatError
from toponav.core.fileio import atomic_write_text
from toponav.core.rng import spawn_rngs
from toponav.core.se2 import wrap_angle
from toponav.io.ros_map import load_ros_map, save_ros_map
from toponav.maps.grid import FREE, OCCUPIED, UNKNOWN, GridGeometry, OccupancyGrid

logger = logging.getLogger(__name__)

QUALITIES = ("good", "fair", "poor")


@dataclass(frozen=True)
class _QualitySpec:
    scale_lo: float  # smallest local scale factor
    scale_hi: float  # largest local scale factor
    max_rotation_deg: float
    bend_fraction: float  # bend amplitude as a fraction of the building's extent
    jitter_std: float  # stroke wobble [m]


_QUALITY = {
    "good": _QualitySpec(0.85, 1.15, 3.0, 0.0, 0.01),
    "fair": _QualitySpec(0.70, 1.35, 6.0, 0.01, 0.02),
    "poor": _QualitySpec(0.60, 1.60, 10.0, 0.03, 0.03),
}

FURNITURE_MAX_AREA = 1.5  # [m^2] occupied components smaller than this are not walls...
WALL_MIN_EXTENT = 2.5  # [m] ...unless they stretch this far (thin walls of real SLAM maps)
SKETCH_MARGIN = 0.5  # [m] paper around the drawn building
OPEN_GAP = 0.6  # [m] gaps at least this wide in the world stay open in the sketch
NUDGE_RADIUS = 1.0  # [m] how far a place may move off the ink in the sketch
_THICK = 0.35  # [m] ink deeper than this from its edge is a solid block and drawn filled
_MIN_REGIONS, _MAX_REGIONS = 2, 5
_SPECK_AREA = 0.1  # [m^2] enclosed paper smaller than this is inked in
_BEND_MAX_SLOPE = 0.1  # |d bend| <= this * the smallest slope of the axis it bends
_JITTER_TERMS = 6
_JITTER_WAVELENGTH = (1.0, 3.0)  # [m]
_SAMPLE_SPACING = 0.25  # [m] world samples of the topology check


# --------------------------------------------------------------------------- the warp


def _as_floats(v, name: str) -> tuple[float, ...]:
    try:
        t = tuple(float(x) for x in v)
    except (TypeError, ValueError):
        raise ConfigError(f"sketch warp {name} must be a sequence of numbers, got {v!r}") from None
    if not all(math.isfinite(x) for x in t):
        raise ConfigError(f"sketch warp {name} must be finite, got {v!r}")
    return t


@dataclass(frozen=True)
class SketchWarp:
    """Exact map world -> sketch.

    ``sketch = R(rotation) @ F(world - world_origin) + offset`` with
    ``F(x, y) = (f(x) + bend_x(y), g(y) + bend_y(x))``; ``f`` and ``g`` are
    piecewise linear, increasing, ``f(0) = g(0) = 0``, with slopes
    ``x_slopes[i]`` between ``x_knots[i-1]`` and ``x_knots[i]`` (the first and
    last slope extend to infinity); ``bend_x(y) = A sin(2 pi y / L + phase)`` for
    ``bend_x = (A, L, phase)`` and likewise ``bend_y(x)``.

    Parameters
    ----------
    world_origin
        ``(x, y)`` [m, world frame] where ``F`` is anchored (the building's lower-left corner).
    rotation
        Rotation [rad] of the sketch frame: the world's walls appear rotated by this in the sketch.
    offset
        ``(x, y)`` [m, sketch frame] of the image of ``world_origin`` (before bending).
    x_knots, y_knots
        Strictly increasing breakpoints [m] of ``f`` and ``g``, relative to ``world_origin``.
    x_slopes, y_slopes
        Positive slopes [sketch m / world m], one more than knots: the local scale factors.
    bend_x, bend_y
        ``(amplitude [m], wavelength [m], phase [rad])`` of the two bends. The
        largest bend slopes must stay well below the scale factors
        (``max|bend_x'| / min(x_slopes) * max|bend_y'| / min(y_slopes) <= 0.25``)
        so that the map stays a bijection and its inverse converges fast.
    """

    world_origin: tuple[float, float]
    rotation: float
    offset: tuple[float, float]
    x_knots: tuple[float, ...]
    x_slopes: tuple[float, ...]
    y_knots: tuple[float, ...]
    y_slopes: tuple[float, ...]
    bend_x: tuple[float, float, float] = (0.0, 1.0, 0.0)
    bend_y: tuple[float, float, float] = (0.0, 1.0, 0.0)

    def __post_init__(self) -> None:
        for name, n in (("world_origin", 2), ("offset", 2), ("bend_x", 3), ("bend_y", 3)):
            t = _as_floats(getattr(self, name), name)
            if len(t) != n:
                raise ConfigError(f"sketch warp {name} must have {n} numbers, got {getattr(self, name)!r}")
            object.__setattr__(self, name, t)
        rot = float(self.rotation)
        if not math.isfinite(rot):
            raise ConfigError(f"sketch warp rotation must be finite, got {self.rotation!r}")
        object.__setattr__(self, "rotation", rot)
        for axis in ("x", "y"):
            knots = _as_floats(getattr(self, f"{axis}_knots"), f"{axis}_knots")
            slopes = _as_floats(getattr(self, f"{axis}_slopes"), f"{axis}_slopes")
            if len(slopes) != len(knots) + 1:
                raise ConfigError(
                    f"sketch warp {axis}_slopes must have one more entry than {axis}_knots "
                    f"({len(knots) + 1}), got {len(slopes)}"
                )
            if any(b <= a for a, b in zip(knots, knots[1:], strict=False)):
                raise ConfigError(f"sketch warp {axis}_knots must be strictly increasing, got {knots!r}")
            if min(slopes) <= 0:
                raise ConfigError(f"sketch warp {axis}_slopes must be positive, got {slopes!r}")
            object.__setattr__(self, f"{axis}_knots", knots)
            object.__setattr__(self, f"{axis}_slopes", slopes)
        for name in ("bend_x", "bend_y"):
            amp, wavelength, _ = getattr(self, name)
            if amp < 0 or wavelength <= 0:
                raise ConfigError(
                    f"sketch warp {name} must be (amplitude >= 0, wavelength > 0, phase), got {getattr(self, name)!r}"
                )
        c = self._bend_slope(self.bend_x) / min(self.x_slopes) * (self._bend_slope(self.bend_y) / min(self.y_slopes))
        if c > 0.25:
            raise ConfigError(
                f"sketch warp bends are too steep for its scale factors (coupling {c:.3g} > 0.25): "
                "the map would not stay a bijection"
            )

    # -- pieces ----------------------------------------------------------------------------
    @staticmethod
    def _bend_slope(bend: tuple[float, float, float]) -> float:
        return 2.0 * math.pi * bend[0] / bend[1]

    @staticmethod
    def _pl(t: np.ndarray, knots: tuple[float, ...], slopes: tuple[float, ...]) -> np.ndarray:
        out = slopes[0] * t
        for k, s0, s1 in zip(knots, slopes[:-1], slopes[1:], strict=True):
            out = out + (s1 - s0) * np.maximum(t - k, 0.0)
        return out

    @staticmethod
    def _pl_slope(t: np.ndarray, knots: tuple[float, ...], slopes: tuple[float, ...]) -> np.ndarray:
        idx = np.searchsorted(np.asarray(knots, dtype=np.float64), t, side="right")
        return np.asarray(slopes, dtype=np.float64)[idx]

    @classmethod
    def _pl_inverse(cls, u: np.ndarray, knots: tuple[float, ...], slopes: tuple[float, ...]) -> np.ndarray:
        k = np.asarray(knots, dtype=np.float64)
        s = np.asarray(slopes, dtype=np.float64)
        if k.size == 0:
            return u / s[0]
        fk = cls._pl(k, knots, slopes)
        idx = np.searchsorted(fk, u, side="right")  # segment of each value
        anchor = np.maximum(idx - 1, 0)  # segment 0 is anchored at the first knot too
        return k[anchor] + (u - fk[anchor]) / s[idx]

    @staticmethod
    def _bend(t: np.ndarray, bend: tuple[float, float, float]) -> np.ndarray:
        amp, wavelength, phase = bend
        if amp == 0.0:
            return np.zeros_like(t)
        return amp * np.sin(2.0 * math.pi * t / wavelength + phase)

    @staticmethod
    def _bend_d(t: np.ndarray, bend: tuple[float, float, float]) -> np.ndarray:
        amp, wavelength, phase = bend
        if amp == 0.0:
            return np.zeros_like(t)
        w = 2.0 * math.pi / wavelength
        return amp * w * np.cos(w * t + phase)

    def _rot(self) -> np.ndarray:
        c, s = math.cos(self.rotation), math.sin(self.rotation)
        return np.array([[c, -s], [s, c]])

    @staticmethod
    def _points(xy, what: str) -> tuple[np.ndarray, bool]:
        p = np.asarray(xy, dtype=np.float64)
        if p.shape == (2,):
            return p[None, :], True
        if p.ndim != 2 or p.shape[1] != 2:
            raise ConfigError(f"{what} must be (2,) or (N, 2) points, got shape {p.shape}")
        return p, False

    def _forward_local(self, x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        u = self._pl(x, self.x_knots, self.x_slopes) + self._bend(y, self.bend_x)
        v = self._pl(y, self.y_knots, self.y_slopes) + self._bend(x, self.bend_y)
        return u, v

    def _inverse_local(self, u: np.ndarray, v: np.ndarray, tol: float) -> tuple[np.ndarray, np.ndarray]:
        # Gauss-Seidel on x = f^-1(u - bend_x(y)), y = g^-1(v - bend_y(x)): a contraction with
        # factor max|bend_x'|/min f' * max|bend_y'|/min g' <= 0.25 (checked in __post_init__).
        y = self._pl_inverse(v, self.y_knots, self.y_slopes)
        x = self._pl_inverse(u - self._bend(y, self.bend_x), self.x_knots, self.x_slopes)
        if self.bend_x[0] == 0.0 or self.bend_y[0] == 0.0:
            y = self._pl_inverse(v - self._bend(x, self.bend_y), self.y_knots, self.y_slopes)
            return x, y
        for _ in range(200):
            y_new = self._pl_inverse(v - self._bend(x, self.bend_y), self.y_knots, self.y_slopes)
            x_new = self._pl_inverse(u - self._bend(y_new, self.bend_x), self.x_knots, self.x_slopes)
            step = max(float(np.max(np.abs(x_new - x), initial=0.0)), float(np.max(np.abs(y_new - y), initial=0.0)))
            x, y = x_new, y_new
            if step <= tol:
                break
        return x, y

    # -- public ----------------------------------------------------------------------------
    def world_to_sketch(self, xy) -> np.ndarray:
        """Sketch positions ``(N, 2)`` or ``(2,)`` [m, sketch frame] of world points of the same shape."""
        p, single = self._points(xy, "world points")
        u, v = self._forward_local(p[:, 0] - self.world_origin[0], p[:, 1] - self.world_origin[1])
        c, s = math.cos(self.rotation), math.sin(self.rotation)
        out = np.stack([c * u - s * v + self.offset[0], s * u + c * v + self.offset[1]], axis=-1)
        return out[0] if single else out

    def sketch_to_world(self, xy) -> np.ndarray:
        """World positions ``(N, 2)`` or ``(2,)`` [m] of sketch points of the same shape (exact inverse, 1e-12 m)."""
        return self._sketch_to_world(xy, tol=1e-12)

    def _sketch_to_world(self, xy, tol: float) -> np.ndarray:
        p, single = self._points(xy, "sketch points")
        c, s = math.cos(self.rotation), math.sin(self.rotation)
        tx, ty = p[:, 0] - self.offset[0], p[:, 1] - self.offset[1]
        x, y = self._inverse_local(c * tx + s * ty, -s * tx + c * ty, tol)
        out = np.stack([x + self.world_origin[0], y + self.world_origin[1]], axis=-1)
        return out[0] if single else out

    def local_scale(self, xy_world) -> np.ndarray:
        """Local scale factors ``(a, b)`` at world points: ``(N, 2)``, or ``(2,)`` for one point.

        ``a`` (``b``) is the stretch [sketch m / world m] of a step along the world's
        x (y) axis, measured along its image direction in the sketch, the sketch
        axis rotated by :attr:`rotation`: the diagonal of ``R(rotation)^T J``
        (``f'(x)`` and ``g'(y)``; at a knot the slope beyond it).
        """
        p, single = self._points(xy_world, "world points")
        a = self._pl_slope(p[:, 0] - self.world_origin[0], self.x_knots, self.x_slopes)
        b = self._pl_slope(p[:, 1] - self.world_origin[1], self.y_knots, self.y_slopes)
        out = np.stack([a, b], axis=-1)
        return out[0] if single else out

    def jacobian(self, xy_world) -> np.ndarray:
        """``d p_sketch / d p_world`` at world points: ``(N, 2, 2)``, or ``(2, 2)`` for one point."""
        p, single = self._points(xy_world, "world points")
        x, y = p[:, 0] - self.world_origin[0], p[:, 1] - self.world_origin[1]
        d = np.empty((p.shape[0], 2, 2))
        d[:, 0, 0] = self._pl_slope(x, self.x_knots, self.x_slopes)
        d[:, 0, 1] = self._bend_d(y, self.bend_x)
        d[:, 1, 0] = self._bend_d(x, self.bend_y)
        d[:, 1, 1] = self._pl_slope(y, self.y_knots, self.y_slopes)
        j = np.einsum("ij,njk->nik", self._rot(), d)
        return j[0] if single else j

    def heading_to_sketch(self, theta_world):
        """Heading [rad] in the sketch of a world heading: ``theta + rotation``, wrapped.

        The diagonal scaling keeps the axis directions, so this is exact along
        the axes and approximate in between.
        """
        out = wrap_angle(np.asarray(theta_world, dtype=np.float64) + self.rotation)
        return float(out) if np.ndim(out) == 0 else out

    def scale_range(self) -> tuple[float, float]:
        """Smallest and largest scale factor over both axes."""
        s = self.x_slopes + self.y_slopes
        return min(s), max(s)

    def to_dict(self) -> dict:
        """Plain JSON-able mapping (floats and lists) that :meth:`from_dict` reads back exactly."""
        return {f.name: (list(v) if isinstance(v := getattr(self, f.name), tuple) else v) for f in fields(self)}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> SketchWarp:
        """Inverse of :meth:`to_dict`; keys that are not warp fields are ignored."""
        if not isinstance(d, Mapping):
            raise ConfigError(f"sketch warp must be a mapping, got {type(d).__name__}")
        kw = {}
        for f in fields(cls):
            if f.name in d:
                kw[f.name] = d[f.name]
            elif f.name not in ("bend_x", "bend_y"):
                raise ConfigError(f"sketch warp: missing field {f.name!r}")
        return cls(**kw)


# --------------------------------------------------------------------------- the sketch


@dataclass(frozen=True, eq=False)
class Sketch:
    """A synthetic hand-drawn sketch of a world.

    Parameters
    ----------
    grid
        The drawn sketch as a map in the sketch frame (origin ``(0, 0, 0)``):
        ink occupied, the building's inside free, paper outside it unknown.
    warp
        The exact map world -> sketch.
    quality
        One of :data:`QUALITIES`.
    seed
        The seed it was drawn with.
    """

    grid: OccupancyGrid
    warp: SketchWarp
    quality: str
    seed: int


def _check_quality(quality) -> _QualitySpec:
    if quality not in _QUALITY:
        raise ConfigError(f"quality must be one of {', '.join(QUALITIES)}, got {quality!r}")
    return _QUALITY[quality]


def wall_mask(world: OccupancyGrid, furniture_max_area: float = FURNITURE_MAX_AREA) -> np.ndarray:
    """What a person draws of ``world``: its occupied cells less the furniture and pillars.

    An occupied 8-connected component is a wall when its area is at least
    ``furniture_max_area`` [m^2] or its bounding box spans at least
    ``WALL_MIN_EXTENT`` (the one- or two-cell walls of a real SLAM map); the
    rest is furniture unless it (alone or with other small ones) closes a
    space of at least ``OPEN_GAP^2`` (a closet's walls).

    Returns
    -------
    numpy.ndarray
        ``(rows, cols)`` bool on ``world``'s geometry.
    """
    occ = world.occupied
    lab, n = ndi.label(occ, structure=np.ones((3, 3), dtype=bool))
    if n == 0:
        return occ.copy()
    cell_area = world.resolution**2
    keep = np.bincount(lab.ravel(), minlength=n + 1) * cell_area >= furniture_max_area
    for k, sl in enumerate(ndi.find_objects(lab), start=1):
        if sl is not None and not keep[k]:
            span = np.hypot(sl[0].stop - sl[0].start, sl[1].stop - sl[1].start) * world.resolution
            keep[k] = span >= WALL_MIN_EXTENT
    keep[0] = False
    small = occ & ~keep[lab]
    if small.any():
        holes = ndi.binary_fill_holes(small) & ~small & ~occ
        hole_lab, n_holes = ndi.label(holes)
        if n_holes:
            big = np.bincount(hole_lab.ravel(), minlength=n_holes + 1) * cell_area >= OPEN_GAP**2
            big[0] = False
            rim = ndi.binary_dilation(big[hole_lab], structure=np.ones((3, 3), dtype=bool)) & small
            keep[np.unique(lab[rim])] = True
            keep[0] = False
    walls = keep[lab]
    eight = np.ones((3, 3), dtype=bool)
    if (ndi.binary_dilation(world.free, structure=eight) & world.unknown).any():
        # A real map often ends in unknown space, not at a wall (windows, open doors, laser spikes): the
        # person draws the outline of the space a robot fits in, furniture inside it left out.
        r = max(1, int(round(0.5 * OPEN_GAP / world.resolution)))
        yy, xx = np.mgrid[-r : r + 1, -r : r + 1]
        roomy = ndi.binary_opening(world.free, structure=(xx**2 + yy**2) <= r * r)
        rest, n_rest = ndi.label(~roomy, structure=eight)
        border = np.unique(np.concatenate([rest[0], rest[-1], rest[:, 0], rest[:, -1]]))
        small = np.bincount(rest.ravel(), minlength=n_rest + 1) * cell_area < furniture_max_area
        for k, sl in enumerate(ndi.find_objects(rest), start=1):
            if sl is not None and small[k]:
                span = np.hypot(sl[0].stop - sl[0].start, sl[1].stop - sl[1].start) * world.resolution
                small[k] = span < WALL_MIN_EXTENT
        small[border] = False
        small[0] = False
        inside = roomy | small[rest]
        walls = ndi.binary_dilation(inside, structure=eight) & ~inside
    return walls


def _unit(rng: np.random.Generator, n: int | None = None):
    return rng.uniform(-1.0, 1.0, size=n)


def _draw_knots(rng: np.random.Generator, extent: float, n_regions: int) -> np.ndarray:
    n = n_regions - 1
    gap = min(max(0.1 * extent, 1.0), 0.7 * extent / max(n, 1))
    lo, hi = 0.15 * extent, 0.85 * extent
    for _ in range(100):
        k = np.sort(rng.uniform(lo, hi, size=n))
        if n <= 1 or np.min(np.diff(k)) >= gap:
            return k
    return np.linspace(lo, hi, n)


def _log_scale(u: np.ndarray, spec: _QualitySpec) -> np.ndarray:
    # u in [-1, 1] -> a scale in [lo, hi]: the same u gives a wider spread for a worse quality.
    return np.where(u >= 0.0, np.exp(u * math.log(spec.scale_hi)), np.exp(-u * math.log(spec.scale_lo)))


def _draw_warp(
    rng: np.random.Generator, spec: _QualitySpec, lo: np.ndarray, size: np.ndarray
) -> tuple[tuple, tuple, tuple, tuple, float, tuple, tuple]:
    """Knots, slopes, rotation and bends of a warp (offset left to the caller)."""
    knots, units = [], []
    for axis in range(2):
        n_regions = int(rng.integers(_MIN_REGIONS, _MAX_REGIONS + 1))
        knots.append(_draw_knots(rng, float(size[axis]), n_regions))
        units.append(_unit(rng, n_regions))
    # One discontinuous change of scale, as where one half of a sketch is drawn smaller.
    axis = int(rng.integers(0, 2))
    j = int(rng.integers(0, knots[axis].size))
    small, large = rng.uniform(-1.0, -0.5), rng.uniform(0.5, 1.0)
    if rng.random() < 0.5:
        small, large = large, small
    units[axis][j], units[axis][j + 1] = small, large
    slopes = [_log_scale(u, spec) for u in units]
    rotation = math.radians(spec.max_rotation_deg) * float(_unit(rng))
    bends = []
    for axis in range(2):
        # bend_x is a function of y (and bends the walls along y), bend_y one of x.
        # Its amplitude is a fraction of the length of the walls it bends; a long wavelength keeps
        # it a gentle curve, and the slope cap keeps the local frame close to R(phi) diag(a, b).
        arg_extent = float(size[1 - axis])
        wavelength = float(rng.uniform(2.5, 4.0)) * arg_extent
        amp = float(rng.uniform(0.5, 1.0)) * spec.bend_fraction * arg_extent
        amp = min(amp, _BEND_MAX_SLOPE * float(slopes[axis].min()) * wavelength / (2.0 * math.pi))
        phase = float(rng.uniform(0.0, 2.0 * math.pi))
        bends.append((amp, wavelength, phase))
    return (
        tuple(float(v) for v in knots[0]),
        tuple(float(v) for v in slopes[0]),
        tuple(float(v) for v in knots[1]),
        tuple(float(v) for v in slopes[1]),
        rotation,
        bends[0],
        bends[1],
    )


def _cell_centres(geom: GridGeometry) -> tuple[np.ndarray, np.ndarray]:
    """Flat ``(x, y)`` [m] of every cell centre of an unrotated grid at origin ``geom.origin``."""
    rows, cols = geom.shape
    xs = geom.origin[0] + (np.arange(cols) + 0.5) * geom.resolution
    ys = geom.origin[1] + (np.arange(rows) + 0.5) * geom.resolution
    return np.broadcast_to(xs[None, :], geom.shape).ravel(), np.broadcast_to(ys[:, None], geom.shape).ravel()


def _sample(mask_or_values: np.ndarray, geom: GridGeometry, xy: np.ndarray, fill):
    """Nearest-cell values of a grid at map points ``(N, 2)``; ``fill`` outside the grid."""
    cells = geom.world_to_cell(xy)
    inside = geom.contains(cells)
    out = np.full(xy.shape[0], fill, dtype=mask_or_values.dtype)
    rc = cells[inside]
    out[inside] = mask_or_values[rc[:, 0], rc[:, 1]]
    return out


def _jitter_field(rng: np.random.Generator, geom: GridGeometry, std: float) -> tuple[np.ndarray, np.ndarray]:
    """A smooth random displacement ``(dx, dy)`` [m] per cell, each of standard deviation ``std``."""
    rows, cols = geom.shape
    xs = (np.arange(cols) + 0.5) * geom.resolution
    ys = (np.arange(rows) + 0.5) * geom.resolution
    out = []
    amp = std * math.sqrt(2.0 / _JITTER_TERMS)
    for _ in range(2):
        field = np.zeros(geom.shape)
        for _ in range(_JITTER_TERMS):
            wl = rng.uniform(*_JITTER_WAVELENGTH)
            ang = rng.uniform(0.0, 2.0 * math.pi)
            phase = rng.uniform(0.0, 2.0 * math.pi)
            kx, ky = 2.0 * math.pi / wl * math.cos(ang), 2.0 * math.pi / wl * math.sin(ang)
            a = kx * xs + phase
            b = ky * ys
            # sin(a + b) = sin a cos b + cos a sin b, as outer products (cheap on big grids)
            field += amp * (np.cos(b)[:, None] * np.sin(a)[None, :] + np.sin(b)[:, None] * np.cos(a)[None, :])
        out.append(field)
    return out[0], out[1]


def _outside(not_ink: np.ndarray) -> np.ndarray:
    """Cells of ``not_ink`` 4-connected to the grid border."""
    lab, n = ndi.label(not_ink)
    border = np.unique(np.concatenate([lab[0], lab[-1], lab[:, 0], lab[:, -1]]))
    border = border[border > 0]
    is_out = np.zeros(n + 1, dtype=bool)
    is_out[border] = True
    return is_out[lab]


@dataclass(frozen=True)
class _WorldTopology:
    """What the sketch must keep of the world, at sample points at least ``OPEN_GAP / 2`` from any wall."""

    xy: np.ndarray  # (M, 2) world samples inside the building
    room: np.ndarray  # (M,) free-space component (4-connected, inside the building)
    passage: np.ndarray  # (M,) component of the cells farther than OPEN_GAP / 2 from walls


def _world_topology(walls: np.ndarray, geom: GridGeometry, dist: np.ndarray) -> _WorldTopology:
    not_wall = ~walls
    inside = not_wall & ~_outside(not_wall)
    room, _ = ndi.label(inside)
    wide_mask = inside & (dist > 0.5 * OPEN_GAP)
    wide, n_wide = ndi.label(wide_mask)
    step = max(1, round(_SAMPLE_SPACING / geom.resolution))
    sub = np.zeros(walls.shape, dtype=bool)
    sub[step // 2 :: step, step // 2 :: step] = True
    # Every passage keeps at least its deepest cell as a sample.
    if n_wide:
        for r, c in ndi.maximum_position(dist, wide, index=np.arange(1, n_wide + 1)):
            sub[int(r), int(c)] = True
    rc = np.argwhere(sub & wide_mask)
    return _WorldTopology(geom.cell_to_world(rc), room[rc[:, 0], rc[:, 1]], wide[rc[:, 0], rc[:, 1]])


def _topology_kept(data: np.ndarray, geom: GridGeometry, warp: SketchWarp, topo: _WorldTopology) -> bool:
    """Whether the sketch keeps rooms apart, wide passages open and the inside inside."""
    free_lab, _ = ndi.label(data == FREE)
    p = warp.world_to_sketch(topo.xy)
    s = _sample(free_lab, geom, p, 0)
    if np.any(_sample(data, geom, p, UNKNOWN) == UNKNOWN):  # a room leaked to the outside
        return False
    on_free = s > 0
    room, passage, s = topo.room[on_free], topo.passage[on_free], s[on_free]
    if np.unique(passage).size != np.unique(topo.passage).size:  # a room vanished under ink
        return False
    # each sketch component holds one world room (walls still block) ...
    pairs = np.unique(np.stack([s, room], axis=1), axis=0)
    if np.unique(pairs[:, 0]).size != pairs.shape[0]:
        return False
    # ... and each wide passage of the world lies in one sketch component (doors still open).
    pairs = np.unique(np.stack([passage, s], axis=1), axis=0)
    return np.unique(pairs[:, 0]).size == pairs.shape[0]


def _render(
    walls_dist: np.ndarray,
    walls_geom: GridGeometry,
    warp: SketchWarp,
    geom: GridGeometry,
    jitter: tuple[np.ndarray, np.ndarray] | None,
    pen: np.ndarray,
) -> np.ndarray:
    """Sketch cell data ``(rows, cols)`` int8: the warped walls redrawn with a pen, the inside free."""
    res = geom.resolution
    xs, ys = _cell_centres(geom)
    q = warp._sketch_to_world(np.stack([xs, ys], axis=-1), tol=1e-6)
    # Threshold the world's wall distance rather than sampling the wall mask so that no wall,
    # however thin, falls between the samples where the sketch squeezes it.
    s_min = warp.scale_range()[0]
    thr = 0.75 * (walls_geom.resolution + res / s_min)
    ink0 = (_sample(walls_dist, walls_geom, q, np.float64(np.inf)) <= thr).reshape(geom.shape)
    from skimage.morphology import skeletonize

    strokes = ndi.binary_dilation(skeletonize(ink0), structure=pen)
    # Solid blocks (deeper than a wall is thick) are drawn filled.
    depth = ndi.distance_transform_edt(ink0, sampling=res)
    core = depth > _THICK
    if core.any():
        strokes |= ink0 & (ndi.distance_transform_edt(~core, sampling=res) <= _THICK + res)
    if jitter is not None:
        dx, dy = jitter
        rows, cols = geom.shape
        rr = np.clip(np.rint(np.arange(rows)[:, None] - dy / res), 0, rows - 1).astype(np.intp)
        cc = np.clip(np.rint(np.arange(cols)[None, :] - dx / res), 0, cols - 1).astype(np.intp)
        strokes = strokes[rr, cc]
    outside = _outside(~strokes)
    # Specks of paper left between strokes (where a skeleton loops) are inked in.
    specks, n = ndi.label(~strokes & ~outside)
    if n:
        small = np.bincount(specks.ravel(), minlength=n + 1) * res**2 < _SPECK_AREA
        small[0] = False
        strokes = strokes | small[specks]
    data = np.full(geom.shape, FREE, dtype=np.int8)
    data[outside] = UNKNOWN
    data[strokes] = OCCUPIED
    return data


def synthesize_sketch(
    world: OccupancyGrid,
    quality: str = "fair",
    seed: int = 0,
    *,
    walls: OccupancyGrid | None = None,
    resolution: float | None = None,
) -> Sketch:
    """Draw a sketch of ``world`` as a person would: walls only, topologically right, metrically wrong.

    Parameters
    ----------
    world
        The ground-truth world.
    quality
        ``"good"`` (scale factors 0.85-1.15, rotation up to 3 deg, no bending),
        ``"fair"`` (0.7-1.35, 6 deg, bends of 1 % of the building) or ``"poor"``
        (0.6-1.6, 10 deg, 3 %). Each axis is split into 2-5 regions with their
        own scale; one pair of neighbouring regions always jumps from below 1 to
        above it (or back). Strokes wobble by a few centimetres.
    seed
        Seed of every random choice; the same inputs and seed give the same sketch.
    walls
        The walls to draw (e.g. a bundled world's ``plan.yaml``), occupied cells;
        default: ``world``'s occupied cells less components under 1.5 m^2.
    resolution
        Sketch cell size [m]; default ``world``'s.

    Returns
    -------
    Sketch
        Its grid has origin ``(0, 0, 0)`` and a 0.5 m margin; ink (3-cell pen)
        occupied, inside free, outside the building unknown.

    Raises
    ------
    ConfigError
        Unknown quality, a bad resolution or seed, walls that do not enclose
        any free space, or (rarely) a draw that cannot keep the world's
        topology at this resolution.
    """
    spec = _check_quality(quality)
    if isinstance(seed, bool) or not isinstance(seed, int | np.integer):
        raise ConfigError(f"seed must be an integer, got {seed!r}")
    if not isinstance(world, OccupancyGrid):
        raise ConfigError(f"world must be an OccupancyGrid, got {type(world).__name__}")
    if walls is not None and not isinstance(walls, OccupancyGrid):
        raise ConfigError(f"walls must be an OccupancyGrid or None, got {type(walls).__name__}")
    res = world.resolution if resolution is None else resolution
    if isinstance(res, bool) or not isinstance(res, int | float) or not (math.isfinite(res) and res > 0):
        raise ConfigError(f"resolution must be a positive number [m], got {resolution!r}")
    res = float(res)

    if walls is None:
        wall_grid_geom, wmask, arg = world.geometry, wall_mask(world), "world"
    else:
        wall_grid_geom, wmask, arg = walls.geometry, walls.occupied.copy(), "walls"
    if not wmask.any():
        raise ConfigError(
            f"{arg}: no walls to draw (no occupied component of {FURNITURE_MAX_AREA} m^2 or"
            f" {WALL_MIN_EXTENT} m across)"
        )
    dist = ndi.distance_transform_edt(~wmask, sampling=wall_grid_geom.resolution)
    topo = _world_topology(wmask, wall_grid_geom, dist)
    if topo.xy.shape[0] == 0:
        raise ConfigError(
            f"{arg}: the walls enclose no free space wider than {OPEN_GAP} m (the building must be closed by walls)"
        )

    rc = np.argwhere(wmask)
    centres = wall_grid_geom.cell_to_world(rc)
    half = wall_grid_geom.resolution  # covers a cell's corners, also on a rotated grid
    lo = centres.min(axis=0) - half
    hi = centres.max(axis=0) + half
    size = hi - lo

    rng_warp, rng_jitter = spawn_rngs(int(seed), 2)
    xk, xs_, yk, ys_, rot, bx, by = _draw_warp(rng_warp, spec, lo, size)
    probe = SketchWarp((float(lo[0]), float(lo[1])), rot, (0.0, 0.0), xk, xs_, yk, ys_, bx, by)
    t = np.linspace(0.0, 1.0, 257)
    box = np.concatenate(
        [
            np.stack([lo[0] + t * size[0], np.full_like(t, lo[1])], 1),
            np.stack([lo[0] + t * size[0], np.full_like(t, hi[1])], 1),
            np.stack([np.full_like(t, lo[0]), lo[1] + t * size[1]], 1),
            np.stack([np.full_like(t, hi[0]), lo[1] + t * size[1]], 1),
        ]
    )
    img = probe.world_to_sketch(box)
    pad = SKETCH_MARGIN + 4.0 * spec.jitter_std
    smin, smax = img.min(axis=0), img.max(axis=0)
    offset = (float(pad - smin[0]), float(pad - smin[1]))
    warp = SketchWarp((float(lo[0]), float(lo[1])), rot, offset, xk, xs_, yk, ys_, bx, by)
    cols = int(math.ceil((smax[0] - smin[0] + 2.0 * pad) / res))
    rows = int(math.ceil((smax[1] - smin[1] + 2.0 * pad) / res))
    geom = GridGeometry(res, (0.0, 0.0, 0.0), (rows, cols))

    jitter = _jitter_field(rng_jitter, geom, spec.jitter_std) if spec.jitter_std > 0 else None
    cross = ndi.generate_binary_structure(2, 1)
    attempts = [(jitter, cross), (None, cross), (None, np.ones((2, 2), dtype=bool))]
    for jit, pen in attempts:
        data = _render(dist, wall_grid_geom, warp, geom, jit, pen)
        if _topology_kept(data, geom, warp, topo):
            break
    else:
        raise ConfigError(
            f"{arg}: cannot draw a sketch that keeps the walls' topology at resolution {res} m "
            f"(quality {quality!r}, seed {seed}); try a finer resolution or another seed"
        )
    grid = OccupancyGrid(
        data,
        geom,
        meta={"kind": "sketch", "quality": quality, "seed": int(seed)},
    )
    return Sketch(grid=grid, warp=warp, quality=quality, seed=int(seed))


# --------------------------------------------------------------------------- scenarios

_PASS_THROUGH = ("description", "params", "robot", "seeds", "limits", "success_radius", "dt")
_SET_HERE = ("name", "world", "prior", "places", "start", "tasks", "method", "trials")


def _xy(v, what: str, n: int) -> np.ndarray:
    try:
        a = np.asarray(v, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{what}: expected {n} numbers, got {v!r}") from None
    if a.shape != (n,) or not np.all(np.isfinite(a)):
        raise ConfigError(f"{what}: expected {n} finite numbers, got {v!r}")
    return a


def _plain(v):
    """``v`` with numpy scalars and arrays turned into Python numbers and lists (for YAML)."""
    if isinstance(v, Mapping):
        return {str(k): _plain(x) for k, x in v.items()}
    if isinstance(v, np.ndarray):
        return _plain(v.tolist())
    if isinstance(v, list | tuple):
        return [_plain(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def _nudge(
    p_sketch: np.ndarray,
    p_world: np.ndarray,
    sketch: Sketch,
    world: OccupancyGrid,
    world_rooms: np.ndarray,
    what: str,
) -> np.ndarray:
    """The nearest free sketch cell centre to ``p_sketch`` that maps back into ``p_world``'s room."""
    grid = sketch.grid
    geom = grid.geometry
    res = geom.resolution
    r = int(math.ceil(NUDGE_RADIUS / res))
    c0 = geom.world_to_cell(p_sketch)
    rr, cc = np.mgrid[c0[0] - r : c0[0] + r + 1, c0[1] - r : c0[1] + r + 1]
    rc = np.stack([rr.ravel(), cc.ravel()], axis=1)
    rc = rc[geom.contains(rc)]
    rc = rc[grid.free[rc[:, 0], rc[:, 1]]]
    centres = geom.cell_to_world(rc)
    d = np.linalg.norm(centres - p_sketch, axis=1)
    keep = d <= NUDGE_RADIUS
    centres, d = centres[keep], d[keep]
    order = np.argsort(d, kind="stable")
    centres = centres[order]
    home = _sample(world_rooms, world.geometry, p_world[None, :], 0)[0]
    back = sketch.warp.sketch_to_world(centres) if centres.size else np.empty((0, 2))
    same = _sample(world_rooms, world.geometry, back, 0) == home
    if home == 0 or not same.any():
        raise ConfigError(
            f"{what}: its sketch position ({p_sketch[0]:.2f}, {p_sketch[1]:.2f}) is on the sketch's ink and no free "
            f"sketch cell within {NUDGE_RADIUS} m maps back into the same room"
        )
    return centres[int(np.argmax(same))]


def write_sketch_scenario(
    out_dir,
    sketch: Sketch,
    *,
    world_yaml,
    places: Mapping[str, Sequence[float]],
    start,
    tasks: Sequence[str],
    name: str | None = None,
    method: str = "sketch",
    trials: int = 10,
    extra: Mapping[str, Any] | None = None,
) -> Path:
    """Write a sketch and a scenario that gives it to the robot as its prior.

    Writes ``out_dir/sketch.yaml`` + ``sketch.pgm`` (ROS map, trinary),
    ``out_dir/warp.json`` (the warp's :meth:`SketchWarp.to_dict` plus ``quality``,
    ``seed`` and ``nudged``) and ``out_dir/scenario.yaml``, all atomically.

    Parameters
    ----------
    out_dir
        Folder of the output (created).
    sketch
        From :func:`synthesize_sketch`.
    world_yaml
        The world's ROS map YAML (the ``world.map`` of the scenario: relative to
        ``out_dir`` where possible).
    places
        Place name -> ``(x, y)`` [m, world frame], each on a free world cell. Its
        sketch position is the warped one; one that falls on the ink moves to the
        nearest free sketch cell within 1 m that maps back into the same room
        (logged, and listed under ``nudged`` in ``warp.json``).
    start
        A place name (heading 0 in the world) or a world pose ``(x, y, theta)``;
        written as ``start: {world, prior}`` with the prior heading ``theta + rotation``.
    tasks
        Goal place names, in order.
    name
        Scenario name; default ``<world>-sketch-<quality>-s<seed>``.
    method, trials
        As in the scenario file.
    extra
        Further scenario keys copied as they are: ``description``, ``params``,
        ``robot``, ``seeds``, ``limits``, ``success_radius``, ``dt``, and
        ``start`` (its ``std`` and ``known``). Keys this function sets itself
        (``world``, ``prior``, ``places``, ...) are ignored, so a bundled
        scenario's mapping may be passed whole.

    Returns
    -------
    pathlib.Path
        ``out_dir / "scenario.yaml"``.

    Raises
    ------
    ConfigError
        One line naming the bad argument: a world map that cannot be read, a
        place or the start off the world's free space, an unknown task or start
        place, a place that cannot be placed in the sketch, an unknown key in
        ``extra``.
    """
    if not isinstance(sketch, Sketch):
        raise ConfigError(f"sketch must be a Sketch, got {type(sketch).__name__}")
    out = Path(out_dir)
    world_path = Path(world_yaml)
    try:
        world = load_ros_map(world_path)
    except MapFormatError as err:
        raise ConfigError(f"world_yaml: {err}") from None
    if not isinstance(places, Mapping) or not places:
        raise ConfigError("places: expected a non-empty mapping of place name -> world (x, y)")
    if isinstance(tasks, str) or not isinstance(tasks, Sequence) or not tasks:
        raise ConfigError(f"tasks: expected a non-empty list of place names, got {tasks!r}")
    if isinstance(trials, bool) or not isinstance(trials, int) or trials < 1:
        raise ConfigError(f"trials: expected an integer >= 1, got {trials!r}")
    if not isinstance(method, str) or not method:
        raise ConfigError(f"method: expected a method name, got {method!r}")
    extra = dict(extra or {})
    unknown = sorted(set(extra) - set(_PASS_THROUGH) - set(_SET_HERE))
    if unknown:
        raise ConfigError(f"extra: unknown scenario key(s) {', '.join(map(repr, unknown))}")

    world_rooms, _ = ndi.label(world.free)
    warp = sketch.warp
    nudged: list[dict] = []

    def to_prior(p_world: np.ndarray, what: str) -> np.ndarray:
        if not bool(world.is_free(p_world[None, :])[0]):
            raise ConfigError(f"{what}: ({p_world[0]:.2f}, {p_world[1]:.2f}) is not on a free cell of the world")
        p = warp.world_to_sketch(p_world)
        if bool(sketch.grid.is_free(p[None, :])[0]):
            return p
        q = _nudge(p, p_world, sketch, world, world_rooms, what)
        nudged.append({"what": what, "from": [float(p[0]), float(p[1])], "to": [float(q[0]), float(q[1])]})
        logger.warning(
            "%s: sketch position (%.3f, %.3f) is on the ink; moved %.3f m to (%.3f, %.3f)",
            what,
            p[0],
            p[1],
            float(np.linalg.norm(q - p)),
            q[0],
            q[1],
        )
        return q

    place_doc: dict[str, dict] = {}
    for pname, xy in places.items():
        what = f"places[{pname!r}]"
        p_world = _xy(xy, what, 2)
        p_prior = to_prior(p_world, what)
        place_doc[str(pname)] = {"prior": [float(v) for v in p_prior], "world": [float(v) for v in p_world]}
    for i, task in enumerate(tasks):
        if task not in place_doc:
            raise ConfigError(f"tasks[{i}]: unknown place {task!r}; known: {', '.join(sorted(place_doc))}")
    if isinstance(start, str):
        if start not in place_doc:
            raise ConfigError(f"start: unknown place {start!r}; known: {', '.join(sorted(place_doc))}")
        sw = np.array([*place_doc[start]["world"], 0.0])
        sp_xy = np.array(place_doc[start]["prior"])
    else:
        sw = _xy(start, "start", 3)
        sp_xy = to_prior(sw[:2], "start")
    start_doc: dict[str, Any] = {
        "world": [float(sw[0]), float(sw[1]), float(wrap_angle(sw[2]))],
        "prior": [float(sp_xy[0]), float(sp_xy[1]), float(warp.heading_to_sketch(sw[2]))],
    }
    extra_start = extra.get("start")
    if isinstance(extra_start, Mapping):
        for key in ("std", "known"):
            if key in extra_start:
                start_doc[key] = _plain(extra_start[key])

    if name is None:
        stem = world_path.stem
        base = world_path.resolve().parent.name if stem in ("world", "map", "") else stem
        name = f"{base or 'world'}-sketch-{sketch.quality}-s{sketch.seed}"
    try:
        world_ref = os.path.relpath(world_path.resolve(), out.resolve())
    except ValueError:  # another drive
        world_ref = str(world_path.resolve())

    doc: dict[str, Any] = {"name": str(name)}
    if "description" in extra:
        doc["description"] = str(extra["description"])
    doc["world"] = {"map": world_ref}
    doc["prior"] = {"kind": "sketch", "map": "sketch.yaml"}
    doc["places"] = place_doc
    doc["start"] = start_doc
    doc["tasks"] = [str(t) for t in tasks]
    doc["method"] = method
    doc["trials"] = int(trials)
    for key in _PASS_THROUGH:
        if key in extra and key != "description":
            doc[key] = _plain(extra[key])

    save_ros_map(sketch.grid, out / "sketch.yaml", "sketch.pgm", mode="trinary")
    warp_doc = {**warp.to_dict(), "quality": sketch.quality, "seed": int(sketch.seed), "nudged": nudged}
    atomic_write_text(out / "warp.json", json.dumps(warp_doc, indent=2) + "\n")
    path = out / "scenario.yaml"
    atomic_write_text(path, yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=100))
    return path


__all__ = [
    "QUALITIES",
    "Sketch",
    "SketchWarp",
    "synthesize_sketch",
    "wall_mask",
    "write_sketch_scenario",
]
