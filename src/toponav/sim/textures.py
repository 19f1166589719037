"""Wall pictures for the simulated camera: scikit-image's bundled photographs on the walls.

:func:`texture_atlas` turns the images bundled with scikit-image (astronaut,
coffee, chelsea, rocket, brick, camera, ...) and crops of the larger ones into
square RGB textures with mip levels. :func:`layout_walls` cuts every straight
run of wall faces of a world into panels of 1.2 - 3 m and gives each panel,
deterministically from the world's cells and a seed, either a wallpaper (a
texture at a random offset, scale and tint) or a painted surface with a framed
poster on it. The same world and seed always give the same walls, whatever
the simulator's random streams do.
"""

from __future__ import annotations

import functools
import zlib
from dataclasses import dataclass

import cv2
import numpy as np
from scipy import ndimage

from toponav.sim import _camera_kernels as K

TEXTURE_SIZE = 256
"""Side [texels] of every texture at mip level 0."""
MIP_LEVELS = 5
PANEL_LENGTH = (1.2, 3.0)
"""Range of panel lengths [m]."""
POSTER_PROB = 0.4
"""Probability that a panel is painted with a poster rather than papered."""

# Bundled with scikit-image (no download); a few are large enough for extra crops.
_IMAGE_NAMES = (
    "astronaut",
    "brick",
    "camera",
    "cat",
    "chelsea",
    "clock",
    "coffee",
    "coins",
    "colorwheel",
    "grass",
    "gravel",
    "hubble_deep_field",
    "immunohistochemistry",
    "logo",
    "microaneurysms",
    "moon",
    "page",
    "retina",
    "rocket",
    "text",
    "cell",
    "horse",
    "stereo_motorcycle",
)
_EXTRA_CROPS = 2
_CROP_FRACTION = 0.55


def _as_rgb(img: np.ndarray) -> np.ndarray:
    a = np.asarray(img)
    if a.dtype == bool:
        a = np.where(a, 230, 40).astype(np.uint8)
    elif a.dtype != np.uint8:
        a = np.clip(255.0 * (a - a.min()) / max(float(np.ptp(a)), 1e-9), 0, 255).astype(np.uint8)
    if a.ndim == 2:
        a = np.repeat(a[:, :, None], 3, axis=2)
    if a.shape[2] == 4:
        alpha = a[:, :, 3:4].astype(np.float32) / 255.0
        a = (a[:, :, :3] * alpha + 255.0 * (1.0 - alpha)).astype(np.uint8)
    return np.ascontiguousarray(a[:, :, :3])


def _load(name: str) -> np.ndarray:
    import skimage.data

    img = getattr(skimage.data, name)()
    if isinstance(img, tuple):  # stereo pairs: the left image
        img = img[0]
    return _as_rgb(img)


def _square(img: np.ndarray, y0: int, x0: int, side: int, size: int) -> np.ndarray:
    crop = img[y0 : y0 + side, x0 : x0 + side]
    interp = cv2.INTER_AREA if side > size else cv2.INTER_LINEAR
    return cv2.resize(crop, (size, size), interpolation=interp)


