"""Notice that the filter is lost, re-seed it, and notice when it has found the robot again.

:class:`Relocalizer` wraps a :class:`~toponav.localization.mcl.MonteCarloLocalizer`
and holds the policy that :class:`toponav.navigation.metric.MetricNavigator`
follows (``_judge_localization`` / ``_start_reseed``), without the robot:

- **localized**: after a start or a re-seed, the filter counts as having found
  the robot once it reports ``converged()`` with the state ``tracking`` on
  ``found_updates`` consecutive measurement updates, or ``converged()`` and
  not ``lost`` on ``settled_factor`` times as many (in clutter the map lacks
  the fit may never reach ``tracking``). The particle count then drops back
  to ``tracking_particles``.
- **lost**: while localized, ``lost_updates`` consecutive updates in which the
  state is ``lost`` start a re-localization: a **local re-seed** of
  ``reseed_particles`` around the last estimate (``reseed_std``, free cells
  only) with ``reseed_global_share`` of them over the whole free space (a
  robot that was carried may be anywhere).
- **global re-seed** (``global_particles`` uniformly over the free space) when
  the filter is lost again within ``2 * reseed_timeout_s`` of the last
  re-seed (that one settled on a look-alike nearby), or when a local re-seed
  has not found the robot within ``reseed_timeout_s``.

Every decision is logged in :attr:`Relocalizer.events` with its time. The
class is deterministic: all randomness is the filter's generator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.types import LaserScan
from toponav.localization.confidence import LocalizerState
from toponav.localization.mcl import MonteCarloLocalizer


@dataclass(frozen=True)
class RelocalizeConfig:
    """The re-localization policy of :class:`Relocalizer` (defaults: the metric navigator's).

    Parameters
    ----------
    lost_updates
        Consecutive ``lost`` updates, while localized, that start a re-seed.
    found_updates
        Consecutive updates with ``converged()`` and ``tracking`` that make the filter localized.
    settled_factor
        ``found_updates * settled_factor`` consecutive updates with ``converged()`` and not
        ``lost`` make it localized too.
    reseed_std
        ``(x, y, theta)`` standard deviation [m, m, rad] of a local re-seed around the last estimate.
    reseed_particles
        Particles of a local re-seed.
    reseed_global_share
        Share of a local re-seed's particles spread over the whole free space.
    reseed_timeout_s
        A local re-seed that has not found the robot within this [s] becomes global; a loss
        within twice this of the last re-seed re-seeds globally at once.
    global_particles
        Particles of a global start or re-seed.
    tracking_particles
        Particles once localized.
    doubt_updates
        When >= 1, that many consecutive updates without ``tracking`` (``uncertain`` or ``lost``)
        while localized count as lost too; 0 (the navigator's policy): only ``lost`` does. On
        cluttered maps a belief carried off re-settles on a look-alike before its fit falls to
        ``lost``.
    """

    lost_updates: int = 3
    found_updates: int = 5
    settled_factor: int = 4
    reseed_std: tuple[float, float, float] = (1.5, 1.5, 0.6)
    reseed_particles: int = 10000
    reseed_global_share: float = 0.3
    reseed_timeout_s: float = 25.0
    global_particles: int = 20000
    tracking_particles: int = 2000
    doubt_updates: int = 0

    def __post_init__(self) -> None:
        for name in (
            "lost_updates",
            "found_updates",
            "settled_factor",
            "reseed_particles",
            "global_particles",
            "tracking_particles",
        ):
            v = getattr(self, name)
            if not (isinstance(v, (int, np.integer)) and v >= 1):
                raise ConfigError(f"{name} must be an integer >= 1, got {v!r}")
        std = tuple(float(v) for v in self.reseed_std)
        if len(std) != 3 or not all(v > 0.0 and np.isfinite(v) for v in std):
            raise ConfigError(f"reseed_std must be three positive numbers, got {self.reseed_std!r}")
        object.__setattr__(self, "reseed_std", std)
        if not 0.0 <= self.reseed_global_share <= 1.0:
            raise ConfigError(f"reseed_global_share must be in [0, 1], got {self.reseed_global_share!r}")
        if not (self.reseed_timeout_s > 0.0 and np.isfinite(self.reseed_timeout_s)):
            raise ConfigError(f"reseed_timeout_s must be positive, got {self.reseed_timeout_s!r}")
        if not (isinstance(self.doubt_updates, (int, np.integer)) and self.doubt_updates >= 0):
            raise ConfigError(f"doubt_updates must be an integer >= 0, got {self.doubt_updates!r}")


class RelocEvent(NamedTuple):
    """One decision of :class:`Relocalizer`: ``kind`` is ``global_start``, ``pose_start``,
    ``localized``, ``lost``, ``reseed_local`` or ``reseed_global``."""

    t: float
    kind: str


class Relocalizer:
    """A Monte Carlo localizer with the lost -> re-seed -> found policy (see the module docstring).

    Parameters
    ----------
    mcl
        The filter; its configured particle count is not used (the policy sets the counts).
    config
        The policy.
    """

    def __init__(self, mcl: MonteCarloLocalizer, config: RelocalizeConfig | None = None) -> None:
        if not isinstance(mcl, MonteCarloLocalizer):
            raise ConfigError(f"mcl must be a MonteCarloLocalizer, got {type(mcl).__name__}")
        self.mcl = mcl
        self.config = config or RelocalizeConfig()
        self.events: list[RelocEvent] = []
        self.localized = False
        self._lost_run = 0
        self._doubt_run = 0
        self._converged_run = 0
        self._settled_run = 0
        self._reseed_t: float | None = None
        self._global_reseed = False

    # -- starts ---------------------------------------------------------------------------
    def start_global(self, t: float) -> None:
        """No pose: spread ``global_particles`` over the free space."""
        self.mcl.init_global(self.config.global_particles)
        self._begin(t, global_=True)
        self._reseed_t = None  # a start is no re-seed: the first loss re-seeds locally
        self.events.append(RelocEvent(float(t), "global_start"))

    def start_at(self, t: float, pose, std) -> None:
        """A known pose: ``tracking_particles`` around it; the filter counts as localized."""
        self.mcl.init_pose(
            np.asarray(pose, dtype=np.float64), np.asarray(std, dtype=np.float64), self.config.tracking_particles
        )
        self._begin(t, global_=False)
        self._reseed_t = None
        self.localized = True
        self.events.append(RelocEvent(float(t), "pose_start"))

    def _begin(self, t: float, *, global_: bool) -> None:
        self.localized = False
        self._global_reseed = global_
        self._reseed_t = float(t)
        self._lost_run = self._converged_run = self._settled_run = self._doubt_run = 0

    # -- filtering ------------------------------------------------------------------------
    @property
    def state(self) -> LocalizerState:
        """The filter's own verdict (``tracking`` / ``uncertain`` / ``lost``)."""
        return self.mcl.state

    def estimate(self) -> np.ndarray:
        return self.mcl.estimate()

    def update(self, t: float, odom, scan: LaserScan | None) -> bool:
        """Feed the filter one odometry pose and scan, then apply the policy; True when it weighed the scan."""
        updated = self.mcl.update(odom, scan)
        if updated:
            self.judge(float(t))
        return updated

    def reseed(self, t: float, *, global_: bool = False) -> None:
        """Re-localize now (a caller that has its own reason to doubt the estimate: a robot that
        cannot move, a plan into a wall): a local re-seed, or a global one (also when the last
        re-seed was less than ``2 * reseed_timeout_s`` ago)."""
        self._reseed(float(t), global_=global_)

    def judge(self, t: float) -> None:
        """Apply the policy to the filter's last measurement update (:meth:`update` does it; a
        caller that runs the filter itself calls this after each update that weighed a scan)."""
        mcl, cfg = self.mcl, self.config
        state = mcl.state
        if self.localized:
            self._lost_run = self._lost_run + 1 if state is LocalizerState.LOST else 0
            self._doubt_run = self._doubt_run + 1 if state is not LocalizerState.TRACKING else 0
            if self._lost_run >= cfg.lost_updates or 0 < cfg.doubt_updates <= self._doubt_run:
                self.events.append(RelocEvent(t, "lost"))
                self._reseed(t, global_=False)
            return
        converged = mcl.converged()
        self._converged_run = self._converged_run + 1 if converged and state is LocalizerState.TRACKING else 0
        self._settled_run = self._settled_run + 1 if converged and state is not LocalizerState.LOST else 0
        if self._converged_run >= cfg.found_updates or self._settled_run >= cfg.settled_factor * cfg.found_updates:
            self.localized = True
            self._lost_run = self._doubt_run = 0
            if mcl.n_particles != cfg.tracking_particles:
                mcl.resize(cfg.tracking_particles)
            self.events.append(RelocEvent(t, "localized"))
        elif self._reseed_t is not None and not self._global_reseed and t - self._reseed_t > cfg.reseed_timeout_s:
            self._reseed(t, global_=True)

    def _reseed(self, t: float, *, global_: bool) -> None:
        cfg = self.config
        if self._reseed_t is not None and t - self._reseed_t < 2.0 * cfg.reseed_timeout_s:
            global_ = True  # lost again soon after a re-seed: that one settled on a look-alike nearby
        if global_:
            self.mcl.init_global(cfg.global_particles)
        else:
            self.mcl.init_pose(
                self.mcl.estimate(),
                np.asarray(cfg.reseed_std),
                cfg.reseed_particles,
                free_only=True,
                global_share=cfg.reseed_global_share,
            )
        self._begin(t, global_=global_)
        self.events.append(RelocEvent(t, "reseed_global" if global_ else "reseed_local"))
