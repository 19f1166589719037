"""The control rule of non-metrical visual path control: feature bearings turn, feature scales vote.

Features of the live frame are matched to those of the taught frame at the
carrot (Lowe's ratio test, one-to-one). Then, for every matched pair:

- its bearing difference says how far the robot is turned from the taught
  view; the rotation ``r`` is the robust centre of the differences (the
  rotation that aligns the live features with the taught ones);
- its apparent-size (scale) ratio votes on where to go. The paper's text:
  "if the scale of a live feature is less than the scale of its training
  match, then the robot should head towards that feature" - a feature that
  looks smaller now is farther now. So the live bearing's unit vector
  ``R_i`` is scaled by ``+1`` when ``size(live) * S < size(taught)``, by
  ``-1`` when ``size(live) > size(taught) * S``, else 0, and
  ``X = sum_i R_i vote_i`` points towards the taught position. (The vote
  formula as printed in the paper has the opposite sign to its own text and
  would drive the robot away; :data:`PAPER_PRINTED_SIGN` documents it, the
  text's sign is what :func:`control_rule` uses.)

Decision (the paper's rule, ``K_conf`` 0.2, ``K_lost`` 10, ``K_advance`` 35):
``confidence = |X| / nvotes``; LOST when ``confidence < K_conf`` and
``nmatches < K_lost``; advance the carrot when ``confidence < K_conf`` and
``nmatches > K_advance``; else move along ``X``.

On rendered panoramas ``|X| / nvotes`` barely separates "at the carrot"
from "5 cm off" (a handful of noise votes at the carrot make ``|X| /
nvotes`` large), while ``nvotes / nmatches`` (the share of matches whose
scale changed) does; ``at_test="vote_share"`` uses it: at the carrot when
``nvotes / nmatches < k_vote_share``. ``at_test="confidence"`` is the paper's.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from toponav.core.errors import ConfigError
from toponav.vision.features import Features, match

AT_TESTS = ("confidence", "vote_share")
PAPER_PRINTED_SIGN = -1
"""The sign of the vote for "live feature smaller" as the paper's formula prints it (the text says +1)."""

LOST, ADVANCE, MOVE = "lost", "advance", "move"


