"""The closed-loop simulator: one robot, wheel odometry, a lidar and optionally a camera in a world."""

from __future__ import annotations

import numpy as np

from toponav.core.errors import ConfigError
from toponav.core.types import Command, Observation, RobotSpec
from toponav.sim.camera import CameraSim
from toponav.sim.lidar import LidarSim
from toponav.sim.odometry import WheelOdometry
from toponav.sim.people import Crowd, CrowdedWorld, PeopleConfig
from toponav.sim.robot import DiffDriveRobot
from toponav.sim.world import World


class Simulator:
    """Steps a :class:`DiffDriveRobot` in a :class:`World` and produces observations.

    The odometry, the lidar and the camera draw from separate streams spawned
    from ``rng`` (odometry first, then lidar, then camera), so changing the
    lidar (its beam count, say) or adding a camera does not change the
    odometry or lidar noise. The same ``rng`` seed gives the same run.
    When ``robot_spec.camera`` is set, observations carry an ``image``
    rendered by :class:`~toponav.sim.camera.CameraSim` (its camera model is
    :attr:`camera_model`). With ``people`` (a count above 0), people walk in
    the world (:class:`~toponav.sim.people.Crowd`): the lidar sees them, the
    robot collides with them, the camera draws them. Their stream
    is spawned after the camera's, and only then, so a run without people
    draws exactly the numbers it drew before people existed.

    Parameters
    ----------
    world
        The ground truth.
    robot_spec
        Body, limits, odometry noise and lidar.
    start_pose
        ``(3,)`` start pose ``T_world_base``. The odometry starts at ``(0, 0, 0)``.
    rng
        Source of every random number of the simulation.
    dt
        Step [s].
    scan_every
        A scan is produced at every ``scan_every``-th step (step 0 included);
        the other observations carry ``scan=None``.
    image_every
        Likewise for camera images (when the robot has a camera).
    people
        People walking in the world; None or a count of 0: nobody.
    camera_blackout
        ``(from_s, to_s)``: images taken in this interval of simulated time are black (a fault).

    Raises
    ------
    ConfigError
        On a non-positive ``dt`` or ``scan_every``, or a start pose in collision.
    """

    def __init__(
        self,
        world: World,
        robot_spec: RobotSpec,
        start_pose,
        rng: np.random.Generator,
        dt: float = 0.1,
        scan_every: int = 1,
        image_every: int = 1,
        people: PeopleConfig | None = None,
        camera_blackout: tuple[float, float] | None = None,
    ) -> None:
        if not dt > 0.0:
            raise ConfigError(f"simulator dt must be positive, got {dt!r}")
        if int(scan_every) < 1:
            raise ConfigError(f"scan_every must be >= 1, got {scan_every!r}")
        if int(image_every) < 1:
            raise ConfigError(f"image_every must be >= 1, got {image_every!r}")
        self.world = world
        self.robot_spec = robot_spec
        self.dt = float(dt)
        self.scan_every = int(scan_every)
        odom_rng, lidar_rng = rng.spawn(2)
        # Spawned after the first two, so the odometry and lidar streams are the same with or without a camera.
        (camera_rng,) = rng.spawn(1)
        self.crowd: Crowd | None = None
        body_world = world
        if people is not None and people.count > 0:
            # Spawned last, and only with people: runs without them keep every stream.
            (people_rng,) = rng.spawn(1)
            self.crowd = Crowd(people, world, people_rng, np.asarray(start_pose, dtype=np.float64)[:2])
            body_world = CrowdedWorld(world, self.crowd)
        self.robot = DiffDriveRobot(robot_spec, body_world, start_pose)
        self.odometry = WheelOdometry(robot_spec.odom_alphas, odom_rng)
        self.odometry.reset(self.robot.xyt)
        self.lidar = LidarSim(robot_spec.lidar, world, lidar_rng, crowd=self.crowd)
        self.image_every = int(image_every)
        self.camera_blackout = (
            None if camera_blackout is None else (float(camera_blackout[0]), float(camera_blackout[1]))
        )
        self.camera: CameraSim | None = None
        if robot_spec.camera is not None:
            self.camera = CameraSim(robot_spec.camera, world, camera_rng)
        self._people_traj: list[np.ndarray] = []
        if self.crowd is not None:
            self._people_traj.append(self.crowd.positions.copy())
        self._k = 0
        self._traj: list[tuple[float, float, float]] = [self.robot.xyt]
        self._obs: Observation | None = None

    @property
    def t(self) -> float:
        """Simulated time [s] (the robot's clock)."""
        return self.robot.t

    @property
    def steps(self) -> int:
        """Number of steps taken."""
        return self._k

    @property
    def truth(self) -> np.ndarray:
        """``(3,)`` true pose ``T_world_base`` (a fresh array)."""
        return self.robot.pose

    @property
    def odom(self) -> np.ndarray:
        """``(3,)`` current odometry pose ``T_odom_base``."""
        return self.odometry.pose

    @property
    def distance_travelled(self) -> float:
        """Length [m] of the true path so far."""
        return self.robot.distance_travelled

    @property
    def collisions(self) -> list[tuple[float, float, float]]:
        """Contacts ``(t [s], x [m], y [m])`` so far (see :class:`DiffDriveRobot`)."""
        return self.robot.collisions

    @property
    def collision_count(self) -> int:
        """Number of contacts so far."""
        return self.robot.collision_count

    @property
    def trajectory(self) -> np.ndarray:
        """``(K + 1, 3)`` true poses from the start to now, one per step."""
        return np.array(self._traj, dtype=np.float64)

    @property
    def people_trajectory(self) -> np.ndarray:
        """``(K + 1, N, 2)`` positions [m] of the N people at every step (``(0, 0, 2)`` without people)."""
        if not self._people_traj:
            return np.zeros((0, 0, 2))
        return np.array(self._people_traj, dtype=np.float64)

    @property
    def camera_model(self):
        """The camera model (:mod:`toponav.vision.camera_model`), or None without a camera."""
        return None if self.camera is None else self.camera.model

    def observe(self) -> Observation:
        """The observation at the current time; repeated calls return the same one."""
        if self._obs is None:
            scan = self.lidar.scan(self.robot.xyt) if self._k % self.scan_every == 0 else None
            image = None
            if self.camera is not None and self._k % self.image_every == 0:
                bo = self.camera_blackout
                if bo is not None and bo[0] <= self.t < bo[1]:
                    image = np.zeros(self.camera.shape, dtype=np.uint8)
                else:
                    image = self.camera.render(self.robot.xyt)
                    if self.crowd is not None:
                        self.camera.draw_people(image, self.robot.xyt, self.crowd.positions, self.crowd.config.radius)
            self._obs = Observation(t=self.t, odom=self.odometry.pose, scan=scan, image=image)
        return self._obs

    def kidnap(self, pose_world) -> None:
        """Carry the robot to ``pose_world`` ``(3,)``: its odometry does not see it (the wheels did not
        turn), so the navigator must notice from its sensors alone."""
        self.robot.teleport(pose_world)
        self.odometry.reset(self.robot.xyt)
        self._obs = None

    def step(self, cmd: Command) -> None:
        """Apply ``cmd`` for one ``dt``: move the robot, then the people; update the odometry."""
        self.robot.step(cmd, self.dt)
        pose = self.robot.xyt
        if self.crowd is not None:
            self.crowd.step(self.dt, pose, self.robot_spec.radius)
            self._people_traj.append(self.crowd.positions.copy())
        self.odometry.update(pose)
        self._traj.append(pose)
        self._k += 1
        self._obs = None
