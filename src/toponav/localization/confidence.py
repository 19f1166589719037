"""Whether a localizer knows where it is: ``tracking``, ``uncertain`` or ``lost``.

A filter's estimate alone cannot say whether it is right; a robot that acts
on a wrong pose drives into walls. Every localizer therefore reports one of
three states, from evidence it has anyway:

- the **scan fit**: the share of the scan's end points that land within
  ``fit_tolerance`` of an occupied cell of the map (or of unknown space, which
  cannot contradict a beam), seen from the estimate (a right pose explains
  most beams; a wrong one few, whatever its weight);
- the **spread** of the belief: the major positional standard deviation
  [m] of the dominant particle cluster, and the share of the weight it
  holds;
- for a filter with augmented-MCL recovery, the short- and long-term
  averages of the measurement likelihood (``w_fast / w_slow``): a sudden
  drop says the scans stopped agreeing with the belief.

:class:`ConfidenceMonitor` turns these into a state with a short memory
(the median fit over the last ``window`` updates), so that one scan of a
crowd or of furniture the map lacks does not declare the robot lost, and a
kidnapped robot is declared lost within a few updates; a single scan whose
fit is below ``fit_lost`` already makes a tracking filter ``uncertain``. The same states serve
MCL, the scale MCL and the topometric hybrid state.
"""

from __future__ import annotations

import enum
from collections import deque
from dataclasses import dataclass

import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.se2 import transform_points
from toponav.maps.distance import LikelihoodField


class LocalizerState(enum.StrEnum):
    """The localizer's own verdict on its estimate."""

    TRACKING = "tracking"
    UNCERTAIN = "uncertain"
    LOST = "lost"


@dataclass(frozen=True)
class ConfidenceConfig:
    """Thresholds of :class:`ConfidenceMonitor`.

    Parameters
    ----------
    fit_tolerance
        Distance [m] from an occupied cell within which a beam end point counts as explained.
    window
        Number of recent measurement updates whose median fit is judged.
    fit_tracking
        Median fit at or above which (with a tight belief) the state is ``tracking``.
    fit_lost
        Median fit below which the state is ``lost``, however tight the belief.
    spread_tracking
        Largest major positional standard deviation [m] of the cluster for ``tracking``.
    spread_lost
        Major positional standard deviation [m] above which the state is ``lost``.
    min_weight
        Smallest share of the weight the dominant cluster must hold for ``tracking``.
    likelihood_drop
        ``w_fast / w_slow`` below which (when the filter tracks both) the state is
        at best ``uncertain``.
    """

    fit_tolerance: float = 0.2
    window: int = 5
    fit_tracking: float = 0.5
    fit_lost: float = 0.25
    spread_tracking: float = 0.5
    spread_lost: float = 2.0
    min_weight: float = 0.5
    likelihood_drop: float = 0.5

    def __post_init__(self) -> None:
        if not (isinstance(self.window, int) and self.window >= 1):
            raise ConfigError(f"confidence.window must be an integer >= 1, got {self.window!r}")
        for name in ("fit_tolerance", "spread_tracking", "spread_lost"):
            v = getattr(self, name)
            if not (v > 0 and np.isfinite(v)):
                raise ConfigError(f"confidence.{name} must be positive, got {v!r}")
        if not 0.0 <= self.fit_lost <= self.fit_tracking <= 1.0:
            raise ConfigError(
                f"confidence needs 0 <= fit_lost <= fit_tracking <= 1, got {self.fit_lost!r}, {self.fit_tracking!r}"
            )
        if not self.spread_tracking <= self.spread_lost:
            raise ConfigError("confidence.spread_tracking must not exceed spread_lost")
        for name in ("min_weight", "likelihood_drop"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ConfigError(f"confidence.{name} must be in [0, 1], got {v!r}")


def scan_fit(field: LikelihoodField, pose, endpoints_base, tolerance: float) -> float:
    """Share ``[0, 1]`` of end points ``(M, 2)`` [m] in ``base_link`` within ``tolerance`` [m]
    of an occupied cell, seen from ``pose`` ``(3,)`` ``T_map_base``; NaN without end points."""
    e = np.asarray(endpoints_base, dtype=np.float64).reshape(-1, 2)
    if e.shape[0] == 0:
        return float("nan")
    pts = transform_points(np.asarray(pose, dtype=np.float64), e)
    d = field.distance_at(pts)
    return float(np.count_nonzero(d <= tolerance) / e.shape[0])


class ConfidenceMonitor:
    """The state of one localizer from its recent evidence (see the module docstring)."""

    def __init__(self, config: ConfidenceConfig | None = None) -> None:
        self.config = config or ConfidenceConfig()
        self._fits: deque[float] = deque(maxlen=self.config.window)
        self.state = LocalizerState.UNCERTAIN
        self.fit = float("nan")
        self.spread = float("inf")

    def reset(self) -> None:
        """Forget the evidence (after a re-initialisation): the state is ``uncertain``."""
        self._fits.clear()
        self.state = LocalizerState.UNCERTAIN
        self.fit = float("nan")
        self.spread = float("inf")

    def median_fit(self) -> float:
        """Median scan fit over the window; NaN before any."""
        if not self._fits:
            return float("nan")
        f = sorted(self._fits)
        m = len(f) // 2
        return f[m] if len(f) % 2 else 0.5 * (f[m - 1] + f[m])

    def update(
        self, fit: float, spread: float, weight: float = 1.0, likelihood_ratio: float | None = None
    ) -> LocalizerState:
        """Feed one measurement update's evidence and return the new state.

        Parameters
        ----------
        fit
            Scan fit at the estimate (NaN: no usable beam; keeps the last fits).
        spread
            Major positional standard deviation [m] of the belief.
        weight
            Share of the weight held by the dominant cluster.
        likelihood_ratio
            ``w_fast / w_slow`` of augmented MCL, or None when the filter keeps none.
        """
        cfg = self.config
        if np.isfinite(fit):
            self._fits.append(float(fit))
        self.fit = float(fit)
        self.spread = float(spread)
        med = self.median_fit()
        if not np.isfinite(med):
            self.state = LocalizerState.UNCERTAIN
        elif med < cfg.fit_lost or spread > cfg.spread_lost:
            self.state = LocalizerState.LOST
        elif (
            med >= cfg.fit_tracking
            and not fit < cfg.fit_lost  # a scan that fits nowhere near: at best unsure (a kidnap shows here first)
            and spread <= cfg.spread_tracking
            and weight >= cfg.min_weight
            and (likelihood_ratio is None or likelihood_ratio >= cfg.likelihood_drop)
        ):
            self.state = LocalizerState.TRACKING
        else:
            self.state = LocalizerState.UNCERTAIN
        return self.state
