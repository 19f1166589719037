import math

import numpy as np
import pytest

from toponav.core.errors import ConfigError
from toponav.core.se2 import wrap_angle
from toponav.core.types import LaserScan
from toponav.localization.scale_mcl import ScaleMCL, ScaleMCLConfig, scale_scan, virtual_scales
from toponav.maps.grid import GridGeometry, OccupancyGrid
from toponav.maps.raycast import Raycaster

RES = 0.05
PHI = 0.3
BEAMS = np.linspace(-np.pi, np.pi, 181)[:-1]


def _rot(t: float) -> np.ndarray:
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, -s], [s, c]])


def _fill(occ: np.ndarray, x0: float, x1: float, y0: float, y1: float) -> None:
    occ[int(round(y0 / RES)) : int(round(y1 / RES)), int(round(x0 / RES)) : int(round(x1 / RES))] = True


def _box(occ: np.ndarray, w: float, h: float, t: float = 0.15) -> None:
    _fill(occ, 0, w, 0, t)
    _fill(occ, 0, w, h - t, h)
    _fill(occ, 0, t, 0, h)
    _fill(occ, w - t, w, 0, h)


def one_room() -> OccupancyGrid:
    """6 m x 4 m with a box in a corner."""
    occ = np.zeros((int(4.0 / RES), int(6.0 / RES)), dtype=bool)
    _box(occ, 6.0, 4.0)
    _fill(occ, 4.6, 5.2, 0.5, 1.0)
    return OccupancyGrid.from_masks(occ, RES)


def two_rooms_corridor() -> OccupancyGrid:
    """12 m x 6 m: room A (x < 4.5), a 1.2 m corridor at y in [2.4, 3.6], room B (x > 7.5)."""
    occ = np.zeros((int(6.0 / RES), int(12.0 / RES)), dtype=bool)
    _box(occ, 12.0, 6.0)
    _fill(occ, 4.5, 7.5, 0.0, 2.4)
    _fill(occ, 4.5, 7.5, 3.6, 6.0)
    _fill(occ, 1.0, 1.6, 4.0, 4.5)  # box in room A
    _fill(occ, 0.0, 2.0, 2.6, 2.75)  # partial wall in room A
    _fill(occ, 9.5, 9.9, 1.2, 1.6)  # pillar in room B
    _fill(occ, 10.5, 12.0, 3.9, 4.05)  # partial wall in room B
    return OccupancyGrid.from_masks(occ, RES)


class Sketch:
    """The world drawn with a constant metric: ``p_s = R(phi) diag(sa, sb) p_w + t``."""

    def __init__(self, world: OccupancyGrid, sa: float, sb: float, phi: float = PHI) -> None:
        self.A = _rot(phi) @ np.diag([sa, sb])
        self.phi = phi
        h, w = world.shape[0] * RES, world.shape[1] * RES
        corners = np.array([[0, 0], [w, 0], [0, h], [w, h]]) @ self.A.T
        self.t = 0.5 - corners.min(axis=0)
        size = corners.max(axis=0) - corners.min(axis=0) + 1.0
        geo = GridGeometry(RES, (0.0, 0.0, 0.0), (int(size[1] / RES), int(size[0] / RES)))
        rc = np.stack(np.meshgrid(np.arange(geo.rows), np.arange(geo.cols), indexing="ij"), -1).reshape(-1, 2)
        pw = (geo.cell_to_world(rc) - self.t) @ np.linalg.inv(self.A).T
        cells = world.geometry.world_to_cell(pw)
        inside = world.geometry.contains(cells)
        occ = np.zeros(rc.shape[0], dtype=bool)
        occ[inside] = world.occupied[cells[inside, 0], cells[inside, 1]]
        self.grid = OccupancyGrid.from_masks(occ.reshape(geo.shape), RES)

    def pose(self, p_world: np.ndarray) -> np.ndarray:
        p = np.asarray(p_world, dtype=np.float64)
        return np.array([*(self.A @ p[:2] + self.t), float(wrap_angle(p[2] + self.phi))])


