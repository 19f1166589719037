"""A simulated planar lidar: raycasting on the world plus range noise, dropouts and spurious returns."""

from __future__ import annotations

import numpy as np

from toponav.core.se2 import compose
from toponav.core.types import LaserScan, LidarSpec
from toponav.sim._lidar_kernels import corrupt
from toponav.sim.world import World


class LidarSim:
    """Scans a :class:`World` with the beams of a :class:`LidarSpec`.

    The true range of each beam comes from raycasting the world's solid cells
    with :class:`toponav.maps.raycast.Raycaster` (``max_range`` when nothing is
    hit within range; a ray leaving the grid hits nothing, so give worlds a
    solid or unknown border, as the generated ones have), and from the people
    of ``crowd`` when it is given. A beam that hits something gets
    Gaussian noise of standard deviation ``range_noise`` and is clipped to
    ``[min_range, max_range]``; then, independently per beam, it spuriously
    reads ``max_range`` with probability ``max_range_prob`` and drops out
    (NaN) with probability ``dropout_prob``. Every scan draws the same number
    of random numbers whatever the probabilities, so changing one of them
    does not shift the others' noise.

    Parameters
    ----------
    spec
        Beams, field of view, limits, noise and mounting pose.
    world
        The ground truth.
    rng
        Source of the noise.
    crowd
        People (:class:`~toponav.sim.people.Crowd`) the beams also hit; None: nobody.
    """

    def __init__(self, spec: LidarSpec, world: World, rng: np.random.Generator, crowd=None) -> None:
        self.spec = spec
        self.world = world
        self.rng = rng
        self.angles = spec.beam_angles()
        self.angles.setflags(write=False)
        self.T_base_laser = np.asarray(spec.T_base_laser, dtype=np.float64)
        self.T_base_laser.setflags(write=False)
        self._raycaster = world.raycaster
        self._n = int(spec.beams)
        self.crowd = crowd

    def true_ranges(self, T_world_base) -> np.ndarray:
        """Noise-free ranges ``(beams,)`` [m] from ``T_world_base`` ``(3,)``; ``max_range`` on no hit."""
        pose = np.asarray(T_world_base, dtype=np.float64).reshape(1, 3)
        r = self._raycaster.cast_poses(pose, self.angles, self.spec.max_range, self.T_base_laser)
        r = np.array(r, dtype=np.float64).reshape(self._n)
        if self.crowd is not None and len(self.crowd):
            T_world_laser = compose(pose[0], self.T_base_laser)
            hits = self.crowd.cast(T_world_laser[:2], T_world_laser[2] + self.angles, self.spec.max_range)
            np.minimum(r, hits, out=r)
        return r

    def scan(self, T_world_base) -> LaserScan:
        """One noisy scan from the true pose ``T_world_base`` ``(3,)``."""
        s = self.spec
        r = self.true_ranges(T_world_base)
        noise = self.rng.standard_normal(self._n)
        u = self.rng.random((2, self._n))
        corrupt(
            r, noise, u[0], u[1], s.range_noise, s.min_range, s.max_range, s.max_range_prob, s.dropout_prob
        )
        return LaserScan(
            ranges=r,
            angles=self.angles,
            range_min=s.min_range,
            range_max=s.max_range,
            T_base_laser=self.T_base_laser,
        )
