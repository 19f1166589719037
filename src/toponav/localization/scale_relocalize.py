"""Find the robot again on a sketch: global scan matching over a lattice of scales.

A sketch filter (:class:`~toponav.localization.scale_mcl.ScaleMCL`) that has
settled on the wrong corridor, or whose task just failed, explains its scans
well enough at the wrong place to stay there: its own fit cannot tell. The
metric navigators solve this with
:class:`~toponav.localization.relocalize.Relocalizer`, which matches a stack
of recent scans over the whole map (:class:`~toponav.localization.global_match.GlobalMatcher`).
On a sketch the scans are in true metres and the drawing in sketch metres, so
the stacked cloud is matched once per scale of a small lattice around the
drawing's overall scale (the mean log of the filter's initial and virtual
scale measurements, :class:`~toponav.localization.scale_mcl.ScaleMemory`) and
the best pose over every scale wins (:func:`match_scaled`). It is **unique**
when it beats the best pose elsewhere, at any scale, by ``min_margin`` nats.

:class:`ScaleRelocalizer` holds the policy, without the robot:

- the navigator calls :meth:`ScaleRelocalizer.observe` with every scan
  (keyframes whenever the odometry moved, :class:`~toponav.localization.global_match.KeyframeEvidence`)
  and :meth:`ScaleRelocalizer.doubt` when it has a reason to doubt the
  estimate: a task that failed, a route that cannot be planned from the
  estimate; the relocalizer doubts it too after ``lost_updates`` consecutive
  ``lost`` verdicts of the filter (:meth:`ScaleRelocalizer.judge`), and at a
  keyframe (:meth:`ScaleRelocalizer.check`) when the last ``doubt_keyframes``
  keyframes, stacked by the odometry and laid at the estimate with its
  scales, fit the drawing worse than ``doubt_fit`` (a filter carried to the
  wrong place bends its scales until the current scan fits, but the way
  there does not), or when an estimated scale strays more than a factor
  ``scale_doubt`` from the drawing's overall scale;
- while in doubt, every new keyframe's cloud is matched (:meth:`ScaleRelocalizer.step`).
  A unique match that agrees with the filter's estimate (``agree_xy``,
  ``agree_theta``) ends the doubt: the filter was right. ``confirmations``
  consecutive unique matches elsewhere that agree with each other (carried
  along by the odometry) re-seed the filter there, with scales from eq. 8 of
  the scan at that pose (the lattice's scale on an axis eq. 8 cannot measure);
- after ``max_tries`` keyframes without either, the doubt ends and the filter
  keeps its belief (``gave_up``).

Every decision is logged in :attr:`ScaleRelocalizer.events` with its time.
The class is deterministic: all randomness is the filter's generator.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.se2 import near
from toponav.core.types import LaserScan
from toponav.localization.confidence import LocalizerState
from toponav.localization.global_match import GlobalMatchConfig, GlobalMatcher, KeyframeEvidence, MatchConfirmation
from toponav.localization.scale_mcl import ScaleMCL, scale_scan

#: The matcher's settings on a drawing: a drawn wall is a stroke that stands for the wall only
#: roughly (its place is off by the drawing's local errors, furniture is left out), so the fit
#: is judged with a wider tolerance and a lower share than on a SLAM map, and scores differ
#: less between places: a margin of 3 nats (20 : 1), confirmed by a second match, makes a
#: match unique.
SKETCH_MATCH = GlobalMatchConfig(sigma=0.2, fit_tolerance=0.3, min_fit=0.5, min_margin=3.0)


@dataclass(frozen=True)
class ScaledMatch:
    """Outcome of :func:`match_scaled`.

    Attributes
    ----------
    pose
        ``(3,)`` best ``T_map_base`` on the drawing, or None when nothing matched.
    scale
        The lattice scale [sketch m per true m] of that pose.
    score, fit
        Its score [nats] and the share of its points near a drawn wall.
    margin
        ``score`` minus the best score at least ``exclusion_xy`` / ``exclusion_theta``
        away, over every scale [nats].
    unique
        ``margin >= min_margin`` and ``fit >= min_fit`` (the matcher's settings).
    """

    pose: np.ndarray | None
    scale: float
    score: float
    fit: float
    margin: float
    unique: bool


def match_scaled(matcher: GlobalMatcher, cloud_base, scales) -> ScaledMatch:
    """Match a metric cloud ``(M, 2)`` over a drawing once per isotropic scale of ``scales``.

    The cloud, in true metres in the robot's frame, is scaled by each ``s`` and matched over
    the whole drawing; the best pose over every scale wins, and its margin is taken against
    the best pose elsewhere at any scale (the same place at a neighbouring scale is no rival).

    Examples
    --------
    A room drawn 1.25 times too large, seen from its corner region:

    >>> import numpy as np
    >>> from toponav.maps.grid import OccupancyGrid
    >>> room = np.zeros((100, 140), dtype=bool); room[[0, -1], :] = True; room[:, [0, -1]] = True
    >>> room[40:100, 70] = True  # a wall halfway, from the top
    >>> sketch = OccupancyGrid.from_masks(room, 0.05)  # 7 x 5 m on the drawing
    >>> m = GlobalMatcher(sketch)
    >>> wall = np.linspace(-1.0, 1.0, 41)
    >>> cloud = np.concatenate([np.c_[np.full(41, -1.2), wall], np.c_[wall, np.full(41, -1.2)],
    ...                         np.c_[np.full(41, 1.6), wall + 1.0]])  # true metres
    >>> out = match_scaled(m, cloud, [0.8, 1.0, 1.25])
    >>> out.scale
    1.25
    """
    cfg = matcher.config
    found = []
    for s in scales:
        s = float(s)
        if not (s > 0.0 and math.isfinite(s)):
            raise ConfigError(f"match scales must be positive numbers, got {s!r}")
        m = matcher.match(np.asarray(cloud_base, dtype=np.float64) * s)
        if m.pose is not None:
            found.append((s, m))
    if not found:
        return ScaledMatch(None, float("nan"), 0.0, 0.0, 0.0, False)
    s_best, best = max(found, key=lambda sm: sm[1].score)
    rival = best.second_score
    for _, m in found:
        for pose, score in ((m.pose, m.score), (m.second_pose, m.second_score)):
            if pose is not None and not near(pose, best.pose, cfg.exclusion_xy, cfg.exclusion_theta):
                rival = max(rival, score)
    margin = min(best.score - rival, 2.0 * cfg.min_margin)
    unique = margin >= cfg.min_margin and best.fit >= cfg.min_fit
    return ScaledMatch(best.pose.copy(), s_best, best.score, best.fit, float(margin), bool(unique))


@dataclass(frozen=True)
class ScaleRelocalizeConfig:
    """The policy of :class:`ScaleRelocalizer` (see the module docstring).

    Parameters
    ----------
    scale_factors
        The lattice: these factors times the drawing's overall scale (geometric mean of the
        two axes). Sketches drawn within +-25 % of their own overall scale are covered.
    keyframes
        Keyframes stacked into the matched cloud (a few metres of driving: a drawing's local
        scale changes from one part to the next, so a long stack fits no single scale).
    min_keyframes
        Keyframes needed before a match is tried.
    lost_updates
        Consecutive ``lost`` verdicts of the filter that start a doubt.
    confirmations
        Consecutive unique matches away from the estimate, agreeing with each other when
        carried along by the odometry (0.5 m, 0.3 rad), that re-seed the filter.
    agree_xy, agree_theta
        A unique match this close to the estimate [sketch m, rad] confirms it.
    max_tries
        Matches while in doubt before the filter's belief is kept.
    doubt_keyframes, doubt_fit, doubt_tolerance
        The fit check of :meth:`ScaleRelocalizer.check`: the share of the stacked points of the
        last ``doubt_keyframes`` keyframes within ``doubt_tolerance`` [sketch m] of a drawn wall,
        below which the estimate is doubted.
    scale_doubt
        An estimated scale more than this factor away from the drawing's overall scale (on its
        axis) is doubted.
    match_std
        ``(x, y, theta)`` standard deviation [sketch m, m, rad] of the re-seed.
    scale_std
        Relative spread of the re-seed's scales.
    """

    scale_factors: tuple[float, ...] = (0.8, 0.9, 1.0, 1.12, 1.25)
    keyframes: int = 16
    min_keyframes: int = 2
    lost_updates: int = 3
    confirmations: int = 2
    agree_xy: float = 0.75
    agree_theta: float = 0.3
    max_tries: int = 12
    doubt_keyframes: int = 6
    doubt_fit: float = 0.5
    doubt_tolerance: float = 0.3
    scale_doubt: float = 1.4
    match_std: tuple[float, float, float] = (0.15, 0.15, 0.05)
    scale_std: float = 0.1

    def __post_init__(self) -> None:
        f = tuple(float(v) for v in self.scale_factors)
        if not f or not all(v > 0.0 and math.isfinite(v) for v in f):
            raise ConfigError(f"scale_factors must be positive numbers, got {self.scale_factors!r}")
        object.__setattr__(self, "scale_factors", f)
        for name in ("keyframes", "min_keyframes", "lost_updates", "confirmations", "max_tries", "doubt_keyframes"):
            v = getattr(self, name)
            if not (isinstance(v, int | np.integer) and v >= 1):
                raise ConfigError(f"{name} must be an integer >= 1, got {v!r}")
        if self.min_keyframes > self.keyframes:
            raise ConfigError("min_keyframes must not exceed keyframes")
        if not 0.0 <= self.doubt_fit <= 1.0:
            raise ConfigError(f"doubt_fit must be in [0, 1], got {self.doubt_fit!r}")
        if not (self.scale_doubt > 1.0 and math.isfinite(self.scale_doubt)):
            raise ConfigError(f"scale_doubt must be a factor > 1, got {self.scale_doubt!r}")
        for name in ("agree_xy", "agree_theta", "scale_std", "doubt_tolerance"):
            v = getattr(self, name)
            if not (v >= 0.0 and math.isfinite(v)):
                raise ConfigError(f"{name} must be >= 0, got {v!r}")
        std = tuple(float(v) for v in self.match_std)
        if len(std) != 3 or not all(v > 0.0 and math.isfinite(v) for v in std):
            raise ConfigError(f"match_std must be three positive numbers, got {self.match_std!r}")
        object.__setattr__(self, "match_std", std)


class ScaleRelocEvent(NamedTuple):
    """One decision of :class:`ScaleRelocalizer`: ``kind`` is ``doubt`` (with its ``reason``),
    ``confirmed`` (a unique match where the filter is), ``reseed`` (the filter moved to a unique
    match) or ``gave_up`` (no unique match in ``max_tries``)."""

    t: float
    kind: str
    reason: str = ""


class ScaleRelocalizer:
    """The doubt -> match -> re-seed policy of a sketch filter (see the module docstring).

    Parameters
    ----------
    mcl
        The filter.
    config
        The policy.
    matcher
        The global matcher of the drawing (built with :data:`SKETCH_MATCH` when None; pass one
        to share it between runs on the same drawing).
    """

    def __init__(
        self, mcl: ScaleMCL, config: ScaleRelocalizeConfig | None = None, matcher: GlobalMatcher | None = None
    ) -> None:
        if not isinstance(mcl, ScaleMCL):
            raise ConfigError(f"mcl must be a ScaleMCL, got {type(mcl).__name__}")
        self.mcl = mcl
        self.config = config or ScaleRelocalizeConfig()
        self.matcher = matcher if matcher is not None else GlobalMatcher(mcl.grid, SKETCH_MATCH)
        self.evidence = KeyframeEvidence(size=self.config.keyframes)
        self.events: list[ScaleRelocEvent] = []
        self.last_match: ScaledMatch | None = None
        self.doubting = False
        self.n_matches = 0
        self._tries = 0
        self._lost_run = 0
        self._confirm = MatchConfirmation()
        self._odom: np.ndarray | None = None
        self._scan: LaserScan | None = None
        self.cloud_fit = float("nan")

    # -- input ------------------------------------------------------------------------------
    def observe(self, odom, scan: LaserScan | None) -> bool:
        """Offer the scan taken at odometry pose ``odom``; True when it became a keyframe."""
        if scan is None:
            return False
        self._odom = np.asarray(odom, dtype=np.float64).reshape(3).copy()
        self._scan = scan
        return self.evidence.add(self._odom, scan)

    def judge(self, t: float) -> bool:
        """After a measurement update of the filter: ``lost_updates`` consecutive ``lost``
        verdicts start a doubt; True when one started."""
        self._lost_run = self._lost_run + 1 if self.mcl.state is LocalizerState.LOST else 0
        if self._lost_run >= self.config.lost_updates and not self.doubting:
            self.doubt(t, "lost")
            return True
        return False

    def check(self, t: float) -> bool:
        """At a keyframe while not in doubt: test the estimate against the way there and against
        the drawing's overall scale (see the module docstring); True when a doubt started."""
        cfg = self.config
        if self.doubting or self._odom is None:
            return False
        est = self.mcl.estimate()
        if np.max(np.abs(np.log(est[3:5] / self._overall()))) > math.log(cfg.scale_doubt):
            self.doubt(t, "scale")
            return True
        if len(self.evidence) < cfg.doubt_keyframes:
            return False
        cloud = self.evidence.cloud(self._odom, last=cfg.doubt_keyframes, placed=False)
        pts = scale_scan(cloud, est[:3], float(est[3]), float(est[4]), self.mcl.direction)
        self.cloud_fit = float(np.mean(self.mcl.field.distance_at(pts) <= cfg.doubt_tolerance)) if len(pts) else 1.0
        if self.cloud_fit < cfg.doubt_fit:
            self.doubt(t, "fit")
            return True
        return False

    def doubt(self, t: float, reason: str) -> None:
        """Doubt the estimate from now on (see the module docstring); a no-op while in doubt."""
        if self.doubting:
            return
        self.doubting = True
        self._tries = 0
        self._confirm.reset()
        self.events.append(ScaleRelocEvent(float(t), "doubt", reason))

    # -- matching ---------------------------------------------------------------------------
    def _overall(self) -> np.ndarray:
        """``(2,)`` the drawing's overall scale per axis (the filter's :class:`ScaleMemory`)."""
        mem = self.mcl.memory
        return np.exp(mem.log_scale_sum / mem.scale_count)

    def scales(self) -> list[float]:
        """The lattice of scales [sketch m per true m] now: around the geometric mean of both axes."""
        overall = math.exp(float(np.mean(np.log(self._overall()))))
        return [overall * f for f in self.config.scale_factors]

    def step(self, t: float) -> bool:
        """While in doubt, match the keyframes' cloud now (call it at a new keyframe, or once
        when the doubt starts); True when the filter was re-seeded."""
        cfg = self.config
        if not self.doubting or len(self.evidence) < cfg.min_keyframes or self._odom is None:
            return False
        m = match_scaled(self.matcher, self.evidence.cloud(self._odom), self.scales())
        self.last_match = m
        self.n_matches += 1
        self._tries += 1
        reseeded = False
        if m.unique and m.pose is not None:
            est = self.mcl.estimate()
            if near(m.pose, est, cfg.agree_xy, cfg.agree_theta):
                self.doubting = False
                self.events.append(ScaleRelocEvent(float(t), "confirmed"))
                return False
            if self._confirm.add(m.pose, self._odom) >= cfg.confirmations:
                self._reseed(t, m)
                reseeded = True
        else:
            self._confirm.reset()
        if self.doubting and self._tries >= cfg.max_tries:
            self.doubting = False
            self.events.append(ScaleRelocEvent(float(t), "gave_up"))
        return reseeded

    def _reseed(self, t: float, m: ScaledMatch) -> None:
        cfg = self.config
        assert m.pose is not None
        a, b = m.scale, m.scale
        if self._scan is not None:
            va, vb = self.mcl.sensor.virtual_scales(m.pose, self._scan, scales=(m.scale, m.scale))
            a = m.scale if va is None else va
            b = m.scale if vb is None else vb
        self.mcl.init_pose(m.pose, cfg.match_std, scales=(a, b), scale_std=cfg.scale_std, free_only=True,
                           keep_scale_memory=True)  # fmt: skip
        self.doubting = False
        self._confirm.reset()
        self._lost_run = 0
        self.events.append(ScaleRelocEvent(float(t), "reseed"))