def _scan(caster: Raycaster, pose, rng, max_range: float = 8.0) -> LaserScan:
    r = caster.cast_poses(pose, BEAMS, max_range)
    r = np.where(r < max_range, r + rng.normal(0.0, 0.01, r.shape), r)
    return LaserScan(ranges=r, angles=BEAMS.copy(), range_min=0.05, range_max=max_range)


def test_gamma_noise_keeps_the_mean_scale():
    # No scan has measured an axis yet: the full noise only with unobserved_scale_noise = 1.
    cfg = ScaleMCLConfig(
        particles=20000, scale_sigma=0.05, unobserved_scale_noise=1.0, alphas=(0, 0, 0, 0), init_scale_std=0.0
    )
    grid = one_room()
    mcl = ScaleMCL(grid, cfg, np.random.default_rng(0), direction=PHI)
    mcl.init_pose([3.0, 2.0, 0.0], [0.0, 0.0, 0.0], scales=(1.2, 0.9))
    assert np.all(mcl.particles[:, 3] == 1.2) and np.all(mcl.particles[:, 4] == 0.9)
    mcl.update(np.zeros(3), None)
    mcl.update(np.array([0.2, 0.0, 0.0]), None)  # one motion step of 4 x update_min_d, no scan
    ratio = mcl.particles[:, 3:] / np.array([1.2, 0.9])
    assert np.all(np.abs(ratio.mean(axis=0) - 1.0) < 0.01)
    # The variance grows with the distance travelled: 4 x sigma^2 over 4 x update_min_d.
    assert np.all(np.abs(ratio.var(axis=0) / (4 * 0.05**2) - 1.0) < 0.1)
    # Noise-free motion: x moves by M rot(theta) d, theta unchanged.
    expect = np.array([3.0, 2.0]) + _rot(PHI) @ np.diag([1.2, 0.9]) @ _rot(PHI).T @ [0.2, 0.0]
    p = mcl.particles
    assert np.allclose(p[:, :2], expect, atol=1e-12)  # the scales before the step
    assert np.all(p[:, 2] == 0.0)


def test_scale_scan_matches_the_formula():
    rng = np.random.default_rng(1)
    z = rng.uniform(-3, 3, (7, 2))
    pose = np.array([1.0, -2.0, 0.7])
    a, b, phi = 1.4, 0.7, -0.4
    R = _rot(phi)
    expect = pose[:2] + (R @ np.diag([a, b]) @ R.T @ _rot(pose[2]) @ z.T).T
    assert np.allclose(scale_scan(z, pose, a, b, phi), expect)
    # Unit scales: the rigid transform, whatever the direction.
    assert np.allclose(scale_scan(z, pose, 1.0, 1.0, 2.0), pose[:2] + z @ _rot(pose[2]).T)


