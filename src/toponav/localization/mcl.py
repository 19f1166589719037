"""Monte Carlo localization on an occupancy grid (AMCL-like).

The filter follows Nav2 AMCL: odometry motion model
(:mod:`~toponav.localization.motion`), likelihood-field laser model
(:mod:`~toponav.localization.sensor_models`), filter updates only after
``update_min_d`` / ``update_min_a`` of motion (the first scan after an
initialisation always updates), and augmented-MCL recovery (Thrun et al.,
table 8.3): short- and long-term averages ``w_fast``, ``w_slow`` of the
measurement fit, and at each resampling every new particle is drawn uniformly
over the free cells with probability ``max(0, 1 - w_fast / w_slow)``.

Three choices differ from AMCL and are deliberate:

- resampling is low-variance (systematic) and happens only when the
  effective sample size drops below ``resample_ess_ratio * N``;
- the fit fed to ``w_fast`` / ``w_slow`` is the weighted mean, over
  particles, of ``(p - 1) / M``: the mean ``pz**3`` per usable beam, so that
  a scan with fewer usable beams (open space, max-range readings) does not
  read as a worse fit and trigger injections;
- ``w_fast`` and ``w_slow`` are bias-corrected exponential averages (a plain
  mean of the fits so far until about ``1 / alpha`` of them have come in)
  and are not reset after an injection, as in Thrun's algorithm. AMCL seeds
  both with the first fit, so ``w_slow`` stays pinned to the fit of the
  initial pose for thousands of updates, and after a tight initial pose the
  filter keeps injecting a large share of its particles while it tracks
  well; AMCL's reset after each injection, on the other hand, stops recovery
  after one burst.

The pose estimate is the weighted mean of the dominant cluster: the particles
within ``cluster_radius`` / ``cluster_angle`` of the best-weighted region
(found on a coarse ``(x, y, theta)`` histogram, refined by a few mean-shift
steps), with a circular mean for theta. It is taken from the weighted
posterior of the last update, before resampling: resampling only adds
variance, and freshly injected particles have not been weighed yet.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from toponav.core.config import nested_config
from toponav.core.errors import ConfigError, UnknownName
from toponav.core.se2 import compose, wrap_angle
from toponav.core.types import LaserScan
from toponav.localization import beam_model as _beam_model  # noqa: F401  (registers "beam")
from toponav.localization._mcl_kernels import cluster_stats, on_cells
from toponav.localization.confidence import ConfidenceConfig, scan_fit
from toponav.localization.motion import gaussian_poses, sample_motion_model_odometry
from toponav.localization.particle_filter import ParticleFilter
from toponav.localization.sensor_models import SENSOR_MODELS, LikelihoodFieldConfig, ScanModel, ScanObservation
from toponav.maps.distance import LikelihoodField
from toponav.maps.grid import GridGeometry, OccupancyGrid

# Upper bound on the number of cells of the clustering histogram.
_MAX_HIST_CELLS = 2_000_000
_MEAN_SHIFT_STEPS = 8


@dataclass(frozen=True)
class MCLConfig:
    """Parameters of :class:`MonteCarloLocalizer` (Nav2 AMCL defaults).

    Parameters
    ----------
    particles
        Number of particles ``N``.
    max_beams, z_hit, z_rand, sigma_hit, max_dist
        Likelihood-field model, see
        :class:`~toponav.localization.sensor_models.LikelihoodFieldConfig`.
    alphas
        Odometry noise ``(alpha1, alpha2, alpha3, alpha4)``: rot<-rot,
        rot<-trans, trans<-trans, trans<-rot (AMCL ``alpha1..alpha4``).
    update_min_d, update_min_a
        Motion [m], [rad] since the last filter update before the next one.
    resample_ess_ratio
        Resample when the effective sample size drops below this fraction of ``N``.
    recovery_alpha_slow, recovery_alpha_fast
        Averaging rates of ``w_slow`` and ``w_fast``; both 0 disables recovery.
    cluster_radius, cluster_angle
        Extent [m], [rad] of the dominant cluster around its mean.
    sensor_model
        Name of the laser model in
        :data:`~toponav.localization.sensor_models.SENSOR_MODELS`:
        ``"likelihood_field"`` (AMCL's, the default),
        ``"likelihood_field_product"`` (the tempered product of
        :class:`~toponav.localization.sensor_models.ProductFieldModel`) or
        ``"beam"`` (AMCL's beam model, a raycast per beam:
        :class:`~toponav.localization.beam_model.BeamModel`).
    confidence
        Thresholds of the filter's own verdict, :attr:`MonteCarloLocalizer.state`
        (see :class:`~toponav.localization.confidence.ConfidenceConfig`).
    self_check
        Judge the estimate at every measurement update (:attr:`MonteCarloLocalizer.state`)
        and keep only a trace of weight on particles that stand on occupied
        cells; False skips both (the state stays ``uncertain``), for a
        filter that must be as cheap as possible.
    temperature, floor
        The product model's temperature and floor (see
        :class:`~toponav.localization.sensor_models.ProductFieldConfig`);
        ``floor=None`` puts a floor exactly when recovery is on, which needs
        the absolute scores it gives. Unused by ``"likelihood_field"``.
    """

    particles: int = 2000
    max_beams: int = 60
    z_hit: float = 0.5
    z_rand: float = 0.5
    sigma_hit: float = 0.2
    max_dist: float = 2.0
    alphas: tuple[float, float, float, float] = (0.2, 0.2, 0.2, 0.2)
    update_min_d: float = 0.25
    update_min_a: float = 0.2
    resample_ess_ratio: float = 0.5
    recovery_alpha_slow: float = 0.001
    recovery_alpha_fast: float = 0.1
    cluster_radius: float = 1.0
    cluster_angle: float = 0.5
    sensor_model: str = "likelihood_field"
    temperature: float = 10.0
    floor: bool | None = None
    confidence: ConfidenceConfig = ConfidenceConfig()
    self_check: bool = True

    def __post_init__(self) -> None:
        nested_config(self, "confidence", ConfidenceConfig)
        if int(self.particles) != self.particles or self.particles < 1:
            raise ConfigError(f"particles must be an integer >= 1, got {self.particles!r}")
        object.__setattr__(self, "particles", int(self.particles))
        alphas = tuple(float(a) for a in self.alphas)
        if len(alphas) != 4 or any(not (a >= 0.0 and np.isfinite(a)) for a in alphas):
            raise ConfigError(f"alphas must be four non-negative numbers, got {self.alphas!r}")
        object.__setattr__(self, "alphas", alphas)
        for name in ("update_min_d", "update_min_a"):
            v = getattr(self, name)
            if not (v >= 0.0 and np.isfinite(v)):
                raise ConfigError(f"{name} must be a non-negative number, got {v!r}")
        if not 0.0 <= self.resample_ess_ratio <= 1.0:
            raise ConfigError(f"resample_ess_ratio must be in [0, 1], got {self.resample_ess_ratio!r}")
        slow, fast = self.recovery_alpha_slow, self.recovery_alpha_fast
        if not (0.0 <= slow <= 1.0 and 0.0 <= fast <= 1.0):
            raise ConfigError(f"recovery alphas must be in [0, 1], got slow={slow!r}, fast={fast!r}")
        if (slow > 0.0 or fast > 0.0) and not slow < fast:
            raise ConfigError(
                f"recovery_alpha_slow ({slow}) must be smaller than recovery_alpha_fast ({fast}); "
                "set both to 0 to disable recovery"
            )
        for name in ("cluster_radius", "cluster_angle"):
            v = getattr(self, name)
            if not (v > 0.0 and np.isfinite(v)):
                raise ConfigError(f"{name} must be a positive number, got {v!r}")
        self.sensor()  # validates the sensor-model fields
        try:
            model = SENSOR_MODELS.get(self.sensor_model)
        except UnknownName as exc:
            raise ConfigError(f"sensor_model: {exc}") from None
        if not callable(getattr(model, "from_mcl", None)):
            raise ConfigError(f"sensor_model {self.sensor_model!r} cannot be built from an MCLConfig (no from_mcl)")
        if not (self.temperature > 0.0 and np.isfinite(self.temperature)):
            raise ConfigError(f"temperature must be a positive number, got {self.temperature!r}")
        if self.sensor_model == "likelihood_field_product" and self.recovery and self.floor is False:
            raise ConfigError(
                "the product sensor model without floor gives relative scores, which recovery cannot read: "
                "set floor to None or True, or turn recovery off"
            )

    @property
    def recovery(self) -> bool:
        """True when augmented-MCL recovery is on."""
        return self.recovery_alpha_fast > 0.0

    def sensor(self) -> LikelihoodFieldConfig:
        """The likelihood-field model's part of the configuration."""
        return LikelihoodFieldConfig(
            max_beams=self.max_beams,
            z_hit=self.z_hit,
            z_rand=self.z_rand,
            sigma_hit=self.sigma_hit,
            max_dist=self.max_dist,
        )


