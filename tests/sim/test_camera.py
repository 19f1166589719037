"""The simulated camera: geometry of the 2.5D renderer, determinism, lighting, the simulator hookup."""

from __future__ import annotations

import math

import numpy as np
import pytest

from toponav.core.errors import ConfigError, ScenarioError
from toponav.core.types import CameraSpec, Command, LightingSpec, RobotSpec
from toponav.maps.grid import OccupancyGrid
from toponav.maps.raycast import Raycaster
from toponav.sim import _camera_kernels as K
from toponav.sim.camera import DAYLIGHT, CameraSim, with_lighting
from toponav.sim.simulator import Simulator
from toponav.sim.textures import layout_walls, texture_atlas
from toponav.sim.world import World
from toponav.vision.camera_model import CylindricalCamera, PinholeRing, camera_model

RES = 0.05
SMALL = CameraSpec(width=128, height=32, lighting=LightingSpec(noise_std=0.0))


def _room() -> World:
    # 8 m x 5 m room, walls 0.1 m thick, a 1 m x 1 m pillar at (5.5, 2.5)
    occ = np.zeros((100, 160), dtype=bool)
    occ[:2, :] = occ[-2:, :] = True
    occ[:, :2] = occ[:, -2:] = True
    occ[40:60, 100:120] = True
    return World(OccupancyGrid.from_masks(occ, RES))


@pytest.fixture(scope="module")
def room() -> World:
    return _room()


def test_camera_model_round_trip():
    for model in (CylindricalCamera(128, 32, 60.0), PinholeRing(5, 32, 24, 72.0, 50.0)):
        rng = np.random.default_rng(0)
        x = rng.uniform(0, model.width - 1, 200)
        y = rng.uniform(0, model.height - 1, 200)
        b, el = model.pixel_to_ray(x, y)
        x2, y2, ok = model.ray_to_pixel(b, el)
        assert ok.all()
        dx = (x2 - x + model.width / 2) % model.width - model.width / 2
        assert np.max(np.abs(dx)) < 1e-6 and np.max(np.abs(y2 - y)) < 1e-6


def test_panorama_bearing_convention():
    m = CylindricalCamera(512, 128, 60.0)
    # straight ahead in the middle, left of the robot on the left, behind at the edges
    assert abs(float(m.bearing(255.5))) < 1e-12
    assert m.bearing(128 - 0.5) == pytest.approx(math.pi / 2)
    assert abs(abs(float(m.bearing(-0.5))) - math.pi) < 1e-12
    _, el = m.pixel_to_ray(0.0, -0.5)  # the top edge of the image
    assert el == pytest.approx(math.radians(30.0))


def test_pinhole_ring_forward_camera_in_the_middle():
    spec = CameraSpec(kind="pinhole", n_cameras=5, width=5 * 32, height=24)
    m = camera_model(spec)
    assert isinstance(m, PinholeRing) and m.shape == (24, 160)
    assert np.allclose(np.degrees(m.yaws()), [144, 72, 0, -72, -144])
    assert abs(float(m.bearing(2 * 32 + m.cx))) < 1e-12
    # bearings decrease from left to right inside each camera
    assert np.all(np.diff(m.column_bearings()[:32]) < 0)


def test_column_distances_match_the_lidar_raycaster(room):
    cam = CameraSim(SMALL, room, np.random.default_rng(0))
    pose = np.array([2.3, 1.7, 0.4])
    dist, face, panel = cam.columns(pose)
    rc = Raycaster(room.grid, solid=room.solid)
    ref = rc.cast(pose[:2], pose[2] + cam.model.column_bearings(), 30.0)
    assert np.all(face >= 0) and np.all(panel >= 0)
    assert np.allclose(dist, ref, atol=1e-9)


