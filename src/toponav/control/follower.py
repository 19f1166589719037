"""Pure pursuit along a map-frame path.

The follower keeps its progress along the path (an arc length that only
grows), so on a path that comes back near itself (a U-turn, a loop that ends
where it started) the closest point never jumps to a later or earlier leg.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.se2 import wrap_angle
from toponav.core.types import Command


@dataclass(frozen=True)
class PurePursuitConfig:
    """Parameters of :class:`PurePursuit`.

    Parameters
    ----------
    lookahead
        Distance [m] along the path from the closest point to the carrot.
    goal_tolerance
        The goal is reached within this distance [m] of the path's end.
    max_speed, max_angular_speed
        Command limits [m/s], [rad/s].
    slow_radius
        Within this distance [m] of the goal the speed falls linearly with it.
    rotate_in_place_angle
        When the carrot's bearing exceeds this [rad], turn on the spot.
    min_speed
        Speed floor [m/s] while slowing down, so the robot never stalls short of the goal.
    progress_window
        How far ahead [m] of the current progress the closest point is looked for.
    """

    lookahead: float = 0.6
    goal_tolerance: float = 0.25
    max_speed: float = 0.5
    max_angular_speed: float = 1.5
    slow_radius: float = 1.0
    rotate_in_place_angle: float = 0.8
    min_speed: float = 0.05
    progress_window: float = 2.0

    def __post_init__(self) -> None:
        for name in ("lookahead", "goal_tolerance", "max_speed", "max_angular_speed", "progress_window"):
            v = getattr(self, name)
            if not (v > 0 and np.isfinite(v)):
                raise ConfigError(f"pure pursuit {name} must be positive, got {v!r}")
        if not self.slow_radius >= 0:
            raise ConfigError(f"pure pursuit slow_radius must be >= 0, got {self.slow_radius!r}")
        if not 0 < self.rotate_in_place_angle <= np.pi:
            raise ConfigError(f"rotate_in_place_angle must be in (0, pi], got {self.rotate_in_place_angle!r}")
        if not 0 <= self.min_speed <= self.max_speed:
            raise ConfigError(f"min_speed must be in [0, max_speed], got {self.min_speed!r}")


class PurePursuit:
    """Pure-pursuit path follower with progress tracking.

    Parameters
    ----------
    config
        Gains and limits.

    Notes
    -----
    The follower remembers the path it follows and its progress along it.
    Passing a different path (other values) starts over from its beginning;
    :meth:`reset` does so explicitly.
    """

    def __init__(self, config: PurePursuitConfig | None = None) -> None:
        self.config = config or PurePursuitConfig()
        self.reset()

    def reset(self) -> None:
        """Forget the path and the progress along it."""
        self._path: np.ndarray | None = None
        self._cum: np.ndarray | None = None
        self._seg = 0
        self._s = 0.0
        self._started = False

    @property
    def progress(self) -> float:
        """Arc length [m] along the current path of the closest point found so far."""
        return self._s

    def _set_path(self, path: np.ndarray) -> None:
        if self._path is not None and (
            path is self._path or (path.shape == self._path.shape and np.array_equal(path, self._path))
        ):
            return
        self.reset()
        self._path = path.copy()
        d = np.hypot(*np.diff(path, axis=0).T) if len(path) > 1 else np.zeros(0)
        self._cum = np.concatenate([[0.0], np.cumsum(d)])

    def _point_at(self, s: float) -> np.ndarray:
        assert self._path is not None and self._cum is not None
        cum, p = self._cum, self._path
        if s >= cum[-1]:
            return p[-1].copy()
        k = int(np.searchsorted(cum, s, side="right")) - 1
        k = min(max(k, 0), len(p) - 2)
        seg = cum[k + 1] - cum[k]
        t = 0.0 if seg <= 0 else (s - cum[k]) / seg
        return p[k] + t * (p[k + 1] - p[k])

    def _update_progress(self, xy: np.ndarray) -> None:
        assert self._path is not None and self._cum is not None
        p, cum = self._path, self._cum
        if len(p) < 2:
            return
        first = not self._started
        self._started = True
        if first:
            k0, k1 = 0, len(p) - 1  # first look at this path: search all of it
        else:
            # Segments from the current one up to progress_window ahead.
            k0 = self._seg
            k1 = int(np.searchsorted(cum, self._s + self.config.progress_window, side="right"))
            k1 = min(max(k1, k0 + 1), len(p) - 1)
        a, b = p[k0:k1], p[k0 + 1 : k1 + 1]
        ab = b - a
        L2 = np.einsum("ij,ij->i", ab, ab)
        t = np.clip(np.einsum("ij,ij->i", xy - a, ab) / np.where(L2 > 0, L2, 1.0), 0.0, 1.0)
        proj = a + t[:, None] * ab
        d = np.sqrt(np.einsum("ij,ij->i", proj - xy, proj - xy))
        if first:
            # Of the passes that come about as close as the closest one, take the earliest:
            # a loop that ends where it starts is followed from its start.
            near = d <= d.min() + self.config.goal_tolerance
            j0 = int(np.argmax(near))
            j1 = j0 + (int(np.argmin(near[j0:])) if not near[j0:].all() else len(near) - j0)
            i = j0 + int(np.argmin(d[j0:j1]))
        else:
            i = int(np.argmin(d))
        s = cum[k0 + i] + t[i] * np.sqrt(L2[i])
        if s > self._s:
            self._s = float(s)
            self._seg = k0 + i

    def compute(self, pose, path) -> tuple[Command, bool, np.ndarray]:
        """One control step.

        Parameters
        ----------
        pose
            ``(3,)`` robot pose ``T_map_base`` (x, y, theta) [m, m, rad].
        path
            ``(M, 2)`` path [m] in the map frame, M >= 1.

        Returns
        -------
        command, reached, carrot
            The velocity command (zero once reached), whether the goal (the
            path's end) is reached, and the ``(2,)`` carrot [m] in the map frame.
        """
        cfg = self.config
        x = np.asarray(pose, dtype=np.float64).reshape(-1)
        if x.shape != (3,):
            raise ConfigError(f"pose must be (x, y, theta), got shape {x.shape}")
        p = np.asarray(path, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 2 or len(p) < 1:
            raise ConfigError(f"path must be (M, 2) with M >= 1, got shape {p.shape}")
        self._set_path(p)
        assert self._cum is not None and self._path is not None
        xy = x[:2]
        self._update_progress(xy)
        total = float(self._cum[-1])
        goal = self._path[-1]
        d_goal = float(np.hypot(*(goal - xy)))
        remaining = total - self._s
        carrot = self._point_at(self._s + cfg.lookahead)
        if d_goal <= cfg.goal_tolerance and remaining <= cfg.goal_tolerance + cfg.lookahead:
            return Command(0.0, 0.0), True, carrot

        c, s = np.cos(x[2]), np.sin(x[2])
        dx, dy = carrot - xy
        bx, by = c * dx + s * dy, -s * dx + c * dy  # carrot in base_link
        alpha = float(np.arctan2(by, bx))
        if abs(alpha) > cfg.rotate_in_place_angle:
            return Command(0.0, float(np.copysign(cfg.max_angular_speed, alpha))), False, carrot
        L2 = bx * bx + by * by
        kappa = 2.0 * by / L2 if L2 > 1e-12 else 0.0
        v = cfg.max_speed
        if cfg.slow_radius > 0:
            v *= min(1.0, d_goal / cfg.slow_radius)
        v = max(v, cfg.min_speed)
        w = v * kappa
        if abs(w) > cfg.max_angular_speed:
            v = cfg.max_angular_speed / abs(kappa)
            w = float(np.copysign(cfg.max_angular_speed, kappa))
        return Command(float(v), float(w)), False, carrot


def heading_error(pose, target) -> float:
    """Bearing [rad] of the map point ``target`` seen from ``pose``, in ``[-pi, pi)``."""
    x = np.asarray(pose, dtype=np.float64)
    t = np.asarray(target, dtype=np.float64)
    return float(wrap_angle(np.arctan2(t[1] - x[1], t[0] - x[0]) - x[2]))
