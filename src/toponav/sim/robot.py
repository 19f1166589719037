"""A differential-drive robot with velocity and acceleration limits and disc collisions."""

from __future__ import annotations

import math

import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.se2 import wrap_angle
from toponav.core.types import Command, RobotSpec
from toponav.sim.world import World


def _clamp(x: float, lo: float, hi: float) -> float:
    return lo if x < lo else hi if x > hi else x


class DiffDriveRobot:
    """A unicycle-model robot body (a disc) moving in a :class:`World`.

    Each :meth:`step` clamps the command to the speed limits, then limits the
    change of ``(v, w)`` to the acceleration limits times ``dt``, and integrates
    the unicycle exactly along its arc for ``dt``. When the disc would touch
    solid space anywhere along that arc (checked at the end and at points at
    most ``radius / 2`` apart, so a fast step cannot tunnel through a wall) the
    robot does not move, its velocity becomes zero and the collision is logged.
    It stays put only while commands push into the wall: turning in place or
    backing away works whenever the resulting pose is free.

    Collisions are logged as *contacts*: one record ``(t, x, y)`` when a step
    collides while the robot is not already in contact. A contact lasts until
    the robot's clearance exceeds its radius by :attr:`release_margin`, so
    creeping on into the same wall does not count again;
    :attr:`collision_steps` counts every colliding step.

    Parameters
    ----------
    spec
        Body radius and limits.
    world
        The ground truth.
    pose
        ``(3,)`` start pose ``T_world_base``.
    t0
        Start time [s].

    Raises
    ------
    ConfigError
        When the start pose collides.
    """

    def __init__(self, spec: RobotSpec, world: World, pose, t0: float = 0.0) -> None:
        p = np.asarray(pose, dtype=np.float64)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ConfigError(f"robot pose must be a finite (x, y, theta), got {pose!r}")
        self.spec = spec
        self.world = world
        self._x, self._y, self._th = float(p[0]), float(p[1]), float(wrap_angle(p[2]))
        clearance = world.clearance_xy(self._x, self._y)
        if clearance < spec.radius:
            raise ConfigError(
                f"start pose ({self._x:.3f}, {self._y:.3f}) has clearance {clearance:.3f} m, "
                f"less than the robot radius {spec.radius} m"
            )
        self._v = 0.0
        self._w = 0.0
        self._t = float(t0)
        self._dist = 0.0
        self._in_contact = False
        self.collision_steps = 0
        self.collisions: list[tuple[float, float, float]] = []
        self._spacing = 0.5 * spec.radius
        self.release_margin = 0.05
        """Clearance [m] beyond the radius that ends a contact."""

    def teleport(self, pose) -> None:
        """Carry the robot to ``pose`` ``(3,)`` ``T_world_base`` (a kidnapping), at rest."""
        p = np.asarray(pose, dtype=np.float64)
        if p.shape != (3,) or not np.all(np.isfinite(p)):
            raise ConfigError(f"robot pose must be a finite (x, y, theta), got {pose!r}")
        clearance = self.world.clearance_xy(float(p[0]), float(p[1]))
        if clearance < self.spec.radius:
            raise ConfigError(
                f"pose ({p[0]:.3f}, {p[1]:.3f}) has clearance {clearance:.3f} m, less than the robot radius"
            )
        self._x, self._y, self._th = float(p[0]), float(p[1]), float(wrap_angle(p[2]))
        self._v = self._w = 0.0
        self._in_contact = False

    @property
    def pose(self) -> np.ndarray:
        """``(3,)`` true pose ``T_world_base``."""
        return np.array((self._x, self._y, self._th))

    @property
    def xyt(self) -> tuple[float, float, float]:
        """The true pose as a tuple of floats (no array allocation)."""
        return self._x, self._y, self._th

    @property
    def v(self) -> float:
        """Current linear velocity [m/s]."""
        return self._v

    @property
    def w(self) -> float:
        """Current angular velocity [rad/s]."""
        return self._w

    @property
    def t(self) -> float:
        """Time [s] since the start (``t0`` plus the steps taken)."""
        return self._t

    @property
    def distance_travelled(self) -> float:
        """Length [m] of the path driven so far."""
        return self._dist

    @property
    def collision_count(self) -> int:
        """Number of contacts (see the class docstring)."""
        return len(self.collisions)

    @property
    def in_contact(self) -> bool:
        """Whether the robot is in a contact (see the class docstring)."""
        return self._in_contact

    def step(self, cmd: Command, dt: float) -> bool:
        """Advance by ``dt`` [s] under ``cmd``; return whether the step collided."""
        if not dt > 0.0:
            raise ConfigError(f"dt must be positive, got {dt!r}")
        s = self.spec
        v_cmd = _clamp(float(cmd.v), -s.max_speed, s.max_speed)
        w_cmd = _clamp(float(cmd.w), -s.max_angular_speed, s.max_angular_speed)
        if not (math.isfinite(v_cmd) and math.isfinite(w_cmd)):
            raise ConfigError(f"command must be finite, got {cmd!r}")
        dv = s.max_accel * dt
        dw = s.max_angular_accel * dt
        v = self._v + _clamp(v_cmd - self._v, -dv, dv)
        w = self._w + _clamp(w_cmd - self._w, -dw, dw)
        self._t += dt
        x, y, th = self._x, self._y, self._th
        if v == 0.0 and w == 0.0:
            self._v = self._w = 0.0
            return False
        if v != 0.0 and not self.world.arc_clear((x, y, th), v, w, dt, s.radius, self._spacing):
            self._v = self._w = 0.0
            self.collision_steps += 1
            if not self._in_contact:
                self.collisions.append((self._t, x, y))
            self._in_contact = True
            return True
        if abs(w) > 1e-9:
            th1 = th + w * dt
            r = v / w
            x += r * (math.sin(th1) - math.sin(th))
            y -= r * (math.cos(th1) - math.cos(th))
        else:
            th1 = th + w * dt
            x += v * dt * math.cos(th)
            y += v * dt * math.sin(th)
        self._x, self._y = x, y
        self._th = (th1 + math.pi) % (2.0 * math.pi) - math.pi
        self._v, self._w = v, w
        self._dist += abs(v) * dt
        if self._in_contact and self.world.clearance_xy(x, y) > s.radius + self.release_margin:
            self._in_contact = False
        return False