@dataclass(frozen=True)
class _Cluster:
    mean: np.ndarray  # (3,) T_map_base at the last filter update
    cov: np.ndarray  # (3, 3)
    weight: float  # share of the total weight


#: Weight factor of a particle on an occupied cell (not 0: a map a few cells off must not empty the filter).
_IN_OBSTACLE_WEIGHT = 1e-3


class OdometryMotion:
    """The odometry motion model of :mod:`~toponav.localization.motion` (AMCL's ``diff`` model),
    as a :class:`~toponav.localization.particle_filter.MotionModel` over ``(N, 3)`` poses."""

    def __init__(self, alphas: tuple[float, float, float, float]) -> None:
        self.alphas = tuple(float(a) for a in alphas)

    def move(self, particles: np.ndarray, odom_from: np.ndarray, odom_to: np.ndarray,
             rng: np.random.Generator) -> np.ndarray:  # fmt: skip
        """The poses after the odometry moved from ``odom_from`` to ``odom_to`` (``T_odom_base`` each)."""
        return sample_motion_model_odometry(particles, odom_from, odom_to, self.alphas, rng)


class ScanMeasurement:
    """A laser model from :data:`~toponav.localization.sensor_models.SENSOR_MODELS` as the
    :class:`~toponav.localization.particle_filter.SensorModel` of a pose filter.

    ``observe(scan)`` is a :class:`~toponav.localization.sensor_models.ScanObservation`
    of the model's end points (None when it has none); ``weigh`` multiplies
    the weights by the model's scores. With
    ``occupied`` (a ``(rows, cols)`` mask on ``geometry``) a particle standing
    on an occupied cell keeps only :data:`_IN_OBSTACLE_WEIGHT` of its score: a
    robot cannot stand inside a wall, and from there every end point lands on
    occupied cells, so such a pose may outscore the robot's own.
    """

    def __init__(self, model: ScanModel, occupied: np.ndarray | None = None, geometry: GridGeometry | None = None):
        self.model = model
        self._occupied = None if occupied is None else np.ascontiguousarray(occupied, dtype=bool)
        self._geometry = geometry

    def observe(self, scan: LaserScan) -> ScanObservation | None:
        """The scan with the end points the model weighs, or None when there are none."""
        ends = self.model.endpoints(scan)
        return ScanObservation(scan, ends) if ends.shape[0] else None

    def in_obstacle(self, particles: np.ndarray) -> np.ndarray:
        """``(N,)`` whether each pose stands on an occupied cell (False without a mask)."""
        if self._occupied is None:
            return np.zeros(particles.shape[0], dtype=bool)
        geo = self._geometry
        ox, oy, oyaw = geo.origin
        return on_cells(np.ascontiguousarray(particles, dtype=np.float64), self._occupied, ox, oy, oyaw,
                        1.0 / geo.resolution)  # fmt: skip

    def weigh(self, particles: np.ndarray, weights: np.ndarray, obs: ScanObservation) -> np.ndarray:
        """``weights * score`` ``(N,)``, the in-obstacle factor applied to the score."""
        p = self.model.score(particles, obs.scan, obs.endpoints)
        if self._occupied is not None:
            inside = self.in_obstacle(particles)
            if inside.any():
                p = np.where(inside, p * _IN_OBSTACLE_WEIGHT, p)
        return weights * p


