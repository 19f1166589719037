"""The particle-filter core every toponav particle filter is built on.

A particle filter here is three things, split as Nav2's AMCL splits them
(``nav2_amcl``'s ``MotionModel`` and ``Laser`` plug-ins around one ``pf``):

- a **state**: ``(N, D)`` float64 particles (a pose ``(x, y, theta)`` for
  :class:`~toponav.localization.mcl.MonteCarloLocalizer`, a pose and two
  scales for :class:`~toponav.localization.scale_mcl.ScaleMCL`, a node and an
  offset along an edge for a filter on a topological map) and their weights;
- a :class:`MotionModel`: ``move(particles, odom_from, odom_to, rng)``, the
  particles after the odometry moved from one pose to another;
- a :class:`SensorModel`: ``observe(measurement)``, the usable part of a
  measurement (a scan's end points, an image's descriptor) or None, and
  ``weigh(particles, weights, observation)``, the unnormalised posterior
  weights (the prior weights times the measurement's likelihood; a model that
  works in log space returns ``exp`` of its log posterior, shifted).

:class:`ParticleFilter` owns what every filter repeats: the odometry
reference, the update gating, the posterior bookkeeping, the effective
sample size, resampling, read-only views and the confidence monitor. The
cycle (:meth:`ParticleFilter.update`):

1. The odometry pose ``T_odom_base`` comes in; nothing happens until it has
   moved ``update_min_d`` [m] or ``update_min_a`` [rad] from the reference
   (the pose of the last filter update), except that the first measurement
   after an initialisation, or after a motion step that had none, is always
   weighed.
2. The particles move: ``motion.move(particles, reference, odom, rng)``; the
   reference becomes ``odom``.
3. With a measurement: ``sensor.observe``; None (nothing usable) leaves the
   weights alone and weighs the next measurement whatever the motion.
   Otherwise ``sensor.weigh``, the weights are normalised (their sum before,
   ``total``, is handed to :meth:`ParticleFilter._after_weighing`, where
   augmented MCL reads its fit), the weighted set is kept as the posterior
   that estimates are read from, and when the effective sample size
   ``1 / sum(w**2)`` falls below ``resample_ess_ratio * N`` the particles are
   resampled (systematic, :func:`~toponav.localization.resampling.systematic_resample`;
   :meth:`ParticleFilter._inject` may replace some, as recovery does).

Randomness comes only from the ``rng`` passed in, and the core draws from it
only in the motion model, the resampling and the filter's own hooks, in
that order: the same generator state and inputs give bit-identical particles.
"""

from __future__ import annotations

import math
from typing import Any, Protocol, runtime_checkable

import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.se2 import relative
from toponav.localization.confidence import ConfidenceConfig, ConfidenceMonitor, LocalizerState
from toponav.localization.resampling import systematic_resample


@runtime_checkable
class MotionModel(Protocol):
    """How particles move with odometry."""

    def move(self, particles: np.ndarray, odom_from: np.ndarray, odom_to: np.ndarray,
             rng: np.random.Generator) -> np.ndarray:  # fmt: skip
        """The particles ``(N, D)`` after the odometry moved from ``odom_from`` to ``odom_to``.

        Both are ``(3,)`` cumulative odometry poses ``T_odom_base``. Returns a
        new array (the filter never writes into one it has handed out).
        """
        ...


@runtime_checkable
class SensorModel(Protocol):
    """How a measurement weighs particles."""

    def observe(self, measurement: Any) -> Any | None:
        """The usable part of ``measurement`` (e.g. a scan's end points); None when nothing in it can be weighed."""
        ...

    def weigh(self, particles: np.ndarray, weights: np.ndarray, observation: Any) -> np.ndarray:
        """``(N,)`` non-negative unnormalised posterior weights, not all zero: ``weights`` ``(N,)``
        (normalised) times the likelihood of ``observation`` for each particle ``(N, D)``."""
        ...


def _readonly(a: np.ndarray) -> np.ndarray:
    v = a.view()
    v.setflags(write=False)
    return v


