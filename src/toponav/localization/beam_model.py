"""Nav2 AMCL's *beam* laser model: one ray cast per beam from every particle.

The likelihood field (:mod:`~toponav.localization.sensor_models`) reads the
obstacle distance at each beam's end point; the beam model instead casts each
beam from the particle's laser pose into the map
(:meth:`~toponav.maps.raycast.Raycaster.cast_poses`, exact ranges) and
compares the range it expects, ``z*``, with the one observed, ``z``:

    pz = z_hit * exp(-(z - z*)**2 / (2 sigma_hit**2))
       + z_short * lambda_short * exp(-lambda_short * z)   (z < z* only)
       + z_max                                              (z = range_max)
       + z_rand / range_max                                 (z < range_max)

combined as AMCL does, ``p = 1 + sum_j pz_j**3``. Beams are subsampled to
``max_beams`` evenly spaced ones; a reading at or below ``range_min`` counts
as ``range_max`` (as AMCL's laser handling does), NaN is skipped. It costs a
raycast per beam (about 100 ns on an office map) where the field costs a
table load, and it is here mostly so that toponav can be compared with
implementations that only offer it (``toponav bench perf``), and for maps
where the field's "nearest obstacle anywhere" is too lenient.

``MCLConfig(sensor_model="beam")`` selects it; the beam-specific weights are
:class:`BeamModelConfig`'s (Nav2 defaults).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numba
import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.types import LaserScan
from toponav.localization.sensor_models import SENSOR_MODELS, scan_endpoints_base, subsample_beams
from toponav.maps.distance import LikelihoodField
from toponav.maps.grid import OccupancyGrid
from toponav.maps.raycast import Raycaster

if TYPE_CHECKING:
    from toponav.localization.mcl import MCLConfig


@dataclass(frozen=True)
class BeamModelConfig:
    """Parameters of the beam model (Nav2 AMCL defaults).

    Parameters
    ----------
    max_beams
        Beams used per scan.
    z_hit, z_short, z_max, z_rand
        Mixture weights of the hit, short, max-range and random terms.
    sigma_hit
        Standard deviation [m] of the hit term.
    lambda_short
        Rate [1/m] of the short term's exponential.
    """

    max_beams: int = 60
    z_hit: float = 0.5
    z_short: float = 0.05
    z_max: float = 0.05
    z_rand: float = 0.5
    sigma_hit: float = 0.2
    lambda_short: float = 0.1

    def __post_init__(self) -> None:
        if int(self.max_beams) != self.max_beams or self.max_beams < 1:
            raise ConfigError(f"max_beams must be an integer >= 1, got {self.max_beams!r}")
        for name in ("z_hit", "z_short", "z_max", "z_rand"):
            v = getattr(self, name)
            if not (v >= 0.0 and math.isfinite(v)):
                raise ConfigError(f"{name} must be a non-negative number, got {v!r}")
        for name in ("sigma_hit", "lambda_short"):
            v = getattr(self, name)
            if not (v > 0.0 and math.isfinite(v)):
                raise ConfigError(f"{name} must be a positive number, got {v!r}")


@numba.njit(cache=True, nogil=True)
def _beam_scores(expected, observed, range_max, z_hit, z_short, z_max, z_rand, sigma_hit, lam, out):
    n, m = expected.shape
    k_hit = -1.0 / (2.0 * sigma_hit * sigma_hit)
    for i in range(n):
        p = 1.0
        for j in range(m):
            z_obs = observed[j]
            z = z_obs - expected[i, j]
            pz = z_hit * math.exp(z * z * k_hit)
            if z < 0.0:
                pz += z_short * lam * math.exp(-lam * z_obs)
            if z_obs >= range_max:
                pz += z_max
            else:
                pz += z_rand / range_max
            p += pz * pz * pz
        out[i] = p
    return out


@SENSOR_MODELS.register("beam")
class BeamModel:
    """Nav2 AMCL's beam model on a fixed map (see the module docstring).

    Parameters
    ----------
    raycaster
        Casts the expected ranges (its mask: the cells that stop a beam).
    config
        Model parameters.
    """

    needs_grid = True
    """:class:`~toponav.localization.mcl.MonteCarloLocalizer` passes its grid to :meth:`from_mcl`."""

    def __init__(self, raycaster: Raycaster, config: BeamModelConfig | None = None) -> None:
        self.raycaster = raycaster
        self.config = BeamModelConfig() if config is None else config

    @classmethod
    def from_mcl(cls, field: LikelihoodField, mcl: MCLConfig, grid: OccupancyGrid | None = None) -> BeamModel:
        """The model an :class:`~toponav.localization.mcl.MCLConfig` names, on ``grid``."""
        if grid is None:
            raise ConfigError("the beam model needs the map grid (it casts rays into it)")
        cfg = BeamModelConfig(max_beams=mcl.max_beams, z_hit=mcl.z_hit, z_rand=mcl.z_rand, sigma_hit=mcl.sigma_hit)
        return cls(Raycaster(grid), cfg)

    def endpoints(self, scan: LaserScan) -> np.ndarray:
        """End points ``(M, 2)`` [m] in ``base_link`` of the subsampled beams inside the range limits."""
        return scan_endpoints_base(scan, self.config.max_beams)

    def beams(self, scan: LaserScan) -> tuple[np.ndarray, np.ndarray]:
        """``(angles, observed)``: the subsampled beams the model weighs (NaN dropped, ``<= range_min``
        and beyond ``range_max`` read as ``range_max``)."""
        r = np.asarray(scan.ranges, dtype=np.float64)
        a = np.asarray(scan.angles, dtype=np.float64)
        if r.shape != a.shape or r.ndim != 1:
            raise ValueError(f"scan ranges {r.shape} and angles {a.shape} must be equal (N,) arrays")
        idx = subsample_beams(r.size, int(self.config.max_beams))
        r, a = r[idx], a[idx]
        keep = ~np.isnan(r)
        r = np.where((r <= scan.range_min) | (r > scan.range_max), scan.range_max, r)[keep]
        return np.ascontiguousarray(a[keep]), np.ascontiguousarray(r)

    def score(
        self,
        particles,
        scan: LaserScan,
        endpoints_base: np.ndarray | None = None,
        out: np.ndarray | None = None,
        parallel: bool | None = None,
    ) -> np.ndarray:
        """AMCL score ``p = 1 + sum_j pz_j**3`` of each particle ``(N, 3)`` (``T_map_base``).

        ``endpoints_base`` is accepted for the sensor-model interface and unused (the model
        casts the beams itself); ``parallel`` too (the raycaster threads from 4096 rays on).
        """
        p = np.ascontiguousarray(particles, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3:
            raise ValueError(f"particles must be (N, 3), got shape {p.shape}")
        rmax = float(scan.range_max)
        if not (rmax > 0.0 and math.isfinite(rmax)):
            raise ConfigError(f"scan range_max must be a positive number, got {scan.range_max!r}")
        angles, observed = self.beams(scan)
        if out is None:
            out = np.empty(p.shape[0], dtype=np.float64)
        if angles.size == 0:
            out[:] = 1.0
            return out
        expected = self.raycaster.cast_poses(p, angles, rmax, scan.T_base_laser)
        c = self.config
        return _beam_scores(
            expected, observed, rmax, c.z_hit, c.z_short, c.z_max, c.z_rand, c.sigma_hit, c.lambda_short, out
        )