class MonteCarloLocalizer(ParticleFilter):
    """Particle filter over ``(x, y, theta)`` in the frame of a fixed occupancy grid.

    The :class:`~toponav.localization.particle_filter.ParticleFilter` core
    with :class:`OdometryMotion`, a :class:`ScanMeasurement` of the laser model
    the configuration names, augmented-MCL recovery (:meth:`_inject`) and the
    dominant-cluster estimate.

    Parameters
    ----------
    grid
        The map; its occupied cells are what the laser sees, its free cells
        where global initialisation and recovery put particles.
    config
        Filter parameters.
    rng
        The filter's only source of randomness: the same generator state and
        inputs give bit-identical particles.
    sensor_model
        Builds the laser model on the map's likelihood field instead of the
        one ``config.sensor_model`` names.

    Notes
    -----
    The filter starts uninitialised; :meth:`update` before :meth:`init_pose`
    or :meth:`init_global` initialises globally.

    Examples
    --------
    >>> import numpy as np
    >>> from toponav.core.types import LaserScan
    >>> from toponav.maps.raycast import Raycaster
    >>> occ = np.zeros((60, 80), dtype=bool)
    >>> occ[[0, -1], :] = True; occ[:, [0, -1]] = True; occ[10:25, 50:58] = True  # a 4 x 3 m room, a box
    >>> grid = OccupancyGrid.from_masks(occ, 0.05)
    >>> beams = np.linspace(-np.pi, np.pi, 90, endpoint=False)
    >>> truth = np.array([1.5, 1.5, 0.2])
    >>> scan = LaserScan(Raycaster(grid).cast_poses(truth, beams, 8.0), beams, 0.05, 8.0)
    >>> cfg = MCLConfig(particles=500, update_min_d=0.0, update_min_a=0.0)  # weigh every scan
    >>> mcl = MonteCarloLocalizer(grid, cfg, np.random.default_rng(0))
    >>> mcl.init_pose([1.7, 1.4, 0.1], [0.2, 0.2, 0.1])
    >>> for _ in range(5):
    ...     _ = mcl.update([0.0, 0.0, 0.0], scan)  # standing still
    >>> bool(np.hypot(*(mcl.estimate()[:2] - truth[:2])) < 0.1)
    True
    """

    def __init__(
        self,
        grid: OccupancyGrid,
        config: MCLConfig,
        rng: np.random.Generator,
        sensor_model: Callable[[LikelihoodField], object] | None = None,
    ) -> None:
        if not isinstance(config, MCLConfig):
            raise ConfigError(f"config must be an MCLConfig, got {type(config).__name__}")
        self.grid = grid
        self.config = config
        self.field = LikelihoodField(grid, config.max_dist)
        # A laser model offers endpoints(scan) and score(particles, scan, endpoints) (ScanModel); the one
        # the configuration names unless ``sensor_model`` builds another one on this map's field.
        if sensor_model is not None:
            self.sensor_model = sensor_model(self.field)
        else:
            model = SENSOR_MODELS.get(config.sensor_model)
            extra = {"grid": grid} if getattr(model, "needs_grid", False) else {}
            self.sensor_model = model.from_mcl(self.field, config, **extra)
        measurement = ScanMeasurement(
            self.sensor_model, grid.occupied if config.self_check else None, grid.geometry
        )
        super().__init__(
            OdometryMotion(config.alphas), measurement, rng, dim=3, particles=config.particles,
            update_min_d=config.update_min_d, update_min_a=config.update_min_a,
            resample_ess_ratio=config.resample_ess_ratio, confidence=config.confidence,
        )  # fmt: skip
        self._free_idx = np.flatnonzero(grid.free.ravel())
        self._w_slow = 0.0
        self._w_fast = 0.0
        self._ema_slow = 0.0
        self._ema_fast = 0.0
        self._fit_updates = 0
        self._cluster: _Cluster | None = None
        self.n_injected = 0
        # The fit counts a beam that ends at unknown space as explained: the map cannot say it is
        # wrong (a SLAM map's unobserved space beyond a window, a doorway, the map's edge).
        if grid.unknown.any():
            solid = grid.with_data(np.where(grid.unknown, np.int8(100), grid.data))
            self._fit_field = LikelihoodField(solid, max(2.0 * config.confidence.fit_tolerance, grid.resolution))
        else:
            self._fit_field = self.field

    # -- initialisation ----------------------------------------------------------
    def init_pose(
        self, mean, std, particles: int | None = None, free_only: bool = False, global_share: float = 0.0
    ) -> None:
        """Gaussian initialisation around ``mean`` ``(3,)`` with per-axis ``std`` ``(3,)`` [m, m, rad].

        ``particles`` overrides the configured count for this start (a wide
        re-seed after the filter got lost needs more than tracking);
        ``free_only`` draws again the poses that fall outside the map's free cells;
        ``global_share`` of the particles are spread over the whole free space
        instead (a robot that was carried may be anywhere).
        """
        mean = np.asarray(mean, dtype=np.float64).reshape(-1)
        std = np.asarray(std, dtype=np.float64).reshape(-1)
        if mean.shape != (3,) or std.shape != (3,):
            raise ConfigError(f"init_pose needs mean (3,) and std (3,), got {mean.shape} and {std.shape}")
        if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(std)) and np.all(std >= 0.0)):
            raise ConfigError(f"init_pose needs a finite mean and non-negative std, got {mean}, {std}")
        n = self.config.particles if particles is None else int(particles)
        if n < 1:
            raise ConfigError(f"particles must be >= 1, got {particles!r}")
        p = gaussian_poses(mean, std, n, self.rng, self.grid.is_free if free_only else None)
        if not 0.0 <= global_share <= 1.0:
            raise ConfigError(f"global_share must be in [0, 1], got {global_share!r}")
        k = int(round(global_share * n))
        if k:
            p[n - k :] = self._random_poses(k)
        p[:, 2] = wrap_angle(p[:, 2])
        self._reset(p)

    def init_global(self, particles: int | None = None) -> None:
        """Uniform initialisation over the free cells, with uniform headings.

        ``particles`` overrides the configured count for this start (a global
        start needs many more than tracking; :meth:`resize` brings the count
        back down once the filter has converged).
        """
        n = self.config.particles if particles is None else int(particles)
        if n < 1:
            raise ConfigError(f"particles must be >= 1, got {particles!r}")
        self._reset(self._random_poses(n))

    def _start(self) -> None:
        self.init_global()

    def transform_belief(self, T_new_old) -> None:
        """Move every particle by the rigid transform ``T_new_old`` ``(3,)`` (map frame), keeping
        the weights, the confidence memory and the recovery averages: the belief is carried away
        as a whole (a kidnap of the filter, for testing that it notices)."""
        T = np.asarray(T_new_old, dtype=np.float64).reshape(-1)
        if T.shape != (3,) or not np.all(np.isfinite(T)):
            raise ConfigError(f"transform_belief needs a finite (3,) transform, got {T_new_old!r}")
        p = compose(T, self._particles)
        p[:, 2] = wrap_angle(p[:, 2])
        self._particles = p
        self._set_posterior()

    def _reset(self, particles: np.ndarray) -> None:
        self._w_slow = 0.0
        self._w_fast = 0.0
        self._ema_slow = 0.0
        self._ema_fast = 0.0
        self._fit_updates = 0
        super()._reset(particles)

    def _random_poses(self, k: int) -> np.ndarray:
        if self._free_idx.size == 0:
            raise ConfigError("the map has no free cell to place particles in")
        cols = self.grid.shape[1]
        cells = self._free_idx[self.rng.integers(0, self._free_idx.size, size=k)]
        rows_i, cols_i = np.divmod(cells, cols)
        uv = self.rng.random((k, 2))
        rc = np.stack([rows_i + uv[:, 0] - 0.5, cols_i + uv[:, 1] - 0.5], axis=-1)
        xy = self.grid.geometry.cell_to_world(rc)
        th = self.rng.uniform(-np.pi, np.pi, size=k)
        return np.column_stack([xy, th])

    # -- filtering ---------------------------------------------------------------
    def update(self, odom, scan: LaserScan | None) -> bool:
        """Feed one odometry pose and, optionally, a scan.

        The particles move once the odometry has moved ``update_min_d`` or
        ``update_min_a`` since the last filter update; a scan is weighed then,
        and also when it is the first scan since an initialisation or since a
        motion step that had no scan.

        Parameters
        ----------
        odom
            ``(3,)`` cumulative odometry pose ``T_odom_base``.
        scan
            The scan taken at ``odom``, or None.

        Returns
        -------
        bool
            True when the filter ran a measurement update.
        """
        return super().update(odom, scan)

    def _after_weighing(self, obs: ScanObservation, total: float) -> None:
        if self.config.recovery:
            m = obs.endpoints.shape[0]
            fit = (total - 1.0) / m  # weights summed to 1 before: weighted mean of (p - 1) / m
            self._fit_updates += 1
            k = self._fit_updates
            a_s, a_f = self.config.recovery_alpha_slow, self.config.recovery_alpha_fast
            self._ema_slow += a_s * (fit - self._ema_slow)
            self._ema_fast += a_f * (fit - self._ema_fast)
            # Bias-corrected: until ~1/alpha fits have come in, a plain mean of them.
            self._w_slow = self._ema_slow / (1.0 - (1.0 - a_s) ** k) if a_s > 0.0 else fit
            self._w_fast = self._ema_fast / (1.0 - (1.0 - a_f) ** k)
        if self.config.self_check:
            self._judge(obs.endpoints)

    def _judge(self, endpoints_base: np.ndarray) -> None:
        # The posterior's dominant cluster (cached for estimate() until the next update).
        c = self._get_cluster()
        a, b, d = float(c.cov[0, 0]), float(c.cov[0, 1]), float(c.cov[1, 1])
        major = 0.5 * (a + d) + math.sqrt(0.25 * (a - d) ** 2 + b * b)  # the larger eigenvalue of the 2 x 2
        fit = scan_fit(self._fit_field, c.mean, endpoints_base, self.config.confidence.fit_tolerance)
        ratio = self._w_fast / self._w_slow if self.config.recovery and self._w_slow > 0.0 else None
        self.monitor.update(fit, math.sqrt(max(major, 0.0)), c.weight, ratio)

    @property
    def injection_probability(self) -> float:
        """``max(0, 1 - w_fast / w_slow)``: share of random particles at the next resampling."""
        if not self.config.recovery or self._w_slow <= 0.0:
            return 0.0
        return max(0.0, 1.0 - self._w_fast / self._w_slow)

    def _inject(self, new: np.ndarray) -> np.ndarray:
        # Augmented MCL: each resampled particle is replaced by a random one with probability p_rand.
        p_rand = self.injection_probability
        if p_rand > 0.0 and self._free_idx.size > 0:
            mask = self.rng.random(new.shape[0]) < p_rand
            k = int(mask.sum())
            if k:
                new[mask] = self._random_poses(k)
                self.n_injected += k
        return new

    def _posterior_changed(self) -> None:
        self._cluster = None

    # -- read-out ------------------------------------------------------------------
    def estimate(self) -> np.ndarray:
        """``(3,)`` pose ``T_map_base`` now: the dominant cluster's mean moved by odometry since."""
        c = self._get_cluster()
        return compose(c.mean, self._odom_since_update())

    def covariance(self) -> np.ndarray:
        """``(3, 3)`` covariance of :meth:`estimate` (dominant cluster) [m^2, m rad, rad^2]."""
        c = self._get_cluster()
        d = self._odom_since_update()
        th = c.mean[2]
        cs, sn = math.cos(th), math.sin(th)
        # Jacobian of compose(mean, d) with respect to mean.
        J = np.array([[1.0, 0.0, -sn * d[0] - cs * d[1]], [0.0, 1.0, cs * d[0] - sn * d[1]], [0.0, 0.0, 1.0]])
        return J @ c.cov @ J.T

    def cluster_weight(self) -> float:
        """Share of the posterior weight held by the dominant cluster."""
        return self._get_cluster().weight

    def converged(self, pos_std: float = 0.5, ang_std: float = 0.3, min_weight: float = 0.8) -> bool:
        """True when the dominant cluster holds ``min_weight`` of the weight and is tight.

        Parameters
        ----------
        pos_std
            Largest allowed positional standard deviation [m] (major axis).
        ang_std
            Largest allowed heading standard deviation [rad].
        min_weight
            Smallest share of the total weight the cluster must hold.
        """
        if not self._initialized:
            return False
        c = self._get_cluster()
        if c.weight < min_weight:
            return False
        cov = self.covariance()
        major = float(np.linalg.eigvalsh(cov[:2, :2])[-1])
        return math.sqrt(max(major, 0.0)) <= pos_std and math.sqrt(max(cov[2, 2], 0.0)) <= ang_std

    def _get_cluster(self) -> _Cluster:
        if self._cluster is None:
            self._cluster = _dominant_cluster(
                self._post_particles,
                self._post_weights,
                self.config.cluster_radius,
                self.config.cluster_angle,
            )
        return self._cluster