def test_wall_pixels_are_where_the_projection_puts_them(room):
    """Changing only the wall pictures changes only pixels inside each column's predicted wall band."""
    pose = np.array([3.0, 2.5, 0.0])
    a = CameraSim(SMALL, room, np.random.default_rng(0))
    b = CameraSim(CameraSpec(**{**SMALL.__dict__, "texture_seed": 7}), room, np.random.default_rng(0))
    ia, ib = a.render(pose).astype(int), b.render(pose).astype(int)
    dist, _, _ = a.columns(pose)
    m = a.model
    rows = np.arange(m.height)[:, None]
    top = m.cy - m.f * (SMALL.wall_height - SMALL.mount_height) / dist
    bot = m.cy + m.f * SMALL.mount_height / dist
    inside = (rows >= top[None, :] + 1) & (rows <= bot[None, :] - 1)
    outside = (rows < top[None, :] - 1) | (rows > bot[None, :] + 1)
    changed = np.any(ia != ib, axis=2)
    assert not changed[outside].any()
    assert changed[inside].mean() > 0.5


def test_nearer_wall_is_taller(room):
    cam = CameraSim(SMALL, room, np.random.default_rng(0))
    far, _, _ = cam.columns([1.0, 2.5, 0.0])  # pillar face at x = 5.0 straight ahead
    near, _, _ = cam.columns([4.0, 2.5, 0.0])
    mid = cam.model.width // 2
    b = cam.model.column_bearings()[mid]
    assert far[mid] == pytest.approx(4.0 / math.cos(b), abs=1e-9)
    assert near[mid] == pytest.approx(1.0 / math.cos(b), abs=1e-9)
    # the wall band spans f * wall_height / d rows: four times taller from four times closer
    band = cam.model.f * SMALL.wall_height / np.array([far[mid], near[mid]])
    assert band[1] == pytest.approx(4.0 * band[0])


def test_render_is_deterministic_and_noise_comes_from_the_rng(room):
    spec = CameraSpec(width=64, height=16)
    pose = [2.0, 2.0, 1.0]
    a = CameraSim(spec, room, np.random.default_rng(3)).render(pose)
    b = CameraSim(spec, room, np.random.default_rng(3)).render(pose)
    c = CameraSim(spec, room, np.random.default_rng(4)).render(pose)
    assert a.shape == (16, 64, 3) and a.dtype == np.uint8
    assert np.array_equal(a, b)
    assert not np.array_equal(a, c)
    diff = a.astype(float) - c.astype(float)
    assert 1.0 < diff.std() < 5.0  # two frames of std-2 noise differ by about 2 * sqrt(2)
    quiet = CameraSpec(width=64, height=16, lighting=LightingSpec(noise_std=0.0))
    q1 = CameraSim(quiet, room, np.random.default_rng(3)).render(pose)
    q2 = CameraSim(quiet, room, np.random.default_rng(4)).render(pose)
    assert np.array_equal(q1, q2)


def test_gain_gamma_and_sunlight(room):
    cam = CameraSim(SMALL, room, np.random.default_rng(0))
    pose = [3.0, 2.5, 0.0]
    base = cam.render(pose).astype(float)
    dark = cam.render(pose, lighting=LightingSpec(gain=0.5, noise_std=0.0)).astype(float)
    assert dark.mean() < 0.6 * base.mean()
    gam = cam.render(pose, lighting=LightingSpec(gamma=1.5, noise_std=0.0)).astype(float)
    assert gam.mean() < base.mean()
    sun = cam.render(pose, lighting=LightingSpec(sun=1.0, noise_std=0.0)).astype(float)
    lit = sun.sum(axis=2) > base.sum(axis=2) + 30
    floor = np.arange(SMALL.height) > cam.model.cy + 2
    assert lit[floor].any() and not lit.all()


def test_walls_cast_shadows():
    world = _room()
    solid = np.ascontiguousarray(world.solid, dtype=np.uint8)
    lay = layout_walls(world.solid, RES)
    rows, cols = solid.shape
    face = np.zeros((4, rows, cols), np.float32)
    floor = np.zeros((rows, cols), np.float32)
    K.sun_maps(solid, lay.face_panel, 1.0, 0.0, 1000.0, face, floor)  # sun towards +x
    # the free run towards +x from a cell centre ends at the pillar (x = 5.0 m) or the east wall
    assert floor[50, 90] == pytest.approx(9.5, abs=1e-6)  # cell centre x = 4.525 m, pillar at 5.0 m
    assert floor[10, 90] == pytest.approx(158 - 90.5, abs=1e-6)
    # faces turned away from the sun get no direct light
    assert np.all(face[0][lay.face_panel[0] >= 0] == 0.0)


