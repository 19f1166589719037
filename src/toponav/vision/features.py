"""Local image features (ORB, SIFT through OpenCV) with their bearing and apparent size, and matching.

Each keypoint carries, besides its pixel position and descriptor, the
direction it is seen in (bearing and elevation [rad] in the camera frame,
from the camera model) and its *apparent angular size*: the range of
bearings it subtends [rad], its OpenCV diameter converted by the camera
model. A feature seen from closer appears larger; visual path control
compares these sizes between a live and a training frame.

On a panorama (a camera model whose image wraps around) the image is padded
circularly before detection, so features across the left/right seam are
found like any other.

Matching keeps a pair when the best candidate is clearly better than the
second best (Lowe's ratio test) and, by default, only mutual best pairs
(one-to-one).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from toponav.core.errors import ConfigError

FEATURE_KINDS = ("orb", "sift")


@dataclass(frozen=True)
class FeatureConfig:
    """Detector settings.

    Parameters
    ----------
    kind
        ``"sift"`` or ``"orb"``.
    n_features
        Most keypoints kept per image (strongest first).
    orb_patch
        ORB patch size and edge threshold [px]; small images need small patches.
    sift_contrast
        SIFT contrast threshold (OpenCV's default 0.04; lower finds more in dim images).
    wrap_pad
        Columns [px] copied from the other side before detecting on a wrapping panorama.
    """

    kind: str = "sift"
    n_features: int = 500
    orb_patch: int = 15
    sift_contrast: float = 0.02
    wrap_pad: int = 24

    def __post_init__(self) -> None:
        if self.kind not in FEATURE_KINDS:
            raise ConfigError(f"feature kind must be one of {', '.join(FEATURE_KINDS)}, got {self.kind!r}")
        if int(self.n_features) < 1:
            raise ConfigError(f"n_features must be >= 1, got {self.n_features!r}")
        if int(self.orb_patch) < 5:
            raise ConfigError(f"orb_patch must be >= 5, got {self.orb_patch!r}")
        if not self.sift_contrast > 0:
            raise ConfigError(f"sift_contrast must be positive, got {self.sift_contrast!r}")
        if int(self.wrap_pad) < 0:
            raise ConfigError(f"wrap_pad must be >= 0, got {self.wrap_pad!r}")


@dataclass(frozen=True, eq=False)
class Features:
    """Keypoints of one image.

    Attributes
    ----------
    xy
        ``(N, 2)`` float64 pixel coordinates (OpenCV convention).
    size
        ``(N,)`` keypoint diameter [px].
    angle
        ``(N,)`` keypoint orientation [deg] (OpenCV), -1 when none.
    response
        ``(N,)`` detector response.
    octave
        ``(N,)`` int pyramid octave (OpenCV's packed value).
    descriptors
        ``(N, D)``: uint8 (ORB: 32 bytes) or float32 (SIFT: 128).
    bearing, elevation
        ``(N,)`` viewing direction [rad] in the camera frame (NaN without a camera model).
    angular_size
        ``(N,)`` bearing extent [rad] (NaN without a camera model).
    kind
        ``"orb"`` or ``"sift"``.
    """

    xy: np.ndarray
    size: np.ndarray
    angle: np.ndarray
    response: np.ndarray
    octave: np.ndarray
    descriptors: np.ndarray
    bearing: np.ndarray
    elevation: np.ndarray
    angular_size: np.ndarray
    kind: str

    def __len__(self) -> int:
        return int(self.xy.shape[0])

    @property
    def binary(self) -> bool:
        """True for binary (Hamming) descriptors."""
        return self.kind == "orb"

    def subset(self, idx) -> Features:
        """The features at ``idx`` (indices or a mask)."""
        return Features(
            **{k: getattr(self, k)[idx] for k in _ARRAYS},
            kind=self.kind,
        )

    @classmethod
    def empty(cls, kind: str) -> Features:
        d = 32 if kind == "orb" else 128
        dt = np.uint8 if kind == "orb" else np.float32
        z = np.zeros(0)
        return cls(np.zeros((0, 2)), z, z, z, np.zeros(0, np.int32), np.zeros((0, d), dt), z, z, z, kind)


_ARRAYS = ("xy", "size", "angle", "response", "octave", "descriptors", "bearing", "elevation", "angular_size")


def _gray(image: np.ndarray) -> np.ndarray:
    a = np.asarray(image)
    if a.ndim == 3 and a.shape[2] == 3:
        return cv2.cvtColor(a, cv2.COLOR_RGB2GRAY)
    if a.ndim == 2:
        return np.ascontiguousarray(a, dtype=np.uint8)
    raise ConfigError(f"expected an (H, W, 3) RGB or (H, W) grey uint8 image, got shape {a.shape}")


class FeatureExtractor:
    """Detects and describes keypoints; adds bearing and apparent size from a camera model.

    Parameters
    ----------
    config
        Detector settings.
    camera
        A camera model (:mod:`toponav.vision.camera_model`) or None.
    """

    def __init__(self, config: FeatureConfig | None = None, camera=None) -> None:
        self.config = config or FeatureConfig()
        self.camera = camera
        c = self.config
        if c.kind == "orb":
            self._det = cv2.ORB_create(
                nfeatures=int(c.n_features), edgeThreshold=int(c.orb_patch), patchSize=int(c.orb_patch)
            )
        else:
            self._det = cv2.SIFT_create(nfeatures=int(c.n_features), contrastThreshold=float(c.sift_contrast))

    def __call__(self, image: np.ndarray) -> Features:
        """Features of one RGB (or grey) uint8 image."""
        gray = _gray(image)
        h, w = gray.shape
        wraps = self.camera is not None and getattr(self.camera, "wraps", False)
        pad = min(int(self.config.wrap_pad), w // 2) if wraps else 0
        src = np.ascontiguousarray(np.concatenate([gray[:, w - pad :], gray, gray[:, :pad]], axis=1)) if pad else gray
        kps, desc = self._det.detectAndCompute(src, None)
        kind = self.config.kind
        if desc is None or len(kps) == 0:
            return Features.empty(kind)
        xy = np.array([k.pt for k in kps], dtype=np.float64)
        keep = np.ones(len(kps), dtype=bool)
        if pad:
            xy[:, 0] -= pad
            # Keypoints found in the padding duplicate ones inside the image (or lie beyond it).
            keep = (xy[:, 0] >= -0.5) & (xy[:, 0] < w - 0.5)
        size = np.array([k.size for k in kps], dtype=np.float64)
        angle = np.array([k.angle for k in kps], dtype=np.float64)
        resp = np.array([k.response for k in kps], dtype=np.float64)
        octave = np.array([k.octave for k in kps], dtype=np.int32)
        desc = desc.astype(np.uint8 if kind == "orb" else np.float32, copy=False)
        xy, size, angle, resp, octave, desc = xy[keep], size[keep], angle[keep], resp[keep], octave[keep], desc[keep]
        if self.camera is not None:
            b, el = self.camera.pixel_to_ray(xy[:, 0], xy[:, 1])
            ang = self.camera.angular_size(xy[:, 0], xy[:, 1], size)
        else:
            b = el = ang = np.full(len(xy), np.nan)
        return Features(xy, size, angle, resp, octave, desc, np.asarray(b), np.asarray(el), np.asarray(ang), kind)


def extract(image: np.ndarray, config: FeatureConfig | None = None, camera=None) -> Features:
    """One-shot :class:`FeatureExtractor` call."""
    return FeatureExtractor(config, camera)(image)


@dataclass(frozen=True, eq=False)
class Matches:
    """Matched pairs between features ``a`` (query) and ``b`` (train).

    ``ia``, ``ib``: ``(M,)`` indices into ``a`` and ``b``; ``distance``: ``(M,)``
    descriptor distances (Hamming bits or L2).
    """

    ia: np.ndarray
    ib: np.ndarray
    distance: np.ndarray
    a: Features = field(repr=False)
    b: Features = field(repr=False)

    def __len__(self) -> int:
        return int(self.ia.shape[0])

    def scale_ratio(self) -> np.ndarray:
        """``(M,)`` apparent size in ``b`` over apparent size in ``a`` (pixel sizes without a camera model)."""
        sa, sb = self.a.angular_size[self.ia], self.b.angular_size[self.ib]
        if np.all(np.isnan(sa)):
            sa, sb = self.a.size[self.ia], self.b.size[self.ib]
        return sb / sa

    def bearing_change(self) -> np.ndarray:
        """``(M,)`` bearing in ``b`` minus bearing in ``a`` [rad], wrapped to [-pi, pi)."""
        d = self.b.bearing[self.ib] - self.a.bearing[self.ia]
        return (d + np.pi) % (2 * np.pi) - np.pi

    def points(self) -> tuple[np.ndarray, np.ndarray]:
        """Matched pixel coordinates ``(M, 2)`` in ``a`` and in ``b``."""
        return self.a.xy[self.ia], self.b.xy[self.ib]


def _knn_l2(q: np.ndarray, t: np.ndarray):
    """Best and second-best L2 neighbours of every row of ``q`` in ``t``, and every ``t`` row's best in ``q``.

    One matrix product instead of two brute-force passes (float32 descriptors, exact to rounding).
    """
    q = np.ascontiguousarray(q, dtype=np.float32)
    t = np.ascontiguousarray(t, dtype=np.float32)
    d2 = np.einsum("ij,ij->i", q, q)[:, None] + np.einsum("ij,ij->i", t, t)[None, :] - 2.0 * (q @ t.T)
    np.maximum(d2, 0.0, out=d2)
    rows = np.arange(len(q))
    best = np.argmin(d2, axis=1)
    d1 = d2[rows, best].astype(np.float64)
    if d2.shape[1] >= 2:
        d2[rows, best] = np.inf
        second = d2.min(axis=1).astype(np.float64)
        d2[rows, best] = d1
    else:
        second = np.full(len(q), np.inf)
    back = np.argmin(d2, axis=0)
    return best.astype(np.int64), np.sqrt(d1), np.sqrt(second), back.astype(np.int64)


def _knn_hamming(q: np.ndarray, t: np.ndarray):
    """Best and second-best Hamming neighbours of every row of ``q`` in ``t`` and every ``t`` row's best in ``q``
    (one pass over the pairs; packed bytes viewed as 64-bit words)."""
    from toponav.vision._hamming_kernels import hamming_knn

    qw = np.ascontiguousarray(q, dtype=np.uint8).view(np.uint64)
    tw = np.ascontiguousarray(t, dtype=np.uint8).view(np.uint64)
    return hamming_knn(qw, tw)


def _knn(q: np.ndarray, t: np.ndarray, binary: bool):
    norm = cv2.NORM_HAMMING if binary else cv2.NORM_L2
    bf = cv2.BFMatcher(norm, crossCheck=False)
    k = min(2, len(t))
    res = bf.knnMatch(q, t, k=k)
    best = np.full(len(q), -1, dtype=np.int64)
    d1 = np.full(len(q), np.inf)
    d2 = np.full(len(q), np.inf)
    for i, m in enumerate(res):
        if len(m) >= 1:
            best[i] = m[0].trainIdx
            d1[i] = m[0].distance
        if len(m) >= 2:
            d2[i] = m[1].distance
    return best, d1, d2


def match(a: Features, b: Features, *, ratio: float = 0.8, mutual: bool = True) -> Matches:
    """Match features ``a`` against ``b``.

    Parameters
    ----------
    a, b
        Features of two images, of the same kind.
    ratio
        Keep a pair when ``best < ratio * second best`` (Lowe's ratio test);
        with a single candidate in ``b`` the test always passes.
    mutual
        Keep only pairs that are each other's best match (one-to-one pairs).

    Returns
    -------
    Matches
        Sorted by index in ``a``.
    """
    if a.kind != b.kind:
        raise ConfigError(f"cannot match {a.kind} features against {b.kind} features")
    if not 0.0 < ratio <= 1.0:
        raise ConfigError(f"ratio must be in (0, 1], got {ratio!r}")
    empty = np.zeros(0, dtype=np.int64)
    if len(a) == 0 or len(b) == 0:
        return Matches(empty, empty, np.zeros(0), a, b)
    back = None
    if a.binary and a.descriptors.shape[1] % 8 == 0:
        best, d1, d2, back = _knn_hamming(a.descriptors, b.descriptors)
    elif a.binary:
        best, d1, d2 = _knn(a.descriptors, b.descriptors, True)
    else:
        best, d1, d2, back = _knn_l2(a.descriptors, b.descriptors)
    ok = (best >= 0) & ((d1 < ratio * d2) | ~np.isfinite(d2))
    if mutual:
        if back is None:
            back, _, _ = _knn(b.descriptors, a.descriptors, a.binary)
        idx = np.arange(len(a))
        ok &= back[np.where(best >= 0, best, 0)] == idx
    ia = np.flatnonzero(ok)
    ib = best[ia]
    # The ratio test alone can map two queries to one train feature; keep the closer one.
    if not mutual and len(ia):
        order = np.lexsort((d1[ia], ib))
        first = np.r_[True, ib[order][1:] != ib[order][:-1]]
        sel = np.sort(order[first])
        ia, ib = ia[sel], ib[sel]
    return Matches(ia, ib, d1[ia], a, b)