def test_field_kernel_matches_a_reference_on_a_rotated_grid_with_unknown_cells():
    base = one_room()
    unknown = np.zeros(base.shape, dtype=bool)
    unknown[:, :20] = True
    grid = OccupancyGrid.from_masks(base.occupied, RES, origin=(-1.0, 0.5, 0.4), unknown=unknown)
    cfg = ScaleMCLConfig(particles=50, sigma_hit=0.3, z_rand=0.2)
    mcl = ScaleMCL(grid, cfg, np.random.default_rng(0), direction=-0.7)
    rng = np.random.default_rng(5)
    parts = np.column_stack(
        [rng.uniform(-2, 6, 50), rng.uniform(0, 6, 50), rng.uniform(-np.pi, np.pi, 50), rng.uniform(0.5, 2.0, (50, 2))]
    )
    scan = _scan(Raycaster(base), np.array([3.0, 2.0, 0.0]), rng, max_range=6.0)
    ends = scan.points_base()[::3]
    got = mcl.field_loglik(parts, scan, ends)
    dist = mcl.field.dist.astype(np.float64)
    rand = cfg.z_rand / scan.range_max
    for i, p in enumerate(parts):
        z = scale_scan(ends, p[:3], p[3], p[4], -0.7)
        rc = grid.geometry.world_to_cell(z)
        inside = grid.geometry.contains(rc)
        # Off the grid and on an unknown cell (outside the drawing): the random term alone (field_scoring).
        d = np.full(len(z), cfg.max_dist)
        d[inside] = dist[rc[inside, 0], rc[inside, 1]]
        lp = np.log(cfg.z_hit * np.exp(-(d**2) / (2 * cfg.sigma_hit**2)) + rand)
        lp[~inside] = math.log(rand)
        lp[inside] = np.where(grid.unknown[rc[inside, 0], rc[inside, 1]], math.log(rand), lp[inside])
        assert got[i] == pytest.approx(lp.sum(), abs=1e-9)
    assert np.ptp(got) > 1.0  # the particles differ
    # Some end points fell on unknown cells near a wall (where they read the random term).
    z = np.concatenate([scale_scan(ends, p[:3], p[3], p[4], -0.7) for p in parts])
    rc = grid.geometry.world_to_cell(z)
    rc = rc[grid.geometry.contains(rc)]
    near = grid.unknown[rc[:, 0], rc[:, 1]] & (dist[rc[:, 0], rc[:, 1]] < 0.3)
    assert near.sum() > 10


@pytest.mark.parametrize("p_world", [(2.0, 2.0, 0.2), (3.5, 1.6, -2.0), (1.2, 2.8, 1.4)])
def test_virtual_scales_recover_a_known_scaling(p_world):
    world = one_room()
    sk = Sketch(world, 1.3, 0.8)
    scan = _scan(Raycaster(world), np.array(p_world), np.random.default_rng(2))
    rc = Raycaster(sk.grid, sk.grid.occupied)
    a, b = virtual_scales(rc, sk.pose(p_world), scan, PHI)
    assert a is not None and b is not None
    assert abs(a / 1.3 - 1.0) < 0.03 and abs(b / 0.8 - 1.0) < 0.03
    # The paper's plain eq. 8 (rays along the beams, every beam on both axes) mixes b into a.
    a1, _ = virtual_scales(rc, sk.pose(p_world), scan, PHI, iterations=1, max_normal_angle=None)
    assert abs(a1 / 1.3 - 1.0) > 0.03
    # The axes follow the direction: a quarter turn swaps them.
    b2, a2 = virtual_scales(rc, sk.pose(p_world), scan, PHI + math.pi / 2)
    assert abs(a2 / 1.3 - 1.0) < 0.03 and abs(b2 / 0.8 - 1.0) < 0.03


def test_virtual_scales_skip_an_axis_without_walls_across_it():
    # A corridor along x, its ends out of range: nothing measures the scale along it.
    occ = np.zeros((int(3.0 / RES), int(40.0 / RES)), dtype=bool)
    _fill(occ, 0, 40, 0, 0.15)
    _fill(occ, 0, 40, 2.85, 3.0)
    world = OccupancyGrid.from_masks(occ, RES)
    sk = Sketch(world, 1.2, 0.9, phi=0.0)
    scan = _scan(Raycaster(world), np.array([20.0, 1.5, 0.0]), np.random.default_rng(3))
    a, b = virtual_scales(Raycaster(sk.grid, sk.grid.occupied), sk.pose([20.0, 1.5, 0.0]), scan, 0.0)
    assert a is None
    assert b is not None and abs(b / 0.9 - 1.0) < 0.03