def test_wall_layout_is_deterministic_per_world_and_seed(room):
    a = layout_walls(room.solid, RES, seed=0)
    b = layout_walls(room.solid, RES, seed=0)
    c = layout_walls(room.solid, RES, seed=1)
    assert np.array_equal(a.face_panel, b.face_panel) and np.array_equal(a.panels, b.panels)
    assert not np.array_equal(a.panels, c.panels)
    assert a.count > 8
    n_tex = texture_atlas().count
    assert n_tex >= 20 and np.all(a.panels[:, K.PN_TEX] < n_tex)
    # every wall face that free space can see has a panel, panels only there
    solid = room.solid
    seen = solid[:, 1:] & ~solid[:, :-1]
    assert np.array_equal(a.face_panel[0][:, 1:] >= 0, seen)


def test_pinhole_ring_renders(room):
    spec = CameraSpec(kind="pinhole", n_cameras=4, width=4 * 24, height=24)
    cam = CameraSim(spec, room, np.random.default_rng(0))
    img = cam.render([2.0, 2.0, 0.0])
    assert img.shape == (24, 96, 3)
    assert img.std() > 5


def test_bad_camera_specs():
    with pytest.raises(ConfigError):
        CameraSpec(kind="fisheye")
    with pytest.raises(ConfigError):
        CameraSpec(mount_height=3.0, wall_height=2.5)
    with pytest.raises(ConfigError):
        CameraSpec(kind="pinhole", n_cameras=3, width=100)
    with pytest.raises(ConfigError):
        LightingSpec(sun_elevation_deg=90.0)
    with pytest.raises(ConfigError):
        with_lighting(CameraSpec(), gain=-1.0)


def test_simulator_observations_carry_images_without_changing_other_noise(room):
    plain = RobotSpec()
    with_cam = RobotSpec(camera=CameraSpec(width=64, height=16))
    sims = [Simulator(room, spec, [2.0, 2.0, 0.0], np.random.default_rng(5)) for spec in (plain, with_cam)]
    for _ in range(5):
        for s in sims:
            s.step(Command(0.3, 0.2))
    o0, o1 = sims[0].observe(), sims[1].observe()
    assert o0.image is None and o1.image.shape == (16, 64, 3)
    assert np.array_equal(o0.odom, o1.odom)
    assert np.array_equal(o0.scan.ranges, o1.scan.ranges, equal_nan=True)
    assert sims[1].camera_model.shape == (16, 64)
    assert o1 is sims[1].observe()  # one observation per step


def test_daylight_preset_differs_from_nominal(room):
    cam = CameraSim(SMALL, room, np.random.default_rng(0))
    a = cam.render([3.0, 2.5, 0.0]).astype(float)
    b = cam.render([3.0, 2.5, 0.0], lighting=DAYLIGHT).astype(float)
    assert np.abs(a - b).mean() > 5.0


def test_scenario_camera_block(tmp_path):
    from toponav.eval.scenario import load_scenario
    from toponav.sim.worlds import export_world

    path = export_world("office-loop", tmp_path / "w")
    text = path.read_text()
    text = text.replace(
        "lidar: {beams: 360, fov_deg: 270, max_range: 10.0}",
        "lidar: {beams: 360, fov_deg: 270, max_range: 10.0}\n  camera: {width: 256, height: 64, "
        "lighting: {gain: 0.8, sun: 0.5}}",
    )
    assert "camera:" in text
    path.write_text(text)
    sc = load_scenario(path)
    cam = sc.robot.camera
    assert isinstance(cam, CameraSpec) and (cam.width, cam.height) == (256, 64)
    assert cam.lighting.gain == 0.8 and cam.lighting.sun == 0.5 and cam.vfov_deg == 60.0
    path.write_text(text.replace("width: 256", "widht: 256"))
    with pytest.raises(ScenarioError, match="camera"):
        load_scenario(path)
