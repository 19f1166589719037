"""Visual loop-closure detection: a Bayesian filter over the map's places on tf-idf bag-of-words scores,
each accepted closure verified by 2-point RANSAC (the qualitative-localization paper's detector).

The hypotheses are "the current image shows place ``i``" for every node of
the map and "it shows a new place". Each image:

1. **prediction**: the belief of every place is carried by the odometry
   since the last image (a place's pose composed with the odometry increment)
   and spread over the places around where it lands (a Gaussian of
   ``spread`` [m] in the plane and ``spread_angle`` [rad] in heading: the
   graph's neighbourhood in the metric map); the "new place" hypothesis keeps
   ``stay_new`` of its mass and gives the rest to the places uniformly; a
   place gives ``to_new`` of its mass to "new";
2. **likelihood**: the tf-idf cosine ``s_i`` of the image's words with every
   place (an inverted index, :class:`~toponav.vision.bow.BowDatabase`); with
   ``mu`` and ``sigma`` the mean and spread of the scores and ``z_i = (s_i -
   mu) / sigma``, a place scoring above ``mu + sigma`` has likelihood
   ``exp(gain (z_i - 1))``, every other place 1, and "new" the likelihood of
   a place at ``new_place_z`` (Angeli et al.'s incremental bags of words
   threshold the scores at ``mu + sigma`` the same way; their linear
   likelihood ``z_i + 1`` needs five or six revisiting images before a
   closure is believed, this one one or two);
3. **decision**: when the places within ``spread`` of the most probable one
   hold at least ``accept`` of the posterior, the ``verify`` most probable
   places are matched against the image (ratio test, one-to-one) and the
   pairs fitted with :func:`~toponav.vision.geometry.ransac_similarity`;
   a place is verified with ``min_inliers`` inliers, an image-plane rotation
   under ``max_rotation`` and a scale within ``max_log_scale`` of 1 (and in
   mapping mode a heading change under ``max_heading``, the paper's
   translation threshold). Of the verified places the one whose image scale
   is nearest 1 wins (``select="scale"``: the place nearest along the way;
   ``"heading"``: the smallest heading change, the paper's smallest
   translation); the heading change is the median bearing shift of
   the inliers (:func:`~toponav.vision.geometry.heading_change`), never the
   fitted ``tx``.

Places recorded less than ``exclude_recent`` images ago are not candidates
(they look alike because they are the same stretch of the current drive).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from toponav.core.errors import ConfigError
from toponav.core.se2 import compose, relative
from toponav.vision.bow import BowDatabase
from toponav.vision.features import Features, match
from toponav.vision.geometry import RansacConfig, heading_change, ransac_similarity
from toponav.vision.vocabulary import Vocabulary


@dataclass(frozen=True)
class LoopClosureConfig:
    """Parameters of :class:`LoopClosureDetector` (see the module docstring)."""

    spread: float = 0.75
    spread_angle: float = math.radians(30.0)
    stay_new: float = 0.9
    to_new: float = 0.1
    gain: float = 1.5
    new_place_z: float = 2.0
    accept: float = 0.4
    verify: int = 4
    ratio: float = 0.8
    ransac_threshold: float = 3.0
    ransac_iterations: int = 200
    min_inliers: int = 15
    max_rotation: float = math.radians(10.0)
    max_log_scale: float = 0.25
    max_heading: float | None = None
    exclude_recent: int = 20
    select: str = "scale"

    def __post_init__(self) -> None:
        for name in (
            "spread",
            "spread_angle",
            "ransac_threshold",
            "max_rotation",
            "max_log_scale",
            "gain",
            "new_place_z",
        ):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ConfigError(f"loop closure {name} must be positive, got {v!r}")
        for name in ("stay_new", "to_new", "accept"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ConfigError(f"loop closure {name} must be in [0, 1], got {v!r}")
        if self.max_heading is not None and not self.max_heading > 0:
            raise ConfigError(f"loop closure max_heading must be positive or None, got {self.max_heading!r}")
        for name in ("verify", "min_inliers", "ransac_iterations"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"loop closure {name} must be >= 1, got {getattr(self, name)!r}")
        if self.select not in ("scale", "heading"):
            raise ConfigError(f"loop closure select must be 'scale' or 'heading', got {self.select!r}")
        if int(self.exclude_recent) < 0:
            raise ConfigError(f"loop closure exclude_recent must be >= 0, got {self.exclude_recent!r}")

    def ransac(self) -> RansacConfig:
        return RansacConfig(
            threshold=self.ransac_threshold, iterations=int(self.ransac_iterations), min_inliers=int(self.min_inliers)
        )


@dataclass(frozen=True)
class Closure:
    """An accepted loop closure: the image shows place ``node``, the robot turned by ``dtheta`` [rad] from it.

    ``posterior`` is the filter's belief in the place (and its neighbours);
    ``inliers`` the RANSAC support; ``scale`` and ``rotation`` the fitted
    image-plane similarity. When a second verified place within ``2 spread``
    of it shows a scale on the other side of 1 (one place ahead of the
    robot, one behind), ``toward`` is that place and ``fraction`` in [0, 0.5]
    how far towards it the robot is (where the log scale crosses 0 between
    the two); otherwise ``toward`` is -1.
    """

    node: int
    dtheta: float
    posterior: float
    inliers: int
    scale: float
    rotation: float
    toward: int = -1
    fraction: float = 0.0


@dataclass(frozen=True)
class Decision:
    """What the detector made of one image: ``closure`` (None when no place was accepted), the most probable
    place ``best`` (-1 for "new"), its neighbourhood's posterior ``belief``, the posterior of "new" ``p_new``,
    and how many places were verified."""

    closure: Closure | None
    best: int
    belief: float
    p_new: float
    verified: int


class LoopClosureDetector:
    """The Bayesian loop-closure filter over a growing (mapping) or fixed (navigation) set of places.

    Parameters
    ----------
    vocabulary
        The visual words (a static vocabulary, as the paper's embedded version).
    config
        Filter and verification parameters.
    rng
        Draws RANSAC's samples.
    wrap_width
        Image width [px] of a panorama whose x axis wraps, or None.
    """

    def __init__(
        self,
        vocabulary: Vocabulary,
        config: LoopClosureConfig | None = None,
        rng: np.random.Generator | None = None,
        *,
        wrap_width: float | None = None,
    ) -> None:
        self.config = config or LoopClosureConfig()
        self.vocabulary = vocabulary
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.wrap_width = wrap_width
        self.db = BowDatabase(vocabulary)
        self._poses: list[np.ndarray] = []
        self._features: list[Features] = []
        self._pose_arr = np.zeros((0, 3))
        self._tree: cKDTree | None = None
        self._belief = np.zeros(0)
        self._p_new = 1.0
        self._odom: np.ndarray | None = None
        self._images = 0
        self._added_at: list[int] = []
        self._ransac = self.config.ransac()

    # -- the map --------------------------------------------------------------------------
    def __len__(self) -> int:
        return len(self._poses)

    @property
    def poses(self) -> np.ndarray:
        """``(N, 3)`` place poses in the map frame."""
        self._sync()
        return self._pose_arr

    def add_place(self, pose: np.ndarray, features: Features, words: np.ndarray | None = None) -> int:
        """Add a place at ``pose`` (map frame) with its image's features; returns its index."""
        w = self.vocabulary.assign(features.descriptors) if words is None else words
        self.db.add_words(w)
        self._poses.append(np.asarray(pose, dtype=np.float64).copy())
        self._features.append(features)
        self._added_at.append(self._images)
        self._pose_arr = None  # rebuilt on the next use: adding many places stays linear
        self._tree = None
        return len(self._poses) - 1

    def _sync(self) -> None:
        if self._pose_arr is None or self._pose_arr.shape[0] != len(self._poses):
            self._pose_arr = np.array(self._poses).reshape(-1, 3)
        if self._belief.shape[0] != len(self._poses):
            self._belief = np.r_[self._belief, np.zeros(len(self._poses) - self._belief.shape[0])]

    def set_poses(self, poses: np.ndarray) -> None:
        """Replace the place poses ``(N, 3)`` (after the map is relaxed)."""
        p = np.asarray(poses, dtype=np.float64)
        if p.shape != (len(self), 3):
            raise ConfigError(f"poses must be ({len(self)}, 3), got {p.shape}")
        self._poses = [row.copy() for row in p]
        self._pose_arr = p.copy()
        self._tree = None

    def features(self, i: int) -> Features:
        return self._features[i]

    def reset_belief(self, pose: np.ndarray | None = None, std: float = 0.5) -> None:
        """Belief "new place" (None) or a Gaussian of ``std`` [m] around ``pose`` over the places."""
        self._odom = None
        self._sync()
        if pose is None or len(self) == 0:
            self._belief = np.zeros(len(self))
            self._p_new = 1.0
            return
        d2 = np.sum((self._pose_arr[:, :2] - np.asarray(pose)[:2]) ** 2, axis=1)
        dth = _wrap(self._pose_arr[:, 2] - pose[2])
        b = np.exp(-0.5 * d2 / std**2 - 0.5 * (dth / self.config.spread_angle) ** 2)
        s = b.sum()
        self._p_new = 0.1 if s > 1e-12 else 1.0
        self._belief = (1.0 - self._p_new) * b / s if s > 1e-12 else np.zeros(len(self))

    # -- one image ------------------------------------------------------------------------
    def _eligible(self) -> np.ndarray:
        if len(self) == 0:
            return np.zeros(0, dtype=bool)
        added = np.asarray(self._added_at)
        return added <= self._images - int(self.config.exclude_recent)

    def _predict(self, odom: np.ndarray, eligible: np.ndarray) -> np.ndarray:
        c = self.config
        n = len(self)
        pred = np.zeros(n)
        if self._tree is None:
            self._tree = cKDTree(self._pose_arr[:, :2])
        delta = None if self._odom is None else relative(self._odom, odom)
        src = np.flatnonzero(self._belief > 1e-6 * max(self._belief.max(initial=0.0), 1e-300))
        if src.size > 64:
            src = src[np.argsort(-self._belief[src])[:64]]
        radius = 3.0 * c.spread
        for j in src:
            land = self._pose_arr[j] if delta is None else compose(self._pose_arr[j], delta)
            near = np.asarray(self._tree.query_ball_point(land[:2], radius), dtype=np.int64)
            if near.size == 0:
                continue
            d2 = np.sum((self._pose_arr[near, :2] - land[:2]) ** 2, axis=1)
            dth = _wrap(self._pose_arr[near, 2] - land[2])
            k = np.exp(-0.5 * d2 / c.spread**2 - 0.5 * (dth / c.spread_angle) ** 2)
            ks = k.sum()
            if ks > 0:
                pred[near] += self._belief[j] * k / ks
        pred *= eligible
        mass = pred.sum()
        to_places = (1.0 - c.stay_new) * self._p_new
        n_el = int(eligible.sum())
        p_new = c.stay_new * self._p_new + c.to_new * mass
        pred *= 1.0 - c.to_new
        if n_el:
            pred[eligible] += to_places / n_el
        else:
            p_new += to_places
        self._p_new = p_new
        return pred

    def observe(self, odom: np.ndarray, features: Features, words: np.ndarray | None = None) -> Decision:
        """Update the belief with one image (and the odometry ``T_odom_base`` it was taken at)."""
        c = self.config
        odom = np.asarray(odom, dtype=np.float64)
        w = self.vocabulary.assign(features.descriptors) if words is None else words
        self._images += 1
        self._sync()
        eligible = self._eligible()
        if len(self) == 0 or not eligible.any() or len(w) == 0:
            if len(self):
                self._belief = np.zeros(len(self))
            self._p_new = 1.0
            self._odom = odom
            return Decision(None, -1, 0.0, 1.0, 0)
        pred = self._predict(odom, eligible)
        self._odom = odom
        s = self.db.scores_words(w).astype(np.float64)
        se = s[eligible]
        mu, sigma = float(se.mean()), float(se.std())
        like = np.ones(len(self))
        if sigma > 1e-9:
            hi = eligible & (s > mu + sigma)
            like[hi] = np.exp(c.gain * ((s[hi] - mu) / sigma - 1.0))
            like_new = math.exp(c.gain * (c.new_place_z - 1.0))
        else:
            like_new = 1.0
        post = pred * like
        p_new = self._p_new * like_new
        z = post.sum() + p_new
        self._belief = post / z
        self._p_new = p_new / z
        best = int(np.argmax(self._belief))
        if self._tree is None:
            self._tree = cKDTree(self._pose_arr[:, :2])
        hood = np.asarray(self._tree.query_ball_point(self._pose_arr[best, :2], c.spread), dtype=np.int64)
        dth = np.abs(_wrap(self._pose_arr[hood, 2] - self._pose_arr[best, 2]))
        belief = float(self._belief[hood[dth <= c.spread_angle]].sum())
        if belief < c.accept:
            return Decision(None, best, belief, self._p_new, 0)
        cands = np.argsort(-self._belief, kind="stable")[: int(c.verify)]
        cands = cands[self._belief[cands] > 0]
        found: list[Closure] = []
        for i in cands:
            cl = self.verify(int(i), features)
            if cl is not None:
                found.append(Closure(cl.node, cl.dtheta, belief, cl.inliers, cl.scale, cl.rotation))
        if not found:
            return Decision(None, best, belief, self._p_new, len(cands))
        win = min(found, key=self._rank)
        la = math.log(max(win.scale, 1e-9))
        for f in sorted(found, key=self._rank):
            lb = math.log(max(f.scale, 1e-9))
            gap = float(np.hypot(*(self._pose_arr[f.node, :2] - self._pose_arr[win.node, :2])))
            if f.node != win.node and la * lb < 0 and 0 < gap <= 2 * c.spread:
                win = Closure(win.node, win.dtheta, win.posterior, win.inliers, win.scale, win.rotation, f.node,
                              min(la / (la - lb), 0.5))  # fmt: skip
                break
        # The closure settles the belief on the verified place.
        self._belief = np.zeros(len(self))
        self._belief[win.node] = 1.0 - 0.05
        self._p_new = 0.05
        return Decision(win, win.node, belief, self._p_new, len(cands))

    def _rank(self, f: Closure) -> tuple:
        if self.config.select == "heading":
            return (abs(f.dtheta), -f.inliers)
        return (abs(math.log(max(f.scale, 1e-9))), -f.inliers)

    def verify(self, node: int, features: Features) -> Closure | None:
        """Match ``features`` against place ``node`` and test the 2D similarity (None when it fails)."""
        c = self.config
        ref = self._features[node]
        m = match(ref, features, ratio=c.ratio)
        if len(m) < int(c.min_inliers):
            return None
        p, q = m.points()
        sim = ransac_similarity(p, q, self.rng, self._ransac, wrap_width=self.wrap_width)
        if not sim.ok or abs(sim.rotation) > c.max_rotation or abs(math.log(max(sim.scale, 1e-9))) > c.max_log_scale:
            return None
        dth = heading_change(ref.bearing[m.ia], features.bearing[m.ib], sim.inliers)
        if not math.isfinite(dth):
            # No camera model: the median column shift over a focal length of half the width.
            from toponav.vision.geometry import median_column_shift

            shift = median_column_shift(p, q, sim.inliers, wrap_width=self.wrap_width)
            dth = -math.atan2(shift, 0.5 * float(np.max(p[:, 0]) + 1.0))
        if c.max_heading is not None and abs(dth) > c.max_heading:
            return None
        return Closure(node, float(dth), 1.0, sim.n_inliers, sim.scale, sim.rotation)


def _wrap(a: np.ndarray) -> np.ndarray:
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


__all__ = ["Closure", "Decision", "LoopClosureConfig", "LoopClosureDetector"]