def test_an_unobserved_scale_holds_its_last_observed_value_along_a_corridor(drive):
    """A 30 m corridor drawn 1.3 times too long: the end wall measures ``a`` at the start, then
    nothing does for 20 m (the far end stays out of the 8 m range). With the scale noise of an
    observed axis there (``unobserved_scale_noise=1``), the particles' ``a`` does a neutral random
    walk that resampling turns into a walk of the estimate, downwards on average (a Gamma step's
    median is below 1): 0.68-0.84 of its last measured value after 20 m on seeds 0-5. Held
    (the default 0.1), it ends within 3 %."""
    occ = np.zeros((int(2.4 / RES), int(30.0 / RES)), dtype=bool)
    _fill(occ, 0, 30, 0, 0.15)
    _fill(occ, 0, 30, 2.25, 2.4)
    _fill(occ, 0, 0.15, 0, 2.4)
    _fill(occ, 29.85, 30, 0, 2.4)
    world = OccupancyGrid.from_masks(occ, RES)
    sk = Sketch(world, 1.3, 0.9, phi=0.0)
    for seed in range(3):
        d = drive(world, [(1.0, 1.2), (21.0, 1.2)], np.random.default_rng(seed), step=0.05, odom_noise=0.02)
        mcl = ScaleMCL(sk.grid, ScaleMCLConfig(particles=1000), np.random.default_rng(seed + 100), direction=0.0)
        mcl.init_pose(sk.pose(d.truth[0]), [0.05, 0.05, 0.02], scan=d.scans[0])
        last_seen, unobserved = None, 0
        for odom, scan in zip(d.odom, d.scans):
            mcl.update(odom, scan)
            if mcl.virtual_measurement()[0] is None:
                unobserved += 1
                if last_seen is None:
                    last_seen = float(mcl.estimate()[3])
        assert last_seen is not None and abs(last_seen / 1.3 - 1.0) < 0.1
        assert unobserved > 0.75 * len(d.scans)  # the end wall is out of range for most of the drive
        a = float(mcl.estimate()[3])
        assert abs(a / last_seen - 1.0) < 0.1, f"seed {seed}: a went from {last_seen:.3f} to {a:.3f}"


TOUR = [(1.5, 1.5), (3.5, 3.0), (9.0, 3.0), (10.5, 4.6)]


def _run(drive, seed: int, cfg: ScaleMCLConfig, scales=None):
    """Drive ~10 m through the world; the filter runs on its sketch ``diag(1.25, 0.85)`` at ``PHI``."""
    world = two_rooms_corridor()
    sk = Sketch(world, 1.25, 0.85)
    d = drive(world, TOUR, np.random.default_rng(seed), step=0.05, odom_noise=0.02)
    mcl = ScaleMCL(sk.grid, cfg, np.random.default_rng(seed + 100), direction=PHI)
    a0, b0 = mcl.init_pose(sk.pose(d.truth[0]), [0.05, 0.05, 0.02], scan=d.scans[0], scales=scales)
    travelled = 0.0
    rows = []
    for k, (truth, odom, scan) in enumerate(zip(d.truth, d.odom, d.scans)):
        if k:
            travelled += float(np.hypot(*(truth[:2] - d.truth[k - 1][:2])))
        mcl.update(odom, scan)
        est = mcl.estimate()
        ts = sk.pose(truth)
        rows.append((travelled, float(np.hypot(*(est[:2] - ts[:2]))), est[3] / 1.25 - 1.0, est[4] / 0.85 - 1.0))
    return mcl, (a0, b0), np.array(rows)


def test_tracks_pose_and_scales_on_a_scaled_sketch(drive):
    mcl, (a0, b0), rows = _run(drive, 0, ScaleMCLConfig())
    assert abs(a0 / 1.25 - 1.0) < 0.05 and abs(b0 / 0.85 - 1.0) < 0.05
    assert rows[-1, 0] > 8.0
    late = rows[rows[:, 0] >= 5.0]
    assert np.median(np.abs(late[:, 2])) <= 0.10 and np.median(np.abs(late[:, 3])) <= 0.10
    assert np.max(rows[:, 1]) < 0.3
    assert mcl.n_updates > 100


