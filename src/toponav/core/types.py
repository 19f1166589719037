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
class LightingSpec:
    """Lighting and sensor response of a simulated camera.

    The renderer computes a linear radiance ``L`` per pixel (walls, floor and
    ceiling lit by the building's lamps, plus sunlight where it falls) and
    returns ``255 * clip(gain * tint * L, 0, 1) ** gamma`` plus sensor noise.

    Parameters
    ----------
    gain
        Global exposure gain (1 = nominal).
    gamma
        Response exponent (1 = linear; above 1 darkens mid-tones).
    tint
        Colour of the lamps, ``(r, g, b)`` multipliers.
    ambient
        Lamp light [0, 1] that reaches every surface; 1 = the textures as they are.
    sun
        Strength of direct sunlight added where it falls (0 = night, no sun).
    sun_azimuth_deg, sun_elevation_deg
        Direction towards the sun in the world frame [deg]: azimuth from the
        world x axis, counter-clockwise; elevation above the horizon.
    skylight_period, skylight_fill
        Sunlight enters through a grid of square roof lights of side
        ``skylight_fill * skylight_period`` every ``skylight_period`` [m];
        ``skylight_fill = 1`` is an open roof. Walls cast shadows.
    noise_std
        Standard deviation of the Gaussian sensor noise [grey levels of 255].
    distance_falloff
        Distance [m] at which the lamps' light has fallen to half.
    """

    gain: float = 1.0
    gamma: float = 1.0
    tint: tuple[float, float, float] = (1.0, 1.0, 1.0)
    ambient: float = 1.0
    sun: float = 0.0
    sun_azimuth_deg: float = 30.0
    sun_elevation_deg: float = 50.0
    skylight_period: float = 3.0
    skylight_fill: float = 0.5
    noise_std: float = 2.0
    distance_falloff: float = 12.0

    def __post_init__(self) -> None:
        _positive("lighting.gain", self.gain)
        _positive("lighting.gamma", self.gamma)
        _positive("lighting.skylight_period", self.skylight_period)
        _positive("lighting.distance_falloff", self.distance_falloff)
        if len(self.tint) != 3 or any(not (t >= 0 and np.isfinite(t)) for t in self.tint):
            raise ConfigError("lighting.tint must be three non-negative numbers")
        for name in ("ambient", "sun", "noise_std"):
            v = getattr(self, name)
            if not (v >= 0 and np.isfinite(v)):
                raise ConfigError(f"lighting.{name} must be >= 0, got {v!r}")
        if not 0.0 < self.skylight_fill <= 1.0:
            raise ConfigError(f"lighting.skylight_fill must be in (0, 1], got {self.skylight_fill!r}")
        if not 0.0 < self.sun_elevation_deg < 90.0:
            raise ConfigError(f"lighting.sun_elevation_deg must be in (0, 90), got {self.sun_elevation_deg!r}")


CAMERA_KINDS = ("panorama", "pinhole")


