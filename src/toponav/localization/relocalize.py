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

With a :class:`~toponav.localization.global_match.GlobalMatcher` (the
default, ``global_match=True``), finding the robot does not rest on the filter
alone: the scans are kept as keyframes whenever the odometry has moved
(:class:`~toponav.localization.global_match.KeyframeEvidence`), and while the
robot is not localized every new keyframe's stacked cloud is matched over the
whole map. A **unique** match (the best pose beats the best one elsewhere by
``min_margin`` nats) re-seeds the filter there and makes it localized; the
filter's own convergence no longer does, because a filter settles on a
look-alike as readily as on the right place and then fits it just as well.
A loss matches at once. The re-seeds above still run, so that the filter
keeps a belief (and the robot an estimate) while the matcher waits for a
distinctive view. :attr:`Relocalizer.state` is never ``tracking`` while not
localized.

Every decision is logged in :attr:`Relocalizer.events` with its time. The
class is deterministic: all randomness is the filter's generator.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.se2 import near
from toponav.core.types import LaserScan
from toponav.localization.confidence import LocalizerState
from toponav.localization.global_match import GlobalMatch, GlobalMatcher, KeyframeEvidence, MatchConfirmation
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
    global_match
        Find the robot by global scan matching (see the module docstring).
    match_keyframes
        Keyframes stacked into the matched cloud.
    match_min_keyframes
        Keyframes needed before a match is tried.
    match_confirmations
        Consecutive unique matches that must agree (carried along by the odometry, within
        0.5 m and 0.3 rad) before the robot counts as found: one view can look unique by
        accident, a stretch of driving rarely does.
    match_std
        ``(x, y, theta)`` standard deviation [m, m, rad] of the re-seed at a unique match.
    doubt_keyframes, doubt_fit
        While localized, at every new keyframe the last ``doubt_keyframes`` keyframes, stacked by
        the odometry alone, are laid at the estimate: when less than ``doubt_fit`` of their points
        lie near a wall, the estimate explains the scan but not the way there (a belief carried
        to a look-alike place), the state is ``uncertain`` and the keyframes are matched over the
        map until a unique match settles it.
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
    global_match: bool = True
    match_keyframes: int = 24
    match_min_keyframes: int = 2
    match_confirmations: int = 2
    match_std: tuple[float, float, float] = (0.1, 0.1, 0.03)
    doubt_keyframes: int = 6
    doubt_fit: float = 0.5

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
        if not 0.0 <= self.doubt_fit <= 1.0:
            raise ConfigError(f"doubt_fit must be in [0, 1], got {self.doubt_fit!r}")
        for name in ("match_keyframes", "match_min_keyframes", "match_confirmations", "doubt_keyframes"):
            v = getattr(self, name)
            if not (isinstance(v, (int, np.integer)) and v >= 1):
                raise ConfigError(f"{name} must be an integer >= 1, got {v!r}")
        if self.match_min_keyframes > self.match_keyframes:
            raise ConfigError("match_min_keyframes must not exceed match_keyframes")
        mstd = tuple(float(v) for v in self.match_std)
        if len(mstd) != 3 or not all(v > 0.0 and np.isfinite(v) for v in mstd):
            raise ConfigError(f"match_std must be three positive numbers, got {self.match_std!r}")
        object.__setattr__(self, "match_std", mstd)


