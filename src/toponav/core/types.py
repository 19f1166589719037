"""The types every layer shares: observations, commands, robot description, status.

One :class:`Observation` type serves every method, so the simulator, real logs
and bags all feed the same navigators.
"""

from __future__ import annotations

import enum
from dataclasses import dataclass, field

import numpy as np

from toponav.core.errors import ConfigError


def _positive(name: str, value: float) -> None:
    if not (value > 0.0 and np.isfinite(value)):
        raise ConfigError(f"{name} must be a positive number, got {value!r}")


@dataclass(frozen=True)
class LidarSpec:
    """A planar lidar.

    Parameters
    ----------
    beams
        Number of beams, evenly spread over the field of view.
    fov_deg
        Field of view [deg], centred on the laser's x axis.
    max_range, min_range
        Range limits [m]. A beam with no return reads ``max_range``.
    range_noise
        Standard deviation of the Gaussian range noise [m].
    dropout_prob
        Probability that a beam returns nothing (reads NaN).
    max_range_prob
        Probability that a beam spuriously reads ``max_range``.
    T_base_laser
        Pose of the laser in ``base_link`` ``(x, y, theta)``.
    """

    beams: int = 360
    fov_deg: float = 270.0
    max_range: float = 10.0
    min_range: float = 0.05
    range_noise: float = 0.01
    dropout_prob: float = 0.0
    max_range_prob: float = 0.0
    T_base_laser: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        if int(self.beams) < 1:
            raise ConfigError(f"lidar.beams must be >= 1, got {self.beams!r}")
        if not 0.0 < self.fov_deg <= 360.0:
            raise ConfigError(f"lidar.fov_deg must be in (0, 360], got {self.fov_deg!r}")
        _positive("lidar.max_range", self.max_range)
        if not 0.0 <= self.min_range < self.max_range:
            raise ConfigError("lidar.min_range must be in [0, max_range)")
        if self.range_noise < 0:
            raise ConfigError("lidar.range_noise must be >= 0")
        for name in ("dropout_prob", "max_range_prob"):
            v = getattr(self, name)
            if not 0.0 <= v <= 1.0:
                raise ConfigError(f"lidar.{name} must be in [0, 1], got {v!r}")

    def beam_angles(self) -> np.ndarray:
        """Beam angles [rad] in the laser frame, ``(beams,)``, counter-clockwise."""
        fov = np.deg2rad(self.fov_deg)
        n = int(self.beams)
        if self.fov_deg >= 360.0:
            return -np.pi + np.arange(n) * (2.0 * np.pi / n)
        if n == 1:
            return np.zeros(1)
        return np.linspace(-fov / 2.0, fov / 2.0, n)


@dataclass(frozen=True)
class RobotSpec:
    """A differential-drive robot: body, limits and sensors.

    Parameters
    ----------
    radius
        Body radius [m]; the body is a disc.
    max_speed, max_angular_speed
        Velocity limits [m/s], [rad/s].
    max_accel, max_angular_accel
        Acceleration limits [m/s^2], [rad/s^2].
    lidar
        The laser scanner.
    odom_alphas
        The four-alpha odometry noise model (rot<-rot, rot<-trans,
        trans<-trans, trans<-rot), as in Thrun et al.
    """

    radius: float = 0.25
    max_speed: float = 0.6
    max_angular_speed: float = 1.5
    max_accel: float = 1.0
    max_angular_accel: float = 3.0
    lidar: LidarSpec = field(default_factory=LidarSpec)
    odom_alphas: tuple[float, float, float, float] = (0.05, 0.01, 0.05, 0.01)

    def __post_init__(self) -> None:
        for name in ("radius", "max_speed", "max_angular_speed", "max_accel", "max_angular_accel"):
            _positive(f"robot.{name}", getattr(self, name))
        if len(self.odom_alphas) != 4 or any(a < 0 for a in self.odom_alphas):
            raise ConfigError("robot.odom_alphas must be four non-negative numbers")


@dataclass(frozen=True)
class LaserScan:
    """One planar scan.

    Parameters
    ----------
    ranges
        ``(N,)`` ranges [m]; ``range_max`` means no return, NaN an invalid beam.
    angles
        ``(N,)`` beam angles [rad] in the laser frame.
    range_min, range_max
        Valid range limits [m].
    T_base_laser
        ``(3,)`` pose of the laser in ``base_link``.
    """

    ranges: np.ndarray
    angles: np.ndarray
    range_min: float
    range_max: float
    T_base_laser: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def valid(self) -> np.ndarray:
        """Mask ``(N,)`` of beams with a real return (finite, within limits)."""
        r = self.ranges
        return np.isfinite(r) & (r >= self.range_min) & (r < self.range_max)

    def points_laser(self, only_valid: bool = True) -> np.ndarray:
        """Beam endpoints ``(M, 2)`` [m] in the laser frame."""
        r, a = self.ranges, self.angles
        if only_valid:
            m = self.valid()
            r, a = r[m], a[m]
        return np.stack([r * np.cos(a), r * np.sin(a)], axis=-1)

    def points_base(self, only_valid: bool = True) -> np.ndarray:
        """Beam endpoints ``(M, 2)`` [m] in ``base_link``."""
        from toponav.core.se2 import transform_points

        return transform_points(self.T_base_laser, self.points_laser(only_valid))


@dataclass(frozen=True)
class Event:
    """Something a person did at an instant, e.g. typed a place name while teaching.

    ``kind`` is a short tag (``"place"``); ``value`` its text (the place name).
    """

    kind: str
    value: str


@dataclass(frozen=True)
class Observation:
    """What a navigator sees at time ``t``.

    Parameters
    ----------
    t
        Time [s].
    odom
        ``(3,)`` cumulative odometry pose ``T_odom_base``; methods take
        increments themselves.
    scan
        The laser scan, or None.
    image
        An ``(H, W, 3)`` uint8 panoramic frame, or None.
    events
        What a person did at this instant.
    """

    t: float
    odom: np.ndarray
    scan: LaserScan | None = None
    image: np.ndarray | None = None
    events: tuple[Event, ...] = ()


@dataclass(frozen=True)
class Command:
    """Velocity command in ``base_link``: linear ``v`` [m/s], angular ``w`` [rad/s]."""

    v: float = 0.0
    w: float = 0.0


class NavState(enum.Enum):
    """Where a navigator stands on its current goal."""

    RUNNING = "running"
    SUCCEEDED = "succeeded"
    FAILED = "failed"
    LOST = "lost"


@dataclass(frozen=True)
class NavStatus:
    """A navigator's state plus, when FAILED or LOST, the reason."""

    state: NavState = NavState.RUNNING
    reason: str = ""

    @property
    def done(self) -> bool:
        """True once the navigator has finished with the goal, either way."""
        return self.state in (NavState.SUCCEEDED, NavState.FAILED)

    @classmethod
    def running(cls) -> NavStatus:
        return cls(NavState.RUNNING)

    @classmethod
    def succeeded(cls) -> NavStatus:
        return cls(NavState.SUCCEEDED)

    @classmethod
    def failed(cls, reason: str) -> NavStatus:
        return cls(NavState.FAILED, reason)

    @classmethod
    def lost(cls, reason: str = "localization lost") -> NavStatus:
        return cls(NavState.LOST, reason)