@dataclass(frozen=True)
class CameraSpec:
    """A simulated camera: a cylindrical panorama or a ring of outward pinhole cameras.

    Parameters
    ----------
    kind
        ``"panorama"``: one cylindrical 360 deg image; ``"pinhole"``:
        ``n_cameras`` pinhole cameras facing outwards at equal yaw steps, one
        facing forward, their images side by side in decreasing bearing from
        left to right like the panorama (slot ``j`` looks at yaw
        ``(n_cameras // 2 - j) * 360 / n_cameras`` deg).
    width, height
        Image size [px]; for ``pinhole`` the width of the whole strip,
        ``n_cameras`` times the width of one camera.
    vfov_deg
        Vertical field of view [deg].
    hfov_deg
        Horizontal field of view of each pinhole camera [deg]; None means
        ``360 / n_cameras``. Ignored for a panorama.
    n_cameras
        Number of pinhole cameras.
    mount_height
        Height [m] of the optical centre above the floor.
    wall_height
        Height [m] of every wall (and of the ceiling).
    max_range
        Farther walls are not drawn [m].
    T_base_camera
        Pose of the camera in ``base_link`` ``(x, y, theta)``.
    texture_seed
        Picks the wall pictures; the same world and seed give the same walls.
    lighting
        Lighting and sensor response.
    """

    kind: str = "panorama"
    width: int = 512
    height: int = 128
    vfov_deg: float = 60.0
    hfov_deg: float | None = None
    n_cameras: int = 5
    mount_height: float = 1.0
    wall_height: float = 2.5
    max_range: float = 30.0
    T_base_camera: tuple[float, float, float] = (0.0, 0.0, 0.0)
    texture_seed: int = 0
    lighting: LightingSpec = field(default_factory=LightingSpec)

    def __post_init__(self) -> None:
        if self.kind not in CAMERA_KINDS:
            raise ConfigError(f"camera.kind must be one of {', '.join(CAMERA_KINDS)}, got {self.kind!r}")
        if int(self.width) < 8 or int(self.height) < 8:
            raise ConfigError(f"camera image must be at least 8 x 8 px, got {self.width!r} x {self.height!r}")
        if not 0.0 < self.vfov_deg < 180.0:
            raise ConfigError(f"camera.vfov_deg must be in (0, 180), got {self.vfov_deg!r}")
        _positive("camera.wall_height", self.wall_height)
        _positive("camera.max_range", self.max_range)
        if not 0.0 < self.mount_height < self.wall_height:
            raise ConfigError("camera.mount_height must be in (0, wall_height)")
        if self.kind == "pinhole":
            if int(self.n_cameras) < 1:
                raise ConfigError(f"camera.n_cameras must be >= 1, got {self.n_cameras!r}")
            if int(self.width) % int(self.n_cameras) != 0:
                raise ConfigError(f"camera.width ({self.width}) must be a multiple of n_cameras ({self.n_cameras})")
            if self.hfov_deg is not None and not 0.0 < self.hfov_deg < 180.0:
                raise ConfigError(f"camera.hfov_deg must be in (0, 180), got {self.hfov_deg!r}")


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
    camera
        The camera, or None for a robot without one (observations then
        carry no image).
    """

    radius: float = 0.25
    max_speed: float = 0.6
    max_angular_speed: float = 1.5
    max_accel: float = 1.0
    max_angular_accel: float = 3.0
    lidar: LidarSpec = field(default_factory=LidarSpec)
    odom_alphas: tuple[float, float, float, float] = (0.05, 0.01, 0.05, 0.01)
    camera: CameraSpec | None = None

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

    Notes
    -----
    A beam is a *return* when its range is finite and ``range_min < r <
    range_max`` (:meth:`valid`, Nav2 AMCL's rule): a reading of ``range_max``
    or more is no return, and one at or below ``range_min`` says only that
    something was nearer than the sensor measures (the simulator, like many
    drivers, clamps such readings to ``range_min``), so it has no usable
    range. Every method turns a scan into end points through
    :meth:`endpoints`, so they all agree on which beams count.

    Examples
    --------
    >>> import numpy as np
    >>> scan = LaserScan(np.array([1.0, np.nan, 0.05, 4.0]), np.array([0.0, 0.5, 1.0, 1.5]), 0.05, 4.0)
    >>> scan.valid()  # NaN, clamped at range_min, no return
    array([ True, False, False, False])
    >>> scan.endpoints()
    array([[1., 0.]])
    """

    ranges: np.ndarray
    angles: np.ndarray
    range_min: float
    range_max: float
    T_base_laser: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def valid(self) -> np.ndarray:
        """Mask ``(N,)`` of beams with a real return (finite, ``range_min < r < range_max``)."""
        r = self.ranges
        return np.isfinite(r) & (r > self.range_min) & (r < self.range_max)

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

    def endpoints(self, max_beams: int | None = None, *, max_range: float | None = None,
                  among: str = "beams") -> np.ndarray:  # fmt: skip
        """End points ``(M, 2)`` [m] in ``base_link`` of up to ``max_beams`` returns.

        Parameters
        ----------
        max_beams
            Beams kept, evenly spaced (:func:`subsample_beams`, first and last
            included); None keeps every one.
        max_range
            Returns farther than this [m] are dropped too (``r <= max_range`` kept).
        among
            What the subsampling spaces evenly. ``"beams"`` (Nav2 AMCL's rule,
            the particle filters'): every ``k``-th beam of the scan, then the
            non-returns among them are dropped, so the beam pattern is fixed
            and a no-return leaves its slot empty. ``"returns"`` (the scan
            matchers'): evenly among the returns, so a scan that has
            ``max_beams`` returns always gives that many points (a matched
            cloud keeps its density in open space).

        Returns
        -------
        numpy.ndarray
            ``(M, 2)`` float64, ``M <= max_beams``, in beam order.

        Examples
        --------
        >>> import numpy as np
        >>> scan = LaserScan(np.array([1.0, 9.0, 2.0, 3.0, 9.0]), np.linspace(0, np.pi / 2, 5), 0.1, 9.0)
        >>> scan.endpoints(3)[:, 0].round(3)  # beams 0, 2, 4: beam 4 is no return
        array([1.   , 1.414])
        >>> scan.endpoints(3, among="returns")[:, 0].round(3)  # returns 0, 2, 3
        array([1.   , 1.414, 1.148])
        >>> len(scan.endpoints(max_range=2.5))
        2
        """
        from toponav.core.se2 import transform_points

        r = np.asarray(self.ranges, dtype=np.float64)
        a = np.asarray(self.angles, dtype=np.float64)
        if r.shape != a.shape or r.ndim != 1:
            raise ValueError(f"scan ranges {r.shape} and angles {a.shape} must be equal (N,) arrays")
        if among not in ("beams", "returns"):
            raise ConfigError(f"among must be 'beams' or 'returns', got {among!r}")
        ok = np.isfinite(r) & (r > self.range_min) & (r < self.range_max)
        if max_range is not None:
            ok &= r <= max_range
        if among == "beams":
            idx = np.arange(r.size) if max_beams is None else subsample_beams(r.size, int(max_beams))
            idx = idx[ok[idx]]
        else:
            idx = np.flatnonzero(ok)
            if max_beams is not None:
                idx = idx[subsample_beams(idx.size, int(max_beams))]
        r, a = r[idx], a[idx]
        p_laser = np.stack([r * np.cos(a), r * np.sin(a)], axis=-1)
        return transform_points(np.asarray(self.T_base_laser, dtype=np.float64), p_laser).reshape(-1, 2)


def subsample_beams(n_beams: int, max_beams: int) -> np.ndarray:
    """Indices ``(min(n_beams, max_beams),)`` of evenly spaced beams, first and last included.

    Examples
    --------
    >>> subsample_beams(10, 4)
    array([0, 3, 6, 9])
    >>> subsample_beams(3, 5)
    array([0, 1, 2])
    """
    if max_beams < 1:
        raise ConfigError(f"max_beams must be >= 1, got {max_beams!r}")
    if n_beams <= max_beams:
        return np.arange(n_beams)
    if max_beams == 1:
        return np.array([n_beams // 2])
    return np.unique(np.round(np.linspace(0.0, n_beams - 1, max_beams)).astype(np.int64))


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