def test_the_scaled_likelihood_field_alone_finds_the_scales(drive):
    # No Laplace term, unit initial scales: only the field on the scaled scans pulls them.
    cfg = ScaleMCLConfig(laplace_scale=(1e9, 1e9), init_scale_std=0.2)
    _, (a0, b0), rows = _run(drive, 1, cfg, scales=(1.0, 1.0))
    assert (a0, b0) == (1.0, 1.0)
    late = rows[rows[:, 0] >= 5.0]
    assert np.median(np.abs(late[:, 2])) <= 0.10 and np.median(np.abs(late[:, 3])) <= 0.10
    assert np.median(late[:, 1]) < 0.1


def test_same_seed_same_particles(drive):
    cfg = ScaleMCLConfig(particles=300)
    world = two_rooms_corridor()
    sk = Sketch(world, 1.25, 0.85)
    d = drive(world, TOUR[:2], np.random.default_rng(4), step=0.05, odom_noise=0.02)
    out = []
    for _ in range(2):
        mcl = ScaleMCL(sk.grid, cfg, np.random.default_rng(7), direction=PHI)
        mcl.init_pose(sk.pose(d.truth[0]), [0.05, 0.05, 0.02], scan=d.scans[0])
        for odom, scan in zip(d.odom[:30], d.scans[:30]):
            mcl.update(odom, scan)
        out.append((mcl.particles.copy(), mcl.weights.copy(), mcl.virtual_measurement()))
    assert np.array_equal(out[0][0], out[1][0]) and np.array_equal(out[0][1], out[1][1])
    assert out[0][2] == out[1][2]


def test_update_waits_for_motion_and_needs_an_initial_pose():
    grid = one_room()
    mcl = ScaleMCL(grid, ScaleMCLConfig(particles=100), np.random.default_rng(0), direction=0.0)
    scan = _scan(Raycaster(grid), np.array([2.0, 2.0, 0.0]), np.random.default_rng(0))
    with pytest.raises(ConfigError):
        mcl.update(np.zeros(3), scan)
    mcl.init_pose([2.0, 2.0, 0.0], [0.02, 0.02, 0.01], scan=scan)
    assert mcl.update(np.zeros(3), scan)  # the first scan always updates
    assert not mcl.update(np.array([0.01, 0.0, 0.0]), scan)
    assert mcl.update(np.array([0.06, 0.0, 0.0]), scan)
    est = mcl.estimate()
    assert est.shape == (5,) and np.hypot(est[0] - 2.06, est[1] - 2.0) < 0.1
    assert abs(est[3] - 1.0) < 0.1 and abs(est[4] - 1.0) < 0.1
    a, b = mcl.virtual_measurement()
    assert a is not None and abs(a - 1.0) < 0.05 and b is not None and abs(b - 1.0) < 0.05


@pytest.mark.parametrize(
    "kw",
    [
        {"particles": 0},
        {"max_beams": 2.5},
        {"sigma_hit": 0.0},
        {"z_rand": 0.0},
        {"temperature": -1.0},
        {"alphas": (0.1, 0.1, 0.1)},
        {"alphas": (0.1, -0.1, 0.1, 0.1)},
        {"laplace_scale": (0.1, 0.0)},
        {"min_scale": 2.0, "max_scale": 1.0},
        {"scale_sigma": float("nan")},
        {"resample_ess_ratio": 1.5},
        {"max_normal_angle": 2.0},
    ],
)
def test_config_validation(kw):
    with pytest.raises(ConfigError):
        ScaleMCLConfig(**kw)


def test_rejects_bad_inputs():
    grid = one_room()
    with pytest.raises(ConfigError):
        ScaleMCL(grid, object(), np.random.default_rng(0), direction=0.0)  # type: ignore[arg-type]
    mcl = ScaleMCL(grid, ScaleMCLConfig(particles=10), np.random.default_rng(0), direction=0.0)
    with pytest.raises(ConfigError):
        mcl.init_pose([1.0, 2.0], [0.1, 0.1, 0.1])
    with pytest.raises(ConfigError):
        mcl.init_pose([1.0, 2.0, 0.0], [0.1, 0.1, 0.1], scales=(0.0, 1.0))