class RelocEvent(NamedTuple):
    """One decision of :class:`Relocalizer`: ``kind`` is ``global_start``, ``pose_start``,
    ``localized``, ``matched`` (localized by a unique global match), ``doubt`` (the keyframes do not
    fit the estimate), ``lost``, ``reseed_local``
    or ``reseed_global``."""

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
    matcher
        The global matcher of the filter's map (built when ``config.global_match`` and none is
        given; pass one to share it between runs on the same map).
    """

    def __init__(
        self, mcl: MonteCarloLocalizer, config: RelocalizeConfig | None = None, matcher: GlobalMatcher | None = None
    ) -> None:
        if not isinstance(mcl, MonteCarloLocalizer):
            raise ConfigError(f"mcl must be a MonteCarloLocalizer, got {type(mcl).__name__}")
        self.mcl = mcl
        self.config = config or RelocalizeConfig()
        if matcher is None and self.config.global_match:
            matcher = GlobalMatcher(mcl.grid)
        self.matcher = matcher if self.config.global_match else None
        self.evidence = KeyframeEvidence(size=self.config.match_keyframes)
        self.last_match: GlobalMatch | None = None
        self._odom: np.ndarray | None = None
        self._confirm = MatchConfirmation()
        self.doubt = False
        self.cloud_fit = float("nan")
        self.n_matches = 0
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
        self.doubt = False
        self._global_reseed = global_
        self._reseed_t = float(t)
        self._lost_run = self._converged_run = self._settled_run = self._doubt_run = 0

    # -- filtering ------------------------------------------------------------------------
    @property
    def state(self) -> LocalizerState:
        """The filter's verdict (``tracking`` / ``uncertain`` / ``lost``), at best ``uncertain``
        while not localized."""
        st = self.mcl.state
        if (not self.localized or self.doubt) and st is LocalizerState.TRACKING:
            return LocalizerState.UNCERTAIN
        return st

    def estimate(self) -> np.ndarray:
        return self.mcl.estimate()

    def update(self, t: float, odom, scan: LaserScan | None) -> bool:
        """Feed the filter one odometry pose and scan, then apply the policy; True when it weighed the scan."""
        updated = self.mcl.update(odom, scan)
        keyframe = self.observe(odom, scan)
        if updated or keyframe:
            self.judge(float(t), updated=updated, keyframe=keyframe)
        return updated

    def observe(self, odom, scan: LaserScan | None) -> bool:
        """Offer a scan to the matcher's keyframes (:meth:`update` does it; a caller that runs the
        filter itself calls this with every scan); True when it became a keyframe."""
        if self.matcher is None or scan is None:
            return False
        self._odom = np.asarray(odom, dtype=np.float64).reshape(3).copy()
        return self.evidence.add(self._odom, scan)

    def try_match(self, t: float) -> bool:
        """Match the keyframes' cloud over the whole map now; on a unique match re-seed the filter
        there and count as localized. True when that happened."""
        cfg = self.config
        if self.matcher is None or len(self.evidence) < cfg.match_min_keyframes or self._odom is None:
            return False
        m = self.matcher.match(self.evidence.cloud(self._odom))
        self.last_match = m
        self.n_matches += 1
        if not m.unique or m.pose is None:
            self._confirm.reset()
            return False
        if self._confirm.add(m.pose, self._odom) < cfg.match_confirmations:
            return False
        self._confirm.reset()
        self.mcl.init_pose(m.pose, np.asarray(cfg.match_std), cfg.tracking_particles)
        self._begin(t, global_=False)
        self._reseed_t = None
        self.localized = True
        self.events.append(RelocEvent(t, "matched"))
        return True

    def reseed(self, t: float, *, global_: bool = False) -> None:
        """Re-localize now (a caller that has its own reason to doubt the estimate: a robot that
        cannot move, a plan into a wall): a local re-seed, or a global one (also when the last
        re-seed was less than ``2 * reseed_timeout_s`` ago)."""
        self._reseed(float(t), global_=global_)

    def _check_doubt(self, t: float) -> bool:
        """At a keyframe while localized: test the estimate against the recent keyframes (see
        ``doubt_fit``); while in doubt, match over the map. True when a match re-seeded the filter."""
        cfg = self.config
        assert self.matcher is not None and self._odom is not None
        cloud = self.evidence.cloud(self._odom, last=cfg.doubt_keyframes, placed=False)
        self.cloud_fit = self.matcher.fit(self.mcl.estimate(), self.matcher.thin(cloud))
        if len(self.evidence) >= cfg.match_min_keyframes and self.cloud_fit < cfg.doubt_fit:
            if not self.doubt:
                self.events.append(RelocEvent(t, "doubt"))
            self.doubt = True
        if not self.doubt:
            return False
        if self.try_match(t):
            return True
        m = self.last_match
        if m is not None and m.unique and self._match_agrees():
            self.doubt = False  # the map's one best place is where the filter is
        return False

    def _match_agrees(self) -> bool:
        """Whether the last match's best pose is where the filter's estimate is (0.5 m, 0.3 rad)."""
        m = self.last_match
        return m is not None and m.pose is not None and near(m.pose, self.mcl.estimate(), 0.5, 0.3)

    def judge(self, t: float, *, updated: bool = True, keyframe: bool = False) -> None:
        """Apply the policy after the filter's last measurement update (``updated``) and/or a new
        keyframe (:meth:`update` does it; a caller that runs the filter itself calls
        :meth:`observe` with every scan and this after each update or keyframe)."""
        mcl, cfg = self.mcl, self.config
        state = mcl.state
        if self.localized:
            if keyframe and self.matcher is not None and self._check_doubt(t):
                return
            if not updated:
                return
            self._lost_run = self._lost_run + 1 if state is LocalizerState.LOST else 0
            self._doubt_run = self._doubt_run + 1 if state is not LocalizerState.TRACKING else 0
            if self._lost_run >= cfg.lost_updates or 0 < cfg.doubt_updates <= self._doubt_run:
                self.events.append(RelocEvent(t, "lost"))
                if self.try_match(t):
                    return
                if self._match_agrees():
                    # The best place on the map is where the filter is, only not by enough to be
                    # sure: keep the belief and say so; a later keyframe decides.
                    self.localized = False
                    self._lost_run = self._doubt_run = 0
                    self._reseed_t = None
                    return
                self._reseed(t, global_=False)
            return
        if self.matcher is not None:
            if keyframe and self.try_match(t):
                return
            if updated and self._reseed_t is not None and not self._global_reseed:
                if t - self._reseed_t > cfg.reseed_timeout_s:
                    self._reseed(t, global_=True)
            return
        if not updated:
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
