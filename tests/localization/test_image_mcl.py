"""Image MCL on a visual map: converges from a global start on a short drive; the core's rules hold."""

from __future__ import annotations

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.types import CameraSpec, RobotSpec
from toponav.localization.image_mcl import ImageMCL, ImageMCLConfig, ImageObservation, weigh_retrievals
from toponav.localization.particle_filter import ParticleFilter
from toponav.localization.visual_map import build_visual_map

FRONT = CameraSpec(kind="pinhole", n_cameras=1, hfov_deg=60.0, width=160, height=120)


@pytest.fixture(scope="module")
def drives():
    """office-comb, a room to the corridor's east end: a teach drive (the map) and a second drive of it."""
    from toponav.eval.scenario import load_scenario
    from toponav.sim.teacher import TeacherConfig, teach
    from toponav.sim.world import World
    from toponav.sim.worlds.catalog import world_path
    from toponav.vision.camera_model import camera_model
    from toponav.vision.features import FeatureExtractor

    sc = load_scenario(world_path("office-comb") / "scenario.yaml")
    places = {k: np.asarray(v.world) for k, v in sc.places.items()}
    world = World(sc.world)
    fx = FeatureExtractor(camera=camera_model(FRONT))
    out = []
    for seed in (0, 1):
        r = teach(world, RobotSpec(camera=FRONT), places, ["office-113", "corridor-east-end"],
                  np.random.default_rng(seed), config=TeacherConfig(camera_every=5))  # fmt: skip
        out.append(r.with_features([fx(im) for im in r.images]))
    return out[0], out[1], build_visual_map(out[0], np.random.default_rng(0))


def _run(vmap, q, rng, start: int, length: float):
    s = q.odometry_travel()
    pf = ImageMCL(vmap, ImageMCLConfig(), rng)
    pf.init_global()
    assert pf.particles[:, :2].std(axis=0).max() > 3.0  # spread over the whole map
    d, e = [], []
    for k in range(start, len(q)):
        if s[k] - s[start] > length:
            break
        pf.update(q.odom[k], q.features[k])
        est = vmap.to_world(pf.estimate()[None, :2])[0]
        d.append(s[k] - s[start])
        e.append(float(np.hypot(*(est - q.truth[k, :2]))))
    return pf, np.array(d), np.array(e)


def test_converges_from_a_global_start(drives):
    _, q, vmap = drives
    s = q.odometry_travel()
    assert s[-1] > 20.0
    for t, start in enumerate(np.searchsorted(s, [0.0, 6.0])):
        pf, d, e = _run(vmap, q, np.random.default_rng(t), int(start), 14.0)
        assert np.all(e[d >= 10.0] < 0.5), (t, e[d >= 10.0].max())
        assert np.median(e[d >= 10.0]) <= 0.3
        assert pf.state == "tracking"


def test_same_seed_same_particles(drives):
    _, q, vmap = drives
    a, _, _ = _run(vmap, q, np.random.default_rng(9), 0, 3.0)
    b, _, _ = _run(vmap, q, np.random.default_rng(9), 0, 3.0)
    np.testing.assert_array_equal(a.particles, b.particles)
    assert isinstance(a, ParticleFilter) and a.n_updates > 0


def test_weights_follow_the_retrieved_images():
    c = ImageMCLConfig()
    poses = np.array([[0.0, 0.0, 0.0], [5.0, 0.0, 0.0]])
    p = np.array([[0.0, 0.0, 0.0], [0.3, 0.0, 0.0], [5.0, 0.0, 0.0], [0.0, 0.0, np.pi], [20.0, 0.0, 0.0]])
    w = weigh_retrievals(p, poses, np.array([0.9, 0.3]), c)
    assert w[0] > w[1] > w[2] > w[4] and w[3] < w[1]
    assert w[4] == pytest.approx(c.floor)  # far from every image: the floor
    lin = weigh_retrievals(p, poses, np.array([0.9, 0.3]), ImageMCLConfig(kernel="linear"))
    assert lin[0] > lin[2] and np.all(lin >= c.floor)


def test_injection_around_the_top_retrievals(drives):
    _, _, vmap = drives
    pf = ImageMCL(vmap, ImageMCLConfig(particles=400, inject_ratio=0.25), np.random.default_rng(0))
    pf.init_pose(vmap.poses[0])
    obs = ImageObservation(np.array([30]), np.array([0.95]), vmap.poses[[30]])
    pf.update(np.zeros(3), obs)
    pf._resample()
    near = np.hypot(*(pf.particles[:, :2] - vmap.poses[30, :2]).T) < 1.5
    assert 0.2 * 400 <= near.sum() <= 0.3 * 400  # the injected quarter


def test_config_errors():
    with pytest.raises(ConfigError, match="kernel"):
        ImageMCLConfig(kernel="box")
    with pytest.raises(ConfigError, match="floor"):
        ImageMCLConfig(floor=2.0)
    with pytest.raises(ConfigError, match="sigma_xy"):
        ImageMCLConfig(sigma_xy=0.0)
