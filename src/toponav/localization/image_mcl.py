"""Image-based Monte Carlo localization over a visual topological map (the image-MCL paper).

Particles are poses near the map's nodes, ``(x, y, theta)`` in the ``map``
frame (the teach run's odometry), on the shared
:class:`~toponav.localization.particle_filter.ParticleFilter` core:

- **motion**: the odometry motion model (:class:`~toponav.localization.mcl.OdometryMotion`);
- **measurement** (:class:`ImageMeasurement`): the view's SIFT features are
  retrieved coarse-to-fine against the map's images
  (:class:`~toponav.vision.coarse_to_fine.ImageDatabase`); the paper's
  weight ``w_i = 1/K sum_j d(I_t, I_j) (D - dist(x_i, x_j))`` sums each
  retrieved image's similarity ``d`` times a kernel of the distance from
  particle ``i`` to where image ``j`` was taken. ``kernel="linear"`` is the
  paper's ``D - dist`` (``D`` the farthest image from the particle);
  ``kernel="gaussian"`` (the default) is ``exp(-dist^2 / 2 sigma^2)``, which
  does not keep weight on particles metres away and so converges to
  decimetres. A front camera sees only what is ahead, so an image also
  votes by heading: ``exp(-dtheta^2 / 2 sigma_theta^2)`` against the image's
  heading turned by the median bearing change of the verified matches (the
  view's heading relative to the image's). A floor
  ``floor`` keeps every particle alive against a wrong retrieval;
- **injection** (recovery, :meth:`ImageMCL._inject`): at each resampling
  ``inject_ratio`` of the particles are redrawn around the latest top
  retrievals (in proportion to their similarity), when the best one passes
  ``inject_similarity``;
- **global start** (:meth:`ImageMCL.init_global`, also what an update before
  any initialisation does): particles spread around every map image's pose.

The estimate is the weighted mean of the posterior's heaviest cluster (the
particles within ``cluster_radius`` of the heaviest 1 m cell).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from toponav.core.errors import ConfigError
from toponav.localization.confidence import ConfidenceConfig, LocalizerState
from toponav.localization.mcl import OdometryMotion
from toponav.localization.particle_filter import ParticleFilter
from toponav.localization.visual_map import VisualMap
from toponav.vision.coarse_to_fine import Retrieval
from toponav.vision.features import Features

KERNELS = ("gaussian", "linear")


@dataclass(frozen=True)
class ImageMCLConfig:
    """Parameters of :class:`ImageMCL`.

    Parameters
    ----------
    particles
        Number of particles.
    alphas
        Odometry noise (AMCL's ``alpha1..4``).
    update_min_d, update_min_a
        Motion [m], [rad] between measurement updates.
    resample_ess_ratio
        Resample below this share of effective particles.
    top_k
        Retrieved images that weigh the particles.
    kernel
        ``gaussian`` or the paper's ``linear``.
    sigma_xy
        Width [m] of the gaussian kernel.
    sigma_theta
        Width [rad] of the heading vote.
    floor
        Likelihood every particle keeps (relative to a perfect match).
    min_similarity
        A view whose best retrieval is below this weighs nothing.
    inject_ratio, inject_similarity
        Share of particles redrawn around the top retrievals at each resampling, and the best
        similarity needed to do so.
    spread
        Standard deviations ``(x, y, theta)`` of particles drawn around an image pose.
    cluster_radius
        Radius [m] of the estimate's cluster.
    """

    particles: int = 1000
    alphas: tuple[float, float, float, float] = (0.1, 0.1, 0.1, 0.1)
    update_min_d: float = 0.2
    update_min_a: float = 0.2
    resample_ess_ratio: float = 0.5
    top_k: int = 5
    kernel: str = "gaussian"
    sigma_xy: float = 0.5
    sigma_theta: float = 0.1
    floor: float = 0.05
    min_similarity: float = 0.3
    inject_ratio: float = 0.05
    inject_similarity: float = 0.6
    spread: tuple[float, float, float] = (0.3, 0.3, 0.15)
    cluster_radius: float = 1.5

    def __post_init__(self) -> None:
        if int(self.particles) < 1 or int(self.top_k) < 1:
            raise ConfigError("particles and top_k must be >= 1")
        if self.kernel not in KERNELS:
            raise ConfigError(f"kernel must be one of {', '.join(KERNELS)}, got {self.kernel!r}")
        for name in ("sigma_xy", "sigma_theta", "cluster_radius"):
            v = getattr(self, name)
            if not (v > 0 and math.isfinite(v)):
                raise ConfigError(f"{name} must be positive, got {v!r}")
        for name in ("floor", "min_similarity", "inject_ratio", "inject_similarity", "resample_ess_ratio"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ConfigError(f"{name} must be in [0, 1], got {v!r}")
        if len(self.alphas) != 4 or any(not a >= 0 for a in self.alphas):
            raise ConfigError(f"alphas must be four non-negative numbers, got {self.alphas!r}")
        if len(self.spread) != 3 or any(not s >= 0 for s in self.spread):
            raise ConfigError(f"spread must be three non-negative standard deviations, got {self.spread!r}")


@dataclass(frozen=True, eq=False)
class ImageObservation:
    """A view's retrieval: image ids, similarities and the image poses ``(k, 3)``."""

    ids: np.ndarray
    similarity: np.ndarray
    poses: np.ndarray

    @property
    def best(self) -> float:
        return float(self.similarity[0]) if len(self.similarity) else 0.0


def weigh_retrievals(
    particles: np.ndarray, poses: np.ndarray, similarity: np.ndarray, config: ImageMCLConfig
) -> np.ndarray:
    """``(N,)`` likelihood in ``[floor, 1]`` of particles ``(N, 3)`` given retrieved image poses ``(k, 3)``.

    ``floor + (1 - floor) * sum_j s_j k(d_ij) h(dtheta_ij) / sum_j s_j`` with
    the distance kernel ``k`` and heading vote ``h`` of :class:`ImageMCLConfig`.
    """
    s = np.asarray(similarity, dtype=np.float64)
    dx = particles[:, None, 0] - poses[None, :, 0]
    dy = particles[:, None, 1] - poses[None, :, 1]
    d2 = dx * dx + dy * dy
    if config.kernel == "gaussian":
        k = np.exp(-0.5 * d2 / config.sigma_xy**2)
    else:  # the paper's D - dist, D the farthest retrieved image from each particle
        d = np.sqrt(d2)
        big = d.max(axis=1, keepdims=True)
        k = (big - d) / np.maximum(big, 1e-9)
    dth = (particles[:, None, 2] - poses[None, :, 2] + np.pi) % (2 * np.pi) - np.pi
    h = np.exp(-0.5 * (dth / config.sigma_theta) ** 2)
    lik = (k * h) @ s / max(float(s.sum()), 1e-12)
    return config.floor + (1.0 - config.floor) * lik


class ImageMeasurement:
    """The sensor model: a view's SIFT features -> its retrievals -> weights (see the module docstring)."""

    def __init__(self, vmap: VisualMap, config: ImageMCLConfig, rng: np.random.Generator) -> None:
        self.map = vmap
        self.config = config
        self.rng = rng  # RANSAC's own stream: the filter's draws stay motion, resampling, hooks
        self.last: ImageObservation | None = None

    def retrieve(self, features: Features) -> Retrieval:
        return self.map.database.retrieve(features, int(self.config.top_k), self.rng)

    def observe(self, features: Features | ImageObservation) -> ImageObservation | None:
        """The view's top retrievals, or None when the best is below ``min_similarity``.

        Each retrieved image's pose, with its heading turned by the bearing change of its verified
        matches, is where the view says the robot stands and faces. An :class:`ImageObservation`
        (a retrieval made already) is taken as it is.
        """
        if isinstance(features, ImageObservation):
            self.last = features
            return features
        r = self.retrieve(features)
        keep = r.similarity >= self.config.min_similarity
        if not keep.any():
            self.last = None
            return None
        ids = r.ids[keep]
        poses = self.map.poses[ids].copy()
        dh = np.nan_to_num(r.dheading[keep], nan=0.0)
        poses[:, 2] = (poses[:, 2] + dh + np.pi) % (2 * np.pi) - np.pi
        self.last = ImageObservation(ids, r.similarity[keep].astype(np.float64), poses)
        return self.last

    def weigh(self, particles: np.ndarray, weights: np.ndarray, obs: ImageObservation) -> np.ndarray:
        return weights * weigh_retrievals(particles, obs.poses, obs.similarity, self.config)


class ImageMCL(ParticleFilter):
    """Monte Carlo localization on a visual topological map (see the module docstring).

    Parameters
    ----------
    vmap
        The map.
    config
        Filter parameters.
    rng
        The filter's randomness (a second stream is spawned from it for RANSAC).
    """

    def __init__(self, vmap: VisualMap, config: ImageMCLConfig | None = None, rng: np.random.Generator | None = None):
        c = config or ImageMCLConfig()
        if rng is None:
            raise ConfigError("ImageMCL needs an rng")
        (sensor_rng,) = rng.spawn(1)
        super().__init__(
            OdometryMotion(c.alphas),
            ImageMeasurement(vmap, c, sensor_rng),
            rng,
            dim=3,
            particles=int(c.particles),
            update_min_d=c.update_min_d,
            update_min_a=c.update_min_a,
            resample_ess_ratio=c.resample_ess_ratio,
            confidence=ConfidenceConfig(fit_tracking=0.5, fit_lost=0.2, spread_tracking=0.5, spread_lost=3.0),
        )
        self.map = vmap
        self.cfg = c
        self._estimate: np.ndarray | None = None
        self._cluster = (np.inf, 0.0)

    # -- initialisation ----------------------------------------------------------------------------
    def _around(self, poses: np.ndarray, n: int, p: np.ndarray | None = None) -> np.ndarray:
        idx = self.rng.choice(len(poses), size=n, p=p)
        out = poses[idx] + self.rng.normal(0.0, 1.0, (n, 3)) * np.asarray(self.cfg.spread)
        out[:, 2] = (out[:, 2] + np.pi) % (2 * np.pi) - np.pi
        return out

    def init_global(self) -> None:
        """Particles spread around every map image's pose (an unknown start)."""
        self.init_particles(self._around(self.map.poses, self.n_particles))

    def init_pose(self, pose, std=(0.3, 0.3, 0.15)) -> None:
        """Particles around a believed pose ``(3,)`` with standard deviations ``std``."""
        p = np.asarray(pose, dtype=np.float64).reshape(3)
        out = p + self.rng.normal(0.0, 1.0, (self.n_particles, 3)) * np.asarray(std, dtype=np.float64)
        out[:, 2] = (out[:, 2] + np.pi) % (2 * np.pi) - np.pi
        self.init_particles(out)

    def init_place(self, xy, std=(0.3, 0.3)) -> None:
        """Particles around a position ``(2,)`` (or around any of ``(K, 2)``) with standard deviations ``std`` [m],
        any heading."""
        n = self.n_particles
        centres = np.atleast_2d(np.asarray(xy, dtype=np.float64))[:, :2]
        pick = self.rng.integers(0, len(centres), n)
        out = np.empty((n, 3))
        out[:, :2] = centres[pick] + self.rng.normal(0.0, 1.0, (n, 2)) * np.asarray(std)
        out[:, 2] = self.rng.uniform(-np.pi, np.pi, n)
        self.init_particles(out)

    def _start(self) -> None:
        self.init_global()

    # -- hooks -----------------------------------------------------------------------------------
    def _inject(self, particles: np.ndarray) -> np.ndarray:
        obs = self.sensor.last
        n = int(round(self.cfg.inject_ratio * len(particles)))
        if obs is None or n == 0 or obs.best < self.cfg.inject_similarity:
            return particles
        p = obs.similarity / obs.similarity.sum()
        slots = self.rng.choice(len(particles), size=n, replace=False)
        out = particles.copy()
        out[slots] = self._around(obs.poses, n, p)
        return out

    def _after_weighing(self, observation: ImageObservation, total: float) -> None:
        est = self.estimate()
        d = float(np.min(np.hypot(*(observation.poses[:, :2] - est[:2]).T)))
        fit = observation.best if d <= self.cfg.cluster_radius else 0.0
        spread, weight = self._cluster
        self.monitor.update(fit, spread, weight)

    def _posterior_changed(self) -> None:
        self._estimate = None

    # -- read-out ---------------------------------------------------------------------------------
    def estimate(self) -> np.ndarray:
        """``(3,)`` weighted mean of the posterior's heaviest cluster ``T_map_base``."""
        if self._estimate is not None:
            return self._estimate.copy()
        parts, w = self.posterior
        cell = np.floor(parts[:, :2]).astype(np.int64)
        keys, inv = np.unique(cell, axis=0, return_inverse=True)
        mass = np.bincount(inv.reshape(-1), weights=w, minlength=len(keys))
        centre = keys[int(np.argmax(mass))] + 0.5
        near = np.hypot(*(parts[:, :2] - centre).T) <= self.cfg.cluster_radius
        wn = w[near]
        tot = float(wn.sum())
        xy = (parts[near, :2] * wn[:, None]).sum(0) / tot
        th = math.atan2(float(np.sin(parts[near, 2]) @ wn), float(np.cos(parts[near, 2]) @ wn))
        var = ((parts[near, :2] - xy) ** 2 * wn[:, None]).sum(0) / tot
        self._cluster = (float(np.sqrt(var.max())), tot)
        self._estimate = np.array([xy[0], xy[1], th])
        return self._estimate.copy()

    @property
    def spread(self) -> float:
        """Largest positional standard deviation [m] of the estimate's cluster."""
        self.estimate()
        return self._cluster[0]

    def localizer_state(self) -> LocalizerState:
        return self.state


__all__ = ["KERNELS", "ImageMCL", "ImageMCLConfig", "ImageMeasurement", "ImageObservation", "weigh_retrievals"]