def test_the_filter_says_tracking_on_the_right_pose_and_not_on_a_wrong_one(drive):
    """The scaled scan's fit at the estimate: a right pose explains the drawing, a pose in the other
    room (its scans still coming from room A) does not, and the state says so within a few updates."""
    world = two_rooms_corridor()
    sk = Sketch(world, 1.25, 0.85)
    d = drive(world, TOUR[:2], np.random.default_rng(3), step=0.05, odom_noise=0.02)
    # No motion or scale noise: the wrong filter stays wrong (with it, the five degrees of freedom let
    # the scan fit some of room B's walls, and the test would be about where it drifts to).
    cfg = ScaleMCLConfig(particles=300, alphas=(0.0, 0.0, 0.0, 0.0), scale_sigma=0.0, init_scale_std=0.0)
    good = ScaleMCL(sk.grid, cfg, np.random.default_rng(1), direction=PHI)
    bad = ScaleMCL(sk.grid, cfg, np.random.default_rng(1), direction=PHI)
    good.init_pose(sk.pose(d.truth[0]), [0.0, 0.0, 0.0], scales=(1.25, 0.85))
    wrong = sk.pose(d.truth[0] + np.array([8.5, 1.0, 1.5]))  # in room B, turned
    bad.init_pose(wrong, [0.0, 0.0, 0.0], scales=(1.25, 0.85), free_only=True)
    assert good.state.value == "uncertain"  # no evidence yet
    for odom, scan in zip(d.odom[:40], d.scans[:40]):
        good.update(odom, scan)
        bad.update(odom, scan)
    assert good.state.value == "tracking" and good.monitor.median_fit() > 0.7
    # Not "lost" (median fit below 0.25): with two free scales a wrong pose in a box room still
    # explains about 0.4 of the beams, which is why the navigator does not re-localize on this alone.
    assert bad.state.value != "tracking" and bad.monitor.median_fit() < 0.5
    # A re-initialisation forgets the evidence; resize keeps the posterior.
    bad.init_pose(wrong, [1.0, 1.0, 0.5], scales=(1.25, 0.85), particles=3000, scale_std=0.3, free_only=True)
    assert bad.n_particles == 3000 and bad.state.value == "uncertain"
    cells = sk.grid.geometry.world_to_cell(bad.particles[:, :2])
    assert sk.grid.free[cells[:, 0], cells[:, 1]].all()
    bad.resize(500)
    assert bad.n_particles == 500


def _corridor_with_doors(length: float, stretch) -> OccupancyGrid:
    """A 2.4 m corridor ``length`` m long with 0.9 m doors 3.5-6 m apart (not evenly, so that no
    shift by one door fits as well) into 1.5 m alcoves, drawn through ``stretch`` (world x -> drawn
    x, increasing; y unchanged)."""
    xs = np.array([0.0, 0.15, length - 0.15, length])
    doors = np.array([4.0, 8.5, 14.0, 17.5, 23.5])
    width = float(stretch(np.array([length]))[0]) + 0.5
    occ = np.zeros((int(4.2 / RES), int(width / RES)), dtype=bool)
    rows, cols = np.mgrid[0 : occ.shape[0], 0 : occ.shape[1]]
    # Each drawn cell's world x, by inverting the stretch on a fine lattice.
    lattice = np.linspace(0.0, length, 20001)
    wx = np.interp((cols + 0.5) * RES, stretch(lattice), lattice, left=-1.0, right=length + 1.0)
    wy = (rows + 0.5) * RES
    inside = (wx >= 0) & (wx <= length)
    wall = inside & ((wy < 0.15) | ((wy >= 2.25) & (wy < 2.4)) | (wx < xs[1]) | (wx >= xs[2]))
    alcove_back = inside & (wy >= 3.75) & (wy < 3.9)
    for d in doors:
        door = (wx >= d) & (wx < d + 0.9)
        wall &= ~(door & (wy >= 2.25) & (wy < 2.4))
        side = ((wx >= d - 0.15) & (wx < d)) | ((wx >= d + 0.9) & (wx < d + 1.05))
        wall |= inside & side & (wy >= 2.25) & (wy < 3.9)
        wall |= alcove_back & (wx >= d - 0.15) & (wx < d + 1.05)
    return OccupancyGrid.from_masks(wall, RES)