class ParticleFilter:
    """The shared core of a particle filter (module docstring).

    Parameters
    ----------
    motion
        The motion model.
    sensor
        The sensor model.
    rng
        The filter's only source of randomness.
    dim
        Columns ``D`` of a particle.
    particles
        Initial number of particles ``N`` (the filter starts uninitialised).
    update_min_d, update_min_a
        Motion [m], [rad] since the last filter update before the next one.
    resample_ess_ratio
        Resample when the effective sample size drops below this fraction of ``N``.
    confidence
        Thresholds of the filter's verdict on itself (:attr:`state`).

    Notes
    -----
    A filter subclasses this with its state and models and overrides the
    hooks it needs: :meth:`_start` (an :meth:`update` before any
    initialisation), :meth:`_after_weighing` (after each measurement update,
    before resampling), :meth:`_inject` (at each resampling) and
    :meth:`_posterior_changed` (to drop caches of the posterior).

    Examples
    --------
    A one-dimensional filter: the position along a corridor, odometry along
    x, and a sensor that reads the distance to the corridor's end at 10 m.

    >>> import numpy as np
    >>> class Along:
    ...     def move(self, particles, odom_from, odom_to, rng):
    ...         step = odom_to[0] - odom_from[0]
    ...         return particles + step + rng.normal(0.0, 0.05, particles.shape)
    >>> class EndRange:
    ...     def observe(self, r):
    ...         return r
    ...     def weigh(self, particles, weights, r):
    ...         return weights * np.exp(-0.5 * ((10.0 - particles[:, 0] - r) / 0.1) ** 2)
    >>> rng = np.random.default_rng(0)
    >>> pf = ParticleFilter(Along(), EndRange(), rng, dim=1, particles=500, update_min_d=0.0, update_min_a=0.0)
    >>> pf.init_particles(rng.uniform(0.0, 10.0, (500, 1)))
    >>> for k in range(5):
    ...     _ = pf.update([0.5 * k, 0.0, 0.0], 10.0 - 2.0 - 0.5 * k)  # the robot starts at 2 m
    >>> round(float(pf.weights @ pf.particles[:, 0]), 1)
    4.0
    """

    def __init__(
        self,
        motion: MotionModel,
        sensor: SensorModel,
        rng: np.random.Generator,
        *,
        dim: int,
        particles: int,
        update_min_d: float,
        update_min_a: float,
        resample_ess_ratio: float = 0.5,
        confidence: ConfidenceConfig | None = None,
    ) -> None:
        if int(particles) != particles or particles < 1:
            raise ConfigError(f"particles must be an integer >= 1, got {particles!r}")
        for name, v in (("update_min_d", update_min_d), ("update_min_a", update_min_a)):
            if not (v >= 0.0 and math.isfinite(v)):
                raise ConfigError(f"{name} must be a non-negative number, got {v!r}")
        if not 0.0 <= resample_ess_ratio <= 1.0:
            raise ConfigError(f"resample_ess_ratio must be in [0, 1], got {resample_ess_ratio!r}")
        self.motion = motion
        self.sensor = sensor
        self.rng = rng
        self.update_min_d = float(update_min_d)
        self.update_min_a = float(update_min_a)
        self.resample_ess_ratio = float(resample_ess_ratio)
        n = int(particles)
        self._particles = np.zeros((n, int(dim)), dtype=np.float64)
        self._weights = np.full(n, 1.0 / n)
        # The weighted posterior of the last update, before resampling.
        self._post_particles = self._particles
        self._post_weights = self._weights
        self._initialized = False
        self._odom_ref: np.ndarray | None = None  # odometry at the last filter update
        self._odom_last: np.ndarray | None = None  # latest odometry
        self._force_update = True
        self.n_updates = 0
        self.n_resamples = 0
        self.monitor = ConfidenceMonitor(confidence if confidence is not None else ConfidenceConfig())

    # -- initialisation ----------------------------------------------------------
    def _reset(self, particles: np.ndarray) -> None:
        """Start over from ``particles`` ``(N, D)`` with equal weights; motion counts from the latest odometry."""
        n = particles.shape[0]
        self._particles = particles
        self._weights = np.full(n, 1.0 / n)
        self._initialized = True
        self._force_update = True
        self._set_posterior()
        self.monitor.reset()
        # The initial state describes the robot now: motion counts from here.
        self._odom_ref = None if self._odom_last is None else self._odom_last.copy()

    def init_particles(self, particles) -> None:
        """Start from ``particles`` ``(N, D)`` with equal weights (a filter's own initialisers, such as
        :meth:`MonteCarloLocalizer.init_pose <toponav.localization.mcl.MonteCarloLocalizer.init_pose>`,
        draw them for it)."""
        p = np.array(particles, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != self._particles.shape[1] or p.shape[0] < 1:
            raise ConfigError(f"particles must be (N, {self._particles.shape[1]}) with N >= 1, got shape {p.shape}")
        if not np.all(np.isfinite(p)):
            raise ConfigError("particles must be finite")
        self._reset(p)

    def _start(self) -> None:
        """Called by :meth:`update` before any initialisation; the default refuses."""
        raise ConfigError(f"{type(self).__name__} needs an initialisation before update()")

    @property
    def initialized(self) -> bool:
        """True once the filter holds a belief."""
        return self._initialized

    @property
    def n_particles(self) -> int:
        """The current number of particles."""
        return int(self._particles.shape[0])

    def resize(self, particles: int) -> None:
        """Resample the current posterior to ``particles`` equally weighted particles (systematic)."""
        n = int(particles)
        if n < 1:
            raise ConfigError(f"particles must be >= 1, got {particles!r}")
        if n == self.n_particles:
            return
        idx = systematic_resample(self._weights, self.rng, n)
        self._particles = self._particles[idx]
        self._weights = np.full(n, 1.0 / n)
        self._set_posterior()

    # -- filtering ---------------------------------------------------------------
    def update(self, odom, measurement=None) -> bool:
        """Feed one odometry pose and, optionally, a measurement taken there.

        Parameters
        ----------
        odom
            ``(3,)`` cumulative odometry pose ``T_odom_base``.
        measurement
            What the sensor model weighs (a :class:`~toponav.core.types.LaserScan`
            for the laser filters), or None.

        Returns
        -------
        bool
            True when the filter ran a measurement update.
        """
        odom = np.asarray(odom, dtype=np.float64).reshape(-1)
        if odom.shape != (3,) or not np.all(np.isfinite(odom)):
            raise ValueError(f"odom must be a finite (3,) pose, got {odom!r}")
        if not self._initialized:
            self._start()
        self._odom_last = odom.copy()
        if self._odom_ref is None:
            self._odom_ref = odom.copy()
        d = relative(self._odom_ref, odom)
        moved = math.hypot(d[0], d[1]) >= self.update_min_d or abs(d[2]) >= self.update_min_a
        if not moved and not (measurement is not None and self._force_update):
            return False
        if np.any(d != 0.0):
            self._particles = self.motion.move(self._particles, self._odom_ref, odom, self.rng)
            self._set_posterior()
        self._odom_ref = odom.copy()
        if measurement is None:
            self._force_update = True
            return False
        return self._measure(measurement)

    def _measure(self, measurement) -> bool:
        obs = self.sensor.observe(measurement)
        if obs is None:
            self._force_update = True
            return False
        self._force_update = False
        w = self.sensor.weigh(self._particles, self._weights, obs)
        total = float(w.sum())
        self._weights = w / total
        self._set_posterior()
        self.n_updates += 1
        self._after_weighing(obs, total)
        if self.n_eff < self.resample_ess_ratio * self.n_particles:
            self._resample()
        return True

    def _after_weighing(self, observation, total: float) -> None:
        """Hook after each measurement update (``total``: the weights' sum before normalising)."""

    def _resample(self) -> None:
        n = self.n_particles
        idx = systematic_resample(self._weights, self.rng)
        self._particles = self._inject(self._particles[idx])
        self._weights = np.full(n, 1.0 / n)
        self.n_resamples += 1

    def _inject(self, particles: np.ndarray) -> np.ndarray:
        """Hook at each resampling: the resampled particles (a new array), possibly some replaced."""
        return particles

    def _set_posterior(self) -> None:
        # Arrays are replaced, never written in place, so these stay valid.
        self._post_particles = self._particles
        self._post_weights = self._weights
        self._posterior_changed()

    def _posterior_changed(self) -> None:
        """Hook whenever the posterior changes (drop what was computed from it)."""

    # -- read-out ------------------------------------------------------------------
    @property
    def particles(self) -> np.ndarray:
        """``(N, D)`` read-only particles at the last filter update.

        This is the current set, after any resampling; the next update
        replaces the array rather than writing into it.
        """
        return _readonly(self._particles)

    @property
    def weights(self) -> np.ndarray:
        """``(N,)`` read-only normalized weights of :attr:`particles`."""
        return _readonly(self._weights)

    @property
    def posterior(self) -> tuple[np.ndarray, np.ndarray]:
        """Read-only ``(particles, weights)`` of the last measurement update, before any resampling
        (estimates are read from these: resampling only adds variance)."""
        return _readonly(self._post_particles), _readonly(self._post_weights)

    @property
    def n_eff(self) -> float:
        """Effective sample size ``1 / sum(w**2)``."""
        return float(1.0 / np.dot(self._weights, self._weights))

    @property
    def state(self) -> LocalizerState:
        """``tracking``, ``uncertain`` or ``lost``: the filter's verdict on its estimate at the last
        measurement update (see :mod:`toponav.localization.confidence`); ``uncertain`` until one."""
        return self.monitor.state

    def _odom_since_update(self) -> np.ndarray:
        """``(3,)`` odometry increment since the last filter update (zeros before one)."""
        if self._odom_ref is None or self._odom_last is None:
            return np.zeros(3)
        return relative(self._odom_ref, self._odom_last)