def _weighted_pose_stats(p: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    s = w.sum()
    wn = w / s
    mx = float(wn @ p[:, 0])
    my = float(wn @ p[:, 1])
    mth = math.atan2(float(wn @ np.sin(p[:, 2])), float(wn @ np.cos(p[:, 2])))
    dev = np.column_stack([p[:, 0] - mx, p[:, 1] - my, wrap_angle(p[:, 2] - mth)])
    cov = (dev * wn[:, None]).T @ dev
    return np.array([mx, my, float(wrap_angle(mth))]), cov


def _dominant_cluster(p: np.ndarray, w: np.ndarray, radius: float, angle: float) -> _Cluster:
    """Weighted mean and covariance of the particles around the best-weighted region."""
    total = float(w.sum())
    # Seed: the heaviest 3x3x3 block of a histogram with cells of radius/2 x
    # radius/2 x ~angle, theta wrapping around.
    lo = p[:, :2].min(axis=0)
    extent = p[:, :2].max(axis=0) - lo
    n_th = max(1, int(math.ceil(2.0 * math.pi / angle)))
    cell = radius / 2.0
    n_xy = np.floor(extent / cell).astype(np.int64) + 1
    if n_xy[0] * n_xy[1] * n_th > _MAX_HIST_CELLS:
        cell = max(cell, float(math.sqrt(extent[0] * extent[1] * n_th / _MAX_HIST_CELLS)) * 1.01 + 1e-9)
        n_xy = np.floor(extent / cell).astype(np.int64) + 1
    ix = np.minimum(((p[:, 0] - lo[0]) / cell).astype(np.int64), n_xy[0] - 1)
    iy = np.minimum(((p[:, 1] - lo[1]) / cell).astype(np.int64), n_xy[1] - 1)
    it = np.clip(((p[:, 2] + np.pi) * (n_th / (2.0 * np.pi))).astype(np.int64), 0, n_th - 1)
    flat = (ix * n_xy[1] + iy) * n_th + it
    hist = np.bincount(flat, weights=w, minlength=int(n_xy[0] * n_xy[1] * n_th)).reshape(
        int(n_xy[0]), int(n_xy[1]), n_th
    )
    smooth = ndimage.uniform_filter(hist, size=3, mode=("constant", "constant", "wrap"))
    bx, by, bt = np.unravel_index(int(np.argmax(smooth)), smooth.shape)
    near = (np.abs(ix - bx) <= 1) & (np.abs(iy - by) <= 1)
    dt = np.abs(it - bt)
    near &= np.minimum(dt, n_th - dt) <= 1
    if np.any(w[near] > 0.0):
        seed, _ = _weighted_pose_stats(p[near], w[near])
    else:
        seed = p[int(np.argmax(w))].copy()
    mean = np.empty(3)
    cov = np.empty((3, 3))
    weight = cluster_stats(p, w, seed, radius, angle, _MEAN_SHIFT_STEPS, mean, cov)
    if weight <= 0.0:  # an empty window: only a degenerate cloud gets here
        mean, cov = seed, np.zeros((3, 3))
    return _Cluster(mean=mean, cov=cov, weight=weight / total if total > 0 else 0.0)