def test_a_scale_that_steps_mid_corridor_is_followed_through_the_doors_it_passes(drive):
    """The first 10 m of a 30 m corridor drawn to scale, the rest 1.3 times too long, a door every
    few metres and no end wall in range after the step. Held still (no jumps, no pull), the along-corridor
    scale stays at its measured 1.0 and the estimate falls metres behind the truth; with scale jumps
    the particles that stepped to ~1.3 keep up and the doors keep them."""

    def stretch(x):
        return np.where(x < 10.0, x, 10.0 + 1.3 * (x - 10.0))

    world = _corridor_with_doors(30.0, lambda x: x)
    sketch = _corridor_with_doors(30.0, stretch)
    errors = {}
    for name, cfg in {
        "held": ScaleMCLConfig(particles=1000),
        "jumps": ScaleMCLConfig(particles=1000, scale_jump_rate=0.1, scale_reversion=0.1),
    }.items():
        for seed in range(2):
            d = drive(world, [(1.0, 1.2), (27.0, 1.2)], np.random.default_rng(seed), step=0.05, odom_noise=0.02)
            mcl = ScaleMCL(sketch, cfg, np.random.default_rng(seed + 100), direction=0.0)
            t0 = d.truth[0]
            mcl.init_pose(np.array([float(stretch(np.array([t0[0]]))[0]), t0[1], t0[2]]), [0.05, 0.05, 0.02],
                          scan=d.scans[0])  # fmt: skip
            for odom, scan in zip(d.odom, d.scans):
                mcl.update(odom, scan)
            est, truth = mcl.estimate(), d.truth[-1]
            errors[name, seed] = float(np.hypot(est[0] - stretch(np.array([truth[0]]))[0], est[1] - truth[1]))
    assert all(errors["jumps", s] < 0.5 for s in range(2)), errors
    assert all(errors["held", s] > 1.0 for s in range(2)), errors


def test_a_virtual_measurement_is_taken_only_where_the_scan_fits():
    """``virtual_min_fit``: eq. 8 raytraced from a pose where the scan does not fit the drawing measures
    some other place's scale; with the gate that measurement is not used, at the right pose it is."""
    world = two_rooms_corridor()
    sk = Sketch(world, 1.25, 0.85)
    caster = Raycaster(world, world.occupied)
    rng = np.random.default_rng(3)
    here, elsewhere = np.array([2.0, 1.5, 0.2]), np.array([10.0, 3.0, 0.2])
    for fit_gate, pose, measured in ((0.5, here, True), (0.5, elsewhere, False), (0.0, elsewhere, True)):
        cfg = ScaleMCLConfig(particles=200, virtual_min_fit=fit_gate, init_scale_std=0.0)
        mcl = ScaleMCL(sk.grid, cfg, np.random.default_rng(0), direction=PHI)
        # The filter believes it is ``here``; the scan is taken at ``pose``.
        mcl.init_pose(sk.pose(here), [0.01, 0.01, 0.005], scales=(1.25, 0.85))
        mcl.update(np.zeros(3), _scan(caster, pose, rng))
        got = mcl.virtual_measurement()
        assert (got != (None, None)) is measured, (fit_gate, pose, got)
