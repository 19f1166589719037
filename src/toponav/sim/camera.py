"""A simulated camera with real pixels: a 2.5D renderer of the world grid.

Every solid cell of the world is a wall of height ``wall_height`` from floor
to ceiling. One ray per image column is cast through the grid (exact cell
traversal, :mod:`toponav.sim._camera_kernels`); it returns the hit distance,
the wall face and the position along it, which select a panel of
:func:`toponav.sim.textures.layout_walls` and a texel in it. Rows above and
below the wall band see the ceiling (tiles, lamps, roof lights) and the floor
(tiles), found by intersecting each pixel's ray with those planes. Light
falls off with distance; walls facing along x are a little brighter than
those facing along y. Sunlight (``LightingSpec.sun > 0``) comes through the
roof lights, lands on the floor and on walls that face it, and walls cast
shadows. Then the response (gain, tint, gamma) and Gaussian sensor noise.
Textures are sampled from mip levels chosen by the pixel footprint, so far
walls do not alias.

The same pose, spec and noise seed give the same image, bit for bit.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.se2 import compose
from toponav.core.types import CameraSpec, LightingSpec
from toponav.sim import _camera_kernels as K
from toponav.sim.textures import WallLayout, layout_walls, texture_atlas, world_seed
from toponav.sim.world import World
from toponav.vision.camera_model import CameraGeometry, camera_model

_NOISE_BITS = 16
# Standard normal draws the sensor noise indexes into (see _camera_kernels.render); fixed, so that
# a frame's noise is a pure function of its noise seed.
_NOISE_TABLE = np.random.default_rng(0x5EED).standard_normal(1 << _NOISE_BITS).astype(np.float32)
_NOISE_TABLE.setflags(write=False)

_LAYOUTS: dict[tuple, WallLayout] = {}
_LAYOUT_CACHE = 8


def _layout_for(world: World, seed: int, wall_height: float) -> WallLayout:
    key = (world_seed(world.solid, seed), world.solid.shape, float(world.resolution), float(wall_height))
    lay = _LAYOUTS.get(key)
    if lay is None:
        lay = layout_walls(world.solid, world.resolution, seed=seed, wall_height=wall_height)
        if len(_LAYOUTS) >= _LAYOUT_CACHE:
            _LAYOUTS.pop(next(iter(_LAYOUTS)))
        _LAYOUTS[key] = lay
    return lay


class CameraSim:
    """Renders what a :class:`~toponav.core.types.CameraSpec` camera sees in a :class:`World`.

    Parameters
    ----------
    spec
        Image size, projection, mounting, walls and lighting.
    world
        The ground truth; its solid cells are the walls.
    rng
        Source of the sensor noise (``width`` integers per frame).

    Attributes
    ----------
    model
        The camera model (:mod:`toponav.vision.camera_model`): pixel <-> bearing, elevation.
    layout
        The wall panels of this world.
    """

    def __init__(self, spec: CameraSpec, world: World, rng: np.random.Generator) -> None:
        self.spec = spec
        self.world = world
        self.rng = rng
        self.model: CameraGeometry = camera_model(spec)
        self.atlas = texture_atlas()
        self.layout = _layout_for(world, spec.texture_seed, spec.wall_height)
        self._solid = np.ascontiguousarray(world.solid, dtype=np.uint8)
        geom = world.grid.geometry
        self._ox, self._oy, self._gyaw = (float(v) for v in geom.origin)
        self._gc, self._gs = math.cos(self._gyaw), math.sin(self._gyaw)
        self._res = float(geom.resolution)
        self._bearing = np.ascontiguousarray(self.model.column_bearings(), dtype=np.float64)
        self._k = np.ascontiguousarray(self.model.column_scales(), dtype=np.float64)
        cols = np.arange(self._bearing.shape[0], dtype=np.float64)
        step = self.model.angular_size(cols, np.zeros_like(cols), 1.0)  # bearing extent of one pixel
        self._step = np.ascontiguousarray(step, dtype=np.float64)
        self.T_base_camera = np.asarray(spec.T_base_camera, dtype=np.float64)
        self._lighting_cache: dict[LightingSpec, tuple] = {}

    @property
    def shape(self) -> tuple[int, int, int]:
        """``(height, width, 3)`` of every image."""
        h, w = self.model.shape
        return (h, w, 3)

    def _light(self, lighting: LightingSpec):
        got = self._lighting_cache.get(lighting)
        if got is not None:
            return got
        az = math.radians(lighting.sun_azimuth_deg) - self._gyaw
        el = math.radians(lighting.sun_elevation_deg)
        ux, uy = math.cos(az), math.sin(az)
        rows, cols = self._solid.shape
        sun_face = np.zeros((4, rows, cols), dtype=np.float32)
        sun_floor = np.zeros((rows, cols), dtype=np.float32)
        if lighting.sun > 0.0:
            reach = self.spec.wall_height / math.tan(el) / self._res + 2.0
            K.sun_maps(self._solid, self.layout.face_panel, ux, uy, reach, sun_face, sun_floor)
        lut = np.linspace(0.0, 1.0, K._LUT_N) ** lighting.gamma
        got = (sun_face, sun_floor, np.ascontiguousarray(lut), ux, uy, el)
        if len(self._lighting_cache) > 4:
            self._lighting_cache.clear()
        self._lighting_cache[lighting] = got
        return got

    def _camera_cells(self, T_world_base) -> tuple[float, float, float]:
        pose = np.asarray(T_world_base, dtype=np.float64).reshape(3)
        if not np.all(np.isfinite(pose)):
            raise ConfigError(f"camera pose must be finite, got {pose!r}")
        cam = compose(pose, self.T_base_camera) if np.any(self.T_base_camera != 0.0) else pose
        dx, dy = cam[0] - self._ox, cam[1] - self._oy
        gx = (self._gc * dx + self._gs * dy) / self._res
        gy = (-self._gs * dx + self._gc * dy) / self._res
        return gx, gy, float(cam[2]) - self._gyaw

    def columns(self, T_world_base) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """What each image column sees: wall distance [m], face and panel, ``(W,)`` each.

        The distance is horizontal, from the optical centre; ``max_range``
        with face and panel -1 where no wall lies within range.
        """
        gx, gy, th = self._camera_cells(T_world_base)
        w = self._bearing.shape[0]
        dist = np.empty(w)
        face = np.empty(w, dtype=np.int64)
        panel = np.full(w, -1, dtype=np.int64)
        K.cast_columns(self._solid, self.layout.face_panel, gx, gy, th, self._bearing,
                       self.spec.max_range / self._res, dist, face, panel)  # fmt: skip
        dist *= self._res
        return dist, face, panel

    def render(self, T_world_base, lighting: LightingSpec | None = None, noise_seed: int | None = None) -> np.ndarray:
        """The image seen from ``T_world_base``.

        Parameters
        ----------
        T_world_base
            ``(3,)`` true robot pose [m, m, rad].
        lighting
            Overrides the spec's lighting for this frame.
        noise_seed
            Seed of this frame's sensor noise; default: drawn from ``rng``
            (``width`` integers per frame).

        Returns
        -------
        numpy.ndarray
            ``(height, width, 3)`` uint8 RGB.
        """
        gx, gy, th = self._camera_cells(T_world_base)
        lt = lighting if lighting is not None else self.spec.lighting
        sun_face, sun_floor, lut, ux, uy, el = self._light(lt)
        spec = self.spec
        prm = np.zeros(K.N_PARAMS)
        prm[K.P_X], prm[K.P_Y], prm[K.P_TH] = gx, gy, th
        prm[K.P_RES] = self._res
        prm[K.P_CY] = self.model.cy
        prm[K.P_HC] = spec.mount_height
        prm[K.P_HW] = spec.wall_height
        prm[K.P_MAXT] = spec.max_range / self._res
        prm[K.P_AMBIENT] = lt.ambient
        prm[K.P_FALLOFF] = lt.distance_falloff
        prm[K.P_SUN] = lt.sun
        prm[K.P_SUX], prm[K.P_SUY] = ux, uy
        prm[K.P_TANEL], prm[K.P_SINEL], prm[K.P_COSEL] = math.tan(el), math.sin(el), math.cos(el)
        prm[K.P_PERIOD] = lt.skylight_period
        prm[K.P_FILL] = lt.skylight_fill
        prm[K.P_GAIN_R : K.P_GAIN_B + 1] = lt.gain * np.asarray(lt.tint, dtype=np.float64)
        prm[K.P_NOISE] = lt.noise_std
        h, w = self.model.shape
        noise_rng = self.rng if noise_seed is None else np.random.default_rng(noise_seed)
        cols = noise_rng.integers(0, 1 << _NOISE_BITS, w)
        out = np.empty((h, w, 3), dtype=np.uint8)
        a, lay = self.atlas, self.layout
        K.render(
            out, self._solid, lay.face_panel, lay.panels, sun_face, sun_floor,
            *a.flat, a.side, self._bearing, self._k, self._step, lut, prm,
            _NOISE_TABLE, cols,
        )  # fmt: skip
        return out


    def draw_people(self, image: np.ndarray, T_world_base, positions, radius: float, height: float = 1.75) -> None:
        """Paint people into ``image`` (in place): upright cylinders of ``radius`` and ``height`` [m].

        ``positions`` ``(N, 2)`` [m] in the world frame; a person hides the walls
        behind them, not those in front. Each person wears a shirt and trousers
        of their own colours (from their index), shaded across the body so that
        their outline has edges a feature detector finds.
        """
        pos = np.asarray(positions, dtype=np.float64).reshape(-1, 2)
        if len(pos) == 0:
            return
        pose = np.asarray(T_world_base, dtype=np.float64).reshape(3)
        cam = compose(pose, self.T_base_camera) if np.any(self.T_base_camera != 0.0) else pose
        wall, _, _ = self.columns(pose)
        h, w = image.shape[:2]
        cy, mh = float(self.model.cy), float(self.spec.mount_height)
        rel = (self._bearing + np.pi) % (2 * np.pi) - np.pi
        d_all = np.hypot(pos[:, 0] - cam[0], pos[:, 1] - cam[1])
        for i in np.argsort(-d_all):  # far people first, near ones over them
            d = float(d_all[i])
            if d <= radius + 0.05:
                continue
            b = math.atan2(pos[i, 1] - cam[1], pos[i, 0] - cam[0]) - cam[2]
            hw = math.asin(min(radius / d, 1.0))
            off = (rel - b + np.pi) % (2 * np.pi) - np.pi
            cols = np.flatnonzero((np.abs(off) <= hw) & (wall > d - radius))
            if cols.size == 0:
                continue
            k = self._k[cols]
            top = np.clip(np.round(cy - k * (height - mh) / d).astype(int), 0, h)
            waist = np.clip(np.round(cy - k * (0.85 - mh) / d).astype(int), 0, h)
            foot = np.clip(np.round(cy + k * mh / d).astype(int), 0, h)
            hue = (int(i) * 0x9E3779B1) & 0xFFFFFF
            shirt = np.array([hue & 255, (hue >> 8) & 255, (hue >> 16) & 255], dtype=np.float64) * 0.7 + 40
            trousers = shirt[::-1] * 0.4
            shade = 0.55 + 0.45 * np.cos(off[cols] / hw * (np.pi / 2))
            for j, c in enumerate(cols):
                image[top[j] : waist[j], c] = np.clip(shirt * shade[j], 0, 255).astype(np.uint8)
                image[waist[j] : foot[j], c] = np.clip(trousers * shade[j], 0, 255).astype(np.uint8)


def with_lighting(spec: CameraSpec, **changes) -> CameraSpec:
    """A copy of ``spec`` whose lighting has ``changes`` (fields of :class:`LightingSpec`)."""
    return replace(spec, lighting=replace(spec.lighting, **changes))


DAYLIGHT = LightingSpec(gain=1.15, gamma=0.9, tint=(1.0, 0.97, 0.9), ambient=0.8, sun=0.9, noise_std=2.0)
"""Day: sunlight through the roof lights, warmer and brighter."""
DIM = LightingSpec(gain=0.6, gamma=1.3, tint=(0.9, 0.95, 1.0), ambient=1.0, sun=0.0, noise_std=4.0)
"""Night with few lamps: dark, high gamma, more sensor noise."""
LIGHTINGS: dict[str, LightingSpec] = {"nominal": LightingSpec(), "daylight": DAYLIGHT, "dim": DIM}
"""Named lighting conditions (``toponav vision record --lighting NAME``)."""
