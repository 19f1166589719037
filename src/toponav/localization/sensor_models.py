"""Laser sensor models for particle filters.

:class:`LikelihoodFieldModel` is Nav2 AMCL's ``likelihood_field`` model. A
scan is subsampled to ``max_beams`` evenly spaced beams and the non-returns
among them are skipped (:meth:`LaserScan.endpoints
<toponav.core.types.LaserScan.endpoints>`: NaN, below ``range_min``, at
``range_max``). Each remaining endpoint, moved into the map frame by the
particle pose and ``T_base_laser``, reads the obstacle distance ``z`` of its
cell (``max_dist`` off the map; an unknown cell reads its own distance, see
:mod:`~toponav.localization.field_scoring`) and scores

    pz = z_hit * exp(-z**2 / (2 sigma_hit**2)) + z_rand / range_max.

The beams are combined as AMCL does, ``p = 1 + sum_j pz_j**3``, not as the
product of Thrun's textbook model: the cube sharpens the contrast between
beams while the sum keeps one bad beam (an unmapped obstacle, a person) from
vetoing a particle. ``p`` is not a normalized probability.

Because ``pz`` depends only on the cell, the model precomputes ``pz**3`` per
cell (float32) for each ``range_max`` it sees
(:func:`~toponav.localization.field_scoring.likelihood_table`); a beam then
costs one table load in the one scoring kernel
(:func:`~toponav.localization.field_scoring.score_field`).

:class:`ProductFieldModel` reads the same field but combines the beams as a
tempered product, ``exp((L - L_max) / T)`` with ``L = sum log pz``: sharper,
it wins tracking on real logs (``docs/real-data.md``).

Both are registered in :data:`SENSOR_MODELS` (``"likelihood_field"``,
``"likelihood_field_product"``) and build themselves from an
:class:`~toponav.localization.mcl.MCLConfig` with ``from_mcl(field, config)``;
``MCLConfig.sensor_model`` picks one by name. What a registered model offers
is the :class:`ScanModel` protocol.

Examples
--------
>>> import numpy as np
>>> from toponav.core.types import LaserScan
>>> from toponav.maps.grid import OccupancyGrid
>>> occ = np.zeros((40, 40), dtype=bool); occ[:, 30] = True  # a wall at x = 1.5 m
>>> model = LikelihoodFieldModel(LikelihoodField(OccupancyGrid.from_masks(occ, 0.05), 2.0))
>>> scan = LaserScan(np.array([1.0, 8.0]), np.array([0.0, 0.5]), 0.05, 8.0)
>>> model.endpoints(scan)  # the second beam is no return
array([[1., 0.]])
>>> model.score(np.array([[0.5, 1.0, 0.0], [0.0, 1.0, 0.0]]), scan).round(3)  # on the wall, 0.5 m short
array([1.178, 1.001])
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Protocol, runtime_checkable

import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.registry import Registry
from toponav.core.types import LaserScan, subsample_beams
from toponav.localization.field_scoring import PARALLEL_MIN_EVALS, FieldTable, LikelihoodTables, score_field
from toponav.maps.distance import LikelihoodField

if TYPE_CHECKING:
    from toponav.localization.mcl import MCLConfig

__all__ = [
    "PARALLEL_MIN_EVALS",
    "SENSOR_MODELS",
    "LikelihoodFieldConfig",
    "LikelihoodFieldModel",
    "ProductFieldConfig",
    "ProductFieldModel",
    "ScanModel",
    "ScanObservation",
    "scan_endpoints_base",
    "subsample_beams",
]

SENSOR_MODELS: Registry = Registry("sensor model")


@dataclass(frozen=True)
class ScanObservation:
    """What a laser filter's sensor model keeps of a scan (its ``observe``): the scan and the end
    points ``(M, 2)`` [m] in ``base_link`` it weighs (``M >= 1``)."""

    scan: LaserScan
    endpoints: np.ndarray


@runtime_checkable
class ScanModel(Protocol):
    """What :data:`SENSOR_MODELS` holds: a laser model that scores ``(N, 3)`` poses for one scan.

    :class:`~toponav.localization.mcl.MonteCarloLocalizer` wraps the one its
    configuration names in its measurement step
    (:class:`~toponav.localization.mcl.ScanMeasurement`). A model registers
    under a name and offers ``from_mcl(field, config)`` (with a
    ``needs_grid = True`` class attribute it also gets ``grid=``).
    """

    def endpoints(self, scan: LaserScan) -> np.ndarray:
        """``(M, 2)`` end points [m] in ``base_link`` of the beams the model weighs; none: skip the scan."""
        ...

    def score(self, particles, scan: LaserScan, endpoints_base=None, out=None, parallel=None) -> np.ndarray:
        """``(N,)`` non-negative likelihood factors of the poses ``particles`` ``(N, 3)``."""
        ...


@dataclass(frozen=True)
class LikelihoodFieldConfig:
    """Parameters of the likelihood-field model (Nav2 AMCL defaults).

    Parameters
    ----------
    max_beams
        Beams used per scan (AMCL ``max_beams``).
    z_hit, z_rand
        Mixture weights of the Gaussian hit term and the uniform random term.
    sigma_hit
        Standard deviation [m] of the hit term.
    max_dist
        Obstacle distance [m] at which the field is clipped
        (``laser_likelihood_max_dist``).
    """

    max_beams: int = 60
    z_hit: float = 0.5
    z_rand: float = 0.5
    sigma_hit: float = 0.2
    max_dist: float = 2.0

    def __post_init__(self) -> None:
        if int(self.max_beams) != self.max_beams or self.max_beams < 1:
            raise ConfigError(f"max_beams must be an integer >= 1, got {self.max_beams!r}")
        for name in ("z_hit", "z_rand"):
            v = getattr(self, name)
            if not (0.0 <= v and np.isfinite(v)):
                raise ConfigError(f"{name} must be a non-negative number, got {v!r}")
        if not self.z_hit + self.z_rand > 0.0:
            raise ConfigError("z_hit + z_rand must be positive")
        for name in ("sigma_hit", "max_dist"):
            v = getattr(self, name)
            if not (v > 0.0 and np.isfinite(v)):
                raise ConfigError(f"{name} must be a positive number, got {v!r}")


def scan_endpoints_base(scan: LaserScan, max_beams: int) -> np.ndarray:
    """End points ``(M, 2)`` [m] in ``base_link`` of the subsampled returns of ``scan``:
    :meth:`LaserScan.endpoints(max_beams) <toponav.core.types.LaserScan.endpoints>`."""
    return scan.endpoints(int(max_beams))


def _particles(particles) -> np.ndarray:
    p = np.ascontiguousarray(particles, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"particles must be (N, 3), got shape {p.shape}")
    return p


@SENSOR_MODELS.register("likelihood_field")
class LikelihoodFieldModel:
    """Nav2 AMCL's likelihood-field laser model on a fixed map.

    Parameters
    ----------
    field
        The obstacle distance field of the map; its ``max_dist`` must match
        ``config.max_dist``.
    config
        Model parameters.
    """

    def __init__(self, field: LikelihoodField, config: LikelihoodFieldConfig | None = None) -> None:
        config = LikelihoodFieldConfig() if config is None else config
        if abs(field.max_dist - config.max_dist) > 1e-12:
            raise ConfigError(
                f"likelihood field max_dist {field.max_dist} != sensor model max_dist {config.max_dist}"
            )
        self.field = field
        self.config = config
        self._tables = LikelihoodTables(
            field, z_hit=config.z_hit, z_rand=config.z_rand, sigma_hit=config.sigma_hit, form="cube"
        )

    @classmethod
    def from_mcl(cls, field: LikelihoodField, mcl: MCLConfig) -> LikelihoodFieldModel:
        """The model an :class:`~toponav.localization.mcl.MCLConfig` names, on ``field``."""
        return cls(field, mcl.sensor())

    def table(self, range_max: float) -> FieldTable:
        """The float32 table of ``pz**3`` per cell (and off the grid) for one ``range_max`` [m]."""
        return self._tables.get(range_max)

    def endpoints(self, scan: LaserScan) -> np.ndarray:
        """Endpoints ``(M, 2)`` [m] in ``base_link`` of the beams the model uses."""
        return scan.endpoints(self.config.max_beams)

    def score(
        self,
        particles,
        scan: LaserScan,
        endpoints_base: np.ndarray | None = None,
        out: np.ndarray | None = None,
        parallel: bool | None = None,
    ) -> np.ndarray:
        """AMCL score ``p = 1 + sum_j pz_j**3`` of each particle.

        Parameters
        ----------
        particles
            ``(N, 3)`` poses ``T_map_base``.
        scan
            The scan; its ``range_max`` sets the random term.
        endpoints_base
            Precomputed :meth:`endpoints` of ``scan``, to skip the subsampling.
        out
            Optional ``(N,)`` float64 output.
        parallel
            Force the threaded (True) or the serial (False) kernel; by default
            threads from :data:`PARALLEL_MIN_EVALS` beam evaluations on.

        Returns
        -------
        numpy.ndarray
            ``(N,)`` float64, each ``>= 1``; exactly 1 when no beam is usable.
        """
        p = _particles(particles)
        e = self.endpoints(scan) if endpoints_base is None else endpoints_base
        return score_field(p, e, self.table(scan.range_max), offset=1.0, parallel=parallel, out=out)


@dataclass(frozen=True)
class ProductFieldConfig:
    """Parameters of :class:`ProductFieldModel`.

    Parameters
    ----------
    max_beams, z_hit, z_rand, sigma_hit, max_dist
        As in :class:`~toponav.localization.sensor_models.LikelihoodFieldConfig`.
    temperature
        The log-likelihood sum is divided by this: neighbouring beams are not
        independent, and a plain product would be overconfident.
    floor
        Score ``1 + M exp(L / temperature)`` (``M`` usable beams) instead of the
        relative ``exp((L - L_max) / temperature)``: an absolute score in the
        form AMCL's recovery reads (``(p - 1) / M`` is the tempered geometric
        mean fit per beam), with a floor that caps how much one scan can
        favour a particle over another (at ``1 + M``) and so keeps competing
        hypotheses alive during global localization.
    min_explained, doubt_factor
        A scan that even the best particle explains this badly is weighed
        with a temperature ``doubt_factor`` times higher: its mean ``log pz``
        is below that of a scan with ``min_explained`` of its beams on an
        obstacle and the rest unexplained. Such scans see what the map does
        not hold (a crowd, a door closed since); weighed in full they scatter
        the cloud onto whatever spurious match scores best, while ignoring
        them would also ignore the scans that could pull a drifted cloud
        back. ``min_explained = 0`` weighs every scan in full.
    max_range
        Returns beyond this range [m] are not used: at 0.5 - 1 deg per beam
        their end points spread over decimetres, and what they hit through a
        window is rarely in a map built with a range cap (40 m by default).
    """

    max_beams: int = 90
    z_hit: float = 0.95
    z_rand: float = 0.05
    sigma_hit: float = 0.05
    max_dist: float = 2.0
    temperature: float = 10.0
    floor: bool = False
    min_explained: float = 0.0
    doubt_factor: float = 10.0
    max_range: float = 30.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.min_explained < 1.0:
            raise ConfigError(f"min_explained must be in [0, 1), got {self.min_explained!r}")
        if int(self.max_beams) != self.max_beams or self.max_beams < 1:
            raise ConfigError(f"max_beams must be an integer >= 1, got {self.max_beams!r}")
        if not (self.z_hit >= 0.0 and self.z_rand > 0.0):
            raise ConfigError(f"need z_hit >= 0 and z_rand > 0, got {self.z_hit!r}, {self.z_rand!r}")
        for name in ("sigma_hit", "max_dist", "temperature", "max_range", "doubt_factor"):
            v = getattr(self, name)
            if not (v > 0.0 and math.isfinite(v)):
                raise ConfigError(f"{name} must be a positive number, got {v!r}")

    @classmethod
    def from_mcl(
        cls, mcl: MCLConfig, temperature: float | None = None, floor: bool | None = None, min_explained: float = 0.0
    ) -> ProductFieldConfig:
        """The sensor fields of ``mcl``; ``temperature`` and ``floor`` default to ``mcl``'s own.

        ``mcl.floor = None`` means a floor exactly when recovery is on (it needs absolute scores).
        """
        temperature = mcl.temperature if temperature is None else temperature
        if floor is None:
            floor = mcl.recovery if mcl.floor is None else mcl.floor
        return cls(mcl.max_beams, mcl.z_hit, mcl.z_rand, mcl.sigma_hit, mcl.max_dist, temperature, floor, min_explained)


@SENSOR_MODELS.register("likelihood_field_product")
class ProductFieldModel:
    """Likelihood field with the beams combined as a (tempered) product, as in Thrun et al.

    Each usable beam end point (the same subsampling and validity rules as
    :class:`~toponav.localization.sensor_models.LikelihoodFieldModel`) reads
    the obstacle distance ``z`` of its cell and contributes
    ``log pz = log(z_hit exp(-z**2 / (2 sigma_hit**2)) + z_rand / range_max)``;
    a particle scores ``exp((L - L_max) / temperature)`` with ``L`` its sum
    and ``L_max`` the best particle's. Unlike AMCL's ``1 + sum pz**3``, a
    few beams that pin the pose along a corridor (its far end) weigh as
    much as they should. These scores are relative (the best particle scores
    1), so augmented-MCL recovery, which reads their scale, must be off;
    with ``floor`` the score is absolute instead (see
    :class:`ProductFieldConfig`) and recovery works.

    Parameters
    ----------
    field
        Obstacle distance field of the map (any origin yaw); ``max_dist`` must
        match the configuration's.
    config
        Model parameters.
    """

    def __init__(self, field: LikelihoodField, config: ProductFieldConfig | None = None) -> None:
        config = config or ProductFieldConfig()
        if abs(field.max_dist - config.max_dist) > 1e-12:
            raise ConfigError(f"likelihood field max_dist {field.max_dist} != model max_dist {config.max_dist}")
        self.field = field
        self.config = config
        self._tables = LikelihoodTables(
            field, z_hit=config.z_hit, z_rand=config.z_rand, sigma_hit=config.sigma_hit, form="log", dtype=np.float32
        )
        self.n_scored = 0
        self.n_gated = 0

    @classmethod
    def from_mcl(cls, field: LikelihoodField, mcl: MCLConfig) -> ProductFieldModel:
        """The model an :class:`~toponav.localization.mcl.MCLConfig` names, on ``field``."""
        return cls(field, ProductFieldConfig.from_mcl(mcl))

    def gate(self, range_max: float) -> float:
        """Mean ``log pz`` per beam below which a scan is not weighed (see ``min_explained``)."""
        c = self.config
        hit = math.log(c.z_hit + c.z_rand / range_max)
        miss = math.log(c.z_hit * math.exp(-(c.max_dist**2) / (2.0 * c.sigma_hit**2)) + c.z_rand / range_max)
        return c.min_explained * hit + (1.0 - c.min_explained) * miss

    def table(self, range_max: float) -> FieldTable:
        """The float32 table of ``log pz`` per cell (and off the grid) for one ``range_max`` [m]."""
        return self._tables.get(range_max)

    def endpoints(self, scan: LaserScan) -> np.ndarray:
        """End points ``(M, 2)`` [m] in ``base_link`` of the beams the model uses."""
        return scan.endpoints(self.config.max_beams, max_range=self.config.max_range)

    def log_likelihood(self, particles, scan: LaserScan, endpoints_base: np.ndarray | None = None) -> np.ndarray:
        """``(N,)`` summed ``log pz`` of each particle (untempered)."""
        p = _particles(particles)
        e = self.endpoints(scan) if endpoints_base is None else endpoints_base
        return score_field(p, e, self.table(scan.range_max))

    def score(
        self, particles, scan: LaserScan, endpoints_base: np.ndarray | None = None, out=None, parallel=None
    ) -> np.ndarray:
        """``(N,)`` scores: relative in ``(0, 1]``, or ``1 + M exp(L / T)`` with ``floor``."""
        e = self.endpoints(scan) if endpoints_base is None else np.asarray(endpoints_base, dtype=np.float64)
        L = self.log_likelihood(particles, scan, e)
        self.n_scored += 1
        m = max(e.shape[0], 1)
        T = self.config.temperature
        if self.config.min_explained > 0.0 and float(L.max()) / m < self.gate(scan.range_max):
            self.n_gated += 1
            T = T * self.config.doubt_factor
        if self.config.floor:
            s = 1.0 + e.shape[0] * np.exp(L / T)
        else:
            s = np.exp((L - L.max()) / T)
        if out is not None:
            out[:] = s
            return out
        return s