@dataclass(frozen=True)
class VisualPathConfig:
    """Parameters of the rule; defaults are the paper's (``S``, ``K_conf``, ``K_lost``, ``K_advance``).

    Parameters
    ----------
    scale_threshold
        ``S``: a scale change counts as a vote beyond this ratio.
    k_conf, k_lost, k_advance
        The paper's thresholds on ``|X| / nvotes`` and on the number of matches.
    at_test
        ``"confidence"`` (the paper's ``|X| / nvotes < k_conf``) or
        ``"vote_share"`` (``nvotes / nmatches < k_vote_share``).
    k_vote_share
        Threshold of the ``vote_share`` test.
    ratio
        Lowe's ratio for matching.
    align_tolerance
        The carrot is reached only when the rotation ``|r|`` is also below this [rad].
    """

    scale_threshold: float = 1.1
    k_conf: float = 0.2
    k_lost: int = 10
    k_advance: int = 35
    at_test: str = "confidence"
    k_vote_share: float = 0.12
    ratio: float = 0.8
    align_tolerance: float = math.radians(10.0)

    def __post_init__(self) -> None:
        if not self.scale_threshold >= 1.0:
            raise ConfigError(f"scale_threshold (S) must be >= 1, got {self.scale_threshold!r}")
        if self.at_test not in AT_TESTS:
            raise ConfigError(f"at_test must be one of {', '.join(AT_TESTS)}, got {self.at_test!r}")
        for name in ("k_conf", "k_vote_share", "align_tolerance"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be positive, got {getattr(self, name)!r}")
        if not 0 <= int(self.k_lost) <= int(self.k_advance):
            raise ConfigError(f"expected 0 <= k_lost <= k_advance, got {self.k_lost!r}, {self.k_advance!r}")
        if not 0 < self.ratio <= 1:
            raise ConfigError(f"ratio must be in (0, 1], got {self.ratio!r}")


@dataclass(frozen=True)
class RuleOutput:
    """What the rule says about one live frame against one taught frame.

    ``X`` ``(2,)`` is the vote vector in ``base_link`` (its direction: where to
    translate); ``rotation`` [rad] the turn that aligns the live features with
    the taught ones (counter-clockwise positive); ``decision`` one of
    ``lost``, ``advance``, ``move``.
    """

    X: np.ndarray
    rotation: float
    nmatches: int
    nvotes: int
    confidence: float
    vote_share: float
    at_carrot: bool
    decision: str

    @property
    def direction(self) -> float:
        """Bearing [rad] of ``X`` in ``base_link`` (0 when ``X`` is zero)."""
        return float(math.atan2(self.X[1], self.X[0])) if np.any(self.X) else 0.0


def votes(live_size: np.ndarray, taught_size: np.ndarray, S: float) -> np.ndarray:
    """``(M,)`` votes: +1 where the live feature looks smaller than taught (go towards it), -1 larger, else 0."""
    ls = np.asarray(live_size, dtype=np.float64)
    ts = np.asarray(taught_size, dtype=np.float64)
    return np.where(ls * S < ts, 1.0, np.where(ls > ts * S, -1.0, 0.0))


def robust_rotation(d: np.ndarray) -> float:
    """Robust centre [rad] of angle differences ``d`` (wrapped): the median within 20 deg of the histogram mode."""
    d = (np.asarray(d, dtype=np.float64) + np.pi) % (2 * np.pi) - np.pi
    if d.size == 0:
        return 0.0
    hist, edges = np.histogram(d, bins=36, range=(-np.pi, np.pi))
    smooth = hist + np.roll(hist, 1) + np.roll(hist, -1)
    k = int(np.argmax(smooth))
    mode = 0.5 * (edges[k] + edges[k + 1])
    rel = (d - mode + np.pi) % (2 * np.pi) - np.pi
    near = rel[np.abs(rel) <= math.radians(20.0)]
    centre = mode + (float(np.median(near)) if near.size else 0.0)
    return float((centre + np.pi) % (2 * np.pi) - np.pi)


def control_rule(
    live: Features, taught: Features, config: VisualPathConfig | None = None, heading_offset: float = 0.0
) -> RuleOutput:
    """The rule on a live frame's features against the taught frame's.

    Parameters
    ----------
    live, taught
        Features with bearings and angular sizes (a camera model was given).
    heading_offset
        The robot's wanted heading minus the taught heading [rad]: 0 along
        the teach direction, ``pi`` when following a taught sequence backwards.
    """
    cfg = config or VisualPathConfig()
    m = match(live, taught, ratio=cfg.ratio, mutual=True)
    nm = len(m)
    if nm == 0:
        return RuleOutput(np.zeros(2), 0.0, 0, 0, 0.0, 0.0, False, LOST)
    lb = live.bearing[m.ia]
    v = votes(live.angular_size[m.ia], taught.angular_size[m.ib], cfg.scale_threshold)
    X = np.array([float(np.dot(np.cos(lb), v)), float(np.dot(np.sin(lb), v))])
    nv = int(np.count_nonzero(v))
    conf = float(np.hypot(*X)) / nv if nv else 0.0
    share = nv / nm
    r = robust_rotation(lb - taught.bearing[m.ib] + heading_offset)
    at = conf < cfg.k_conf if cfg.at_test == "confidence" else share < cfg.k_vote_share
    if cfg.at_test == "confidence":
        lost = conf < cfg.k_conf and nm < cfg.k_lost
    else:
        lost = nm < cfg.k_lost
    if lost:
        decision = LOST
    elif at and nm > cfg.k_advance and abs(r) < cfg.align_tolerance:
        decision = ADVANCE
    else:
        decision = MOVE
    return RuleOutput(X, r, nm, nv, conf, share, bool(at), decision)


__all__ = [
    "ADVANCE",
    "AT_TESTS",
    "LOST",
    "MOVE",
    "PAPER_PRINTED_SIGN",
    "RuleOutput",
    "VisualPathConfig",
    "control_rule",
    "robust_rotation",
    "votes",
]