def _mips(base: np.ndarray, levels: int) -> tuple[np.ndarray, ...]:
    out = [np.ascontiguousarray(base)]
    for _ in range(1, levels):
        prev = out[-1]
        if prev.ndim == 4:
            n, s = prev.shape[0], prev.shape[1]
            nxt = np.stack([cv2.resize(prev[i], (s // 2, s // 2), interpolation=cv2.INTER_AREA) for i in range(n)])
        else:
            s = prev.shape[0]
            nxt = cv2.resize(prev, (s // 2, s // 2), interpolation=cv2.INTER_AREA)
        out.append(np.ascontiguousarray(nxt))
    return tuple(out)


@dataclass(frozen=True, eq=False)
class TextureAtlas:
    """Square RGB textures and a grey detail texture, each with ``MIP_LEVELS`` levels.

    ``levels[l]`` is ``(n, S / 2**l, S / 2**l, 3)`` uint8; ``detail[l]`` is
    ``(S / 2**l, S / 2**l)`` float32, zero-mean and of unit standard deviation
    at level 0; ``names[i]`` says where texture ``i`` came from.
    """

    levels: tuple[np.ndarray, ...]
    detail: tuple[np.ndarray, ...]
    names: tuple[str, ...]

    @functools.cached_property
    def flat(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """The renderer's layout: ``(tex, tex_off, det, det_off)``, every level flat, one after another."""
        tex = np.concatenate([a.ravel() for a in self.levels])
        tex_off = np.cumsum([0] + [a.size for a in self.levels[:-1]]).astype(np.int64)
        det = np.concatenate([a.ravel() for a in self.detail]).astype(np.float32)
        det_off = np.cumsum([0] + [a.size for a in self.detail[:-1]]).astype(np.int64)
        return tex, tex_off, det, det_off

    @property
    def side(self) -> int:
        """Side [texels] of a level-0 texture."""
        return int(self.levels[0].shape[1])

    @property
    def count(self) -> int:
        """Number of textures."""
        return int(self.levels[0].shape[0])


@functools.lru_cache(maxsize=2)
def texture_atlas(size: int = TEXTURE_SIZE) -> TextureAtlas:
    """The textures made from scikit-image's bundled images (built once, then cached).

    Every image gives its centred square; images of at least 400 px give
    ``2`` more crops at fixed places.
    """
    crop_rng = np.random.default_rng(20240607)
    tex, names = [], []
    for name in _IMAGE_NAMES:
        try:
            img = _load(name)
        except (AttributeError, ImportError, OSError):  # an image a future scikit-image no longer bundles
            continue
        h, w = img.shape[:2]
        side = min(h, w)
        tex.append(_square(img, (h - side) // 2, (w - side) // 2, side, size))
        names.append(name)
        if side >= 400:
            cs = int(_CROP_FRACTION * side)
            for i in range(_EXTRA_CROPS):
                y0 = int(crop_rng.integers(0, h - cs + 1))
                x0 = int(crop_rng.integers(0, w - cs + 1))
                tex.append(_square(img, y0, x0, cs, size))
                names.append(f"{name}#{i + 1}")
    base = np.stack(tex).astype(np.uint8)
    levels = _mips(base, MIP_LEVELS)
    gravel = cv2.resize(_load("gravel")[:, :, 0], (size, size), interpolation=cv2.INTER_AREA).astype(np.float32)
    gravel = (gravel - gravel.mean()) / max(float(gravel.std()), 1e-6)
    detail = _mips(gravel, MIP_LEVELS)
    for a in (*levels, *detail):
        a.setflags(write=False)
    return TextureAtlas(levels=levels, detail=detail, names=tuple(names))


@dataclass(frozen=True, eq=False)
class WallLayout:
    """Which panel covers each wall face of a world, and what each panel shows.

    ``face_panel`` ``(4, rows, cols)`` int32: the panel on each side of each
    solid cell that borders free space (faces numbered as in
    :mod:`toponav.sim._camera_kernels`), -1 elsewhere. ``panels`` ``(P, 20)``
    float64: one row per panel (columns ``PN_*`` of that module).
    """

    face_panel: np.ndarray
    panels: np.ndarray
    seed: int

    @property
    def count(self) -> int:
        """Number of panels."""
        return int(self.panels.shape[0])


def world_seed(solid: np.ndarray, seed: int) -> int:
    """A seed from the world's cells and a user seed: the same world gets the same walls."""
    m = np.ascontiguousarray(solid, dtype=np.uint8)
    return int(zlib.crc32(m.tobytes(), zlib.crc32(np.array(m.shape, np.int64).tobytes())) ^ (int(seed) * 2654435761))


def _face_masks(solid: np.ndarray) -> list[np.ndarray]:
    s = solid
    free_l = np.zeros_like(s)
    free_l[:, 1:] = ~s[:, :-1]
    free_r = np.zeros_like(s)
    free_r[:, :-1] = ~s[:, 1:]
    free_d = np.zeros_like(s)
    free_d[1:, :] = ~s[:-1, :]
    free_u = np.zeros_like(s)
    free_u[:-1, :] = ~s[1:, :]
    return [s & free_l, s & free_r, s & free_d, s & free_u]


def layout_walls(
    solid: np.ndarray, resolution: float, *, seed: int = 0, wall_height: float = 2.5, n_textures: int | None = None
) -> WallLayout:
    """Cut the world's wall faces into panels and decorate them.

    Parameters
    ----------
    solid
        ``(rows, cols)`` bool mask of solid cells.
    resolution
        Cell size [m].
    seed
        User seed, combined with the cells (:func:`world_seed`).
    wall_height
        [m]; sets the texture scale.
    n_textures
        Number of textures to choose from; default the atlas's.
    """
    solid = np.asarray(solid, dtype=bool)
    rows, cols = solid.shape
    if n_textures is None:
        n_textures = texture_atlas().count
    rng = np.random.default_rng(world_seed(solid, seed))
    face_panel = np.full((4, rows, cols), -1, dtype=np.int32)
    rows_out: list[np.ndarray] = []
    vertical = np.array([[0, 1, 0], [0, 1, 0], [0, 1, 0]])
    horizontal = np.array([[0, 0, 0], [1, 1, 1], [0, 0, 0]])
    n_panels = 0
    for face, mask in enumerate(_face_masks(solid)):
        labels, n = ndimage.label(mask, structure=vertical if face < 2 else horizontal)
        if n == 0:
            continue
        rr, cc = np.nonzero(labels)
        lab = labels[rr, cc] - 1
        along = (rr if face < 2 else cc).astype(np.int64)
        order = np.lexsort((along, lab))
        rr, cc, lab, along = rr[order], cc[order], lab[order], along[order]
        starts = np.flatnonzero(np.r_[True, lab[1:] != lab[:-1]])
        ends = np.r_[starts[1:], len(lab)]
        for a, b in zip(starts, ends):
            a0 = int(along[a])
            n_cells = int(along[b - 1]) - a0 + 1
            length = n_cells * resolution
            # Panel breaks along the run (in cells from its start).
            breaks = [0]
            pos = 0.0
            while True:
                step = float(rng.uniform(*PANEL_LENGTH))
                if length - (pos + step) < 0.6 * PANEL_LENGTH[0]:
                    break
                pos += step
                breaks.append(int(round(pos / resolution)))
            breaks.append(n_cells)
            rel = along[a:b] - a0
            which = np.searchsorted(np.asarray(breaks[1:-1]), rel, side="right")
            face_panel[face, rr[a:b], cc[a:b]] = n_panels + which
            # s increases left to right for a viewer facing the wall.
            reverse = face in (0, 3)
            for i in range(len(breaks) - 1):
                c0, c1 = a0 + breaks[i], a0 + breaks[i + 1]
                plen = (c1 - c0) * resolution
                rows_out.append(_panel(rng, face, c0, c1, reverse, plen, wall_height, n_textures))
            n_panels += len(breaks) - 1
    panels = np.array(rows_out, dtype=np.float64).reshape(-1, K.N_PANEL_COLS)
    face_panel.setflags(write=False)
    panels.setflags(write=False)
    return WallLayout(face_panel=face_panel, panels=panels, seed=int(seed))


def _panel(rng, face, c0, c1, reverse, plen, wall_height, n_textures) -> np.ndarray:
    p = np.zeros(K.N_PANEL_COLS)
    p[K.PN_FACE] = face
    p[K.PN_ORIGIN] = c1 if reverse else c0
    p[K.PN_SIGN] = -1.0 if reverse else 1.0
    p[K.PN_LENGTH] = plen
    poster = plen >= 0.9 and rng.random() < POSTER_PROB
    p[K.PN_KIND] = 1.0 if poster else 0.0
    p[K.PN_TEX] = rng.integers(n_textures)
    p[K.PN_U0] = rng.uniform(0, TEXTURE_SIZE)
    p[K.PN_V0] = rng.uniform(0, TEXTURE_SIZE)
    p[K.PN_SCALE] = TEXTURE_SIZE / wall_height * rng.uniform(0.9, 1.6)
    tint = rng.uniform(0.75, 1.0, 3)
    p[K.PN_TINT : K.PN_TINT + 3] = tint / tint.max()
    paint = rng.uniform(0.45, 0.95, 3)
    p[K.PN_PAINT : K.PN_PAINT + 3] = 0.5 * paint + 0.5 * paint.mean()
    w = min(rng.uniform(0.6, 1.4), plen - 0.3)
    h = rng.uniform(0.55, 1.1)
    sc = rng.uniform(0.15 + w / 2, plen - 0.15 - w / 2) if plen - 0.3 > w else plen / 2
    zc = rng.uniform(1.1, min(1.7, wall_height - 0.1 - h / 2))
    p[K.PN_SA], p[K.PN_SB] = sc - w / 2, sc + w / 2
    p[K.PN_ZA], p[K.PN_ZB] = zc - h / 2, zc + h / 2
    p[K.PN_PTEX] = rng.integers(n_textures)
    return p
