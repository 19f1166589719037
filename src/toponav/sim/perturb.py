"""A ground-truth world derived from a floor plan, differing from it as real buildings do.

:func:`perturb_plan` takes an architectural plan (an
:class:`~toponav.maps.grid.OccupancyGrid` in the plan frame), the named
places and the routes a robot will drive, and builds the building as it
stands:

1. **Walls off.** ``shifted_walls`` interior wall segments (straight runs of
   wall at least ``wall_length[0]`` long, free on both sides) are moved
   perpendicular to themselves by 0.2..0.5 m (``wall_shift``), one room
   growing and its neighbour shrinking; walls that met the moved one are
   extended to meet it again.
2. **A door closed.** One door of the plan (found by the topometric map
   builder's door detection) gets a leaf across its gap. It is chosen
   *off the routes*: its centre at least ``door_off_route`` from the
   shortest path of every leg on the plan and its leaf clear of the robot
   on that path, yet within ``door_near_route`` of one, so the robot's lidar
   sees a wall where the plan has an opening (a room door beside the
   corridor, typically) but no route needs it: no method has to detour.
3. **Furniture and cubicles.** When ``clutter`` is given (a generated
   building's furniture and partitions), it is added as is; otherwise
   cubicle clusters (2 or 2.5 m cells of 0.1 m partitions with desks,
   entered through 0.9 m openings, 0.6 m aisles around) fill rooms wide
   enough for them, and boxes of
   furniture (desks, cabinets, tables) stand against walls and in rooms.
4. **Scale error.** The whole building is ``1 +- scale_error`` times the
   plan's size (the sign drawn at random): the world frame is the plan frame
   scaled about its origin, ``p_world = s * p_plan``
   (:class:`PlanToWorld`), and the places move with it.

Nothing in steps 1 to 3 comes within ``keep_clear`` of a leg's shortest
path on the plan or within ``place_clear`` of a place, so every leg stays
drivable; :func:`perturb_plan` checks that each leg is connected in the
world for the robot and raises :class:`~toponav.core.errors.ConfigError`
otherwise. The same ``rng`` seed gives the same world.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from toponav.core.errors import ConfigError, NoRoute
from toponav.maps.grid import OCCUPIED, UNKNOWN, GridGeometry, OccupancyGrid
from toponav.planning.grid_search import astar_grid, inflate


@dataclass(frozen=True)
class PerturbConfig:
    """How a building differs from its plan (lengths in metres).

    Parameters
    ----------
    shifted_walls
        Number of interior wall segments moved.
    wall_shift
        ``(lo, hi)`` distance [m] a moved wall is off its drawn position.
    wall_length
        ``(lo, hi)`` length [m] of a wall segment that may move.
    wall_thickness_max
        Thicker runs of ink [m] are not walls (blocks, columns).
    close_door
        Close one door (see the module docstring).
    door_off_route, door_near_route
        The closed door's centre lies at least ``door_off_route`` [m] from
        every leg's shortest path (and its leaf more than the robot radius
        plus 0.15 m), and within ``door_near_route`` [m] of one.
    scale_error
        The world is ``1 + scale_error`` or ``1 - scale_error`` times the plan.
    cubicle_clusters
        Cubicle clusters to place (as many as fit, up to this).
    furniture_items
        Furniture boxes to place (as many as fit, up to this).
    keep_clear
        Nothing is added within this distance [m] of a leg's shortest path on the plan.
    place_clear
        Nothing is added within this distance [m] of a place.
    robot_radius
        Robot radius [m] for the shortest paths and the connectivity check.
    """

    shifted_walls: int = 6
    wall_shift: tuple[float, float] = (0.2, 0.5)
    wall_length: tuple[float, float] = (2.0, 15.0)
    wall_thickness_max: float = 0.5
    close_door: bool = True
    door_off_route: float = 0.5
    door_near_route: float = 6.0
    scale_error: float = 0.01
    cubicle_clusters: int = 3
    furniture_items: int = 40
    keep_clear: float = 0.8
    place_clear: float = 1.0
    robot_radius: float = 0.25

    def __post_init__(self) -> None:
        lo, hi = self.wall_shift
        if not 0 <= lo <= hi:
            raise ConfigError(f"wall_shift must be (lo, hi) with 0 <= lo <= hi [m], got {self.wall_shift!r}")
        lo, hi = self.wall_length
        if not 0 < lo <= hi:
            raise ConfigError(f"wall_length must be (lo, hi) with 0 < lo <= hi [m], got {self.wall_length!r}")
        if not 0 <= self.scale_error < 0.5:
            raise ConfigError(f"scale_error must be in [0, 0.5), got {self.scale_error!r}")
        for name in ("shifted_walls", "cubicle_clusters", "furniture_items"):
            v = getattr(self, name)
            if not (isinstance(v, int) and v >= 0):
                raise ConfigError(f"{name} must be an integer >= 0, got {v!r}")
        for name in ("keep_clear", "place_clear", "door_off_route", "door_near_route"):
            if not getattr(self, name) >= 0:
                raise ConfigError(f"{name} must be >= 0, got {getattr(self, name)!r}")
        if not self.robot_radius > 0:
            raise ConfigError(f"robot_radius must be positive, got {self.robot_radius!r}")


@dataclass(frozen=True)
class PlanToWorld:
    """The plan -> world transform: ``p_world = scale * R(theta) p_plan + offset``."""

    scale: float = 1.0
    theta: float = 0.0
    offset: tuple[float, float] = (0.0, 0.0)

    def point(self, xy) -> np.ndarray:
        """World points ``(..., 2)`` [m] of plan points ``(..., 2)`` [m]."""
        p = np.asarray(xy, dtype=np.float64)
        c, s = math.cos(self.theta), math.sin(self.theta)
        x = self.scale * (c * p[..., 0] - s * p[..., 1]) + self.offset[0]
        y = self.scale * (s * p[..., 0] + c * p[..., 1]) + self.offset[1]
        return np.stack([x, y], axis=-1)

    def inverse_point(self, xy) -> np.ndarray:
        """Plan points ``(..., 2)`` [m] of world points ``(..., 2)`` [m]."""
        p = np.asarray(xy, dtype=np.float64)
        c, s = math.cos(self.theta), math.sin(self.theta)
        dx, dy = p[..., 0] - self.offset[0], p[..., 1] - self.offset[1]
        return np.stack([(c * dx + s * dy) / self.scale, (-s * dx + c * dy) / self.scale], axis=-1)

    def pose(self, pose) -> np.ndarray:
        """World pose ``(3,)`` of a plan pose ``(3,)``."""
        p = np.asarray(pose, dtype=np.float64)
        xy = self.point(p[:2])
        th = (p[2] + self.theta + math.pi) % (2 * math.pi) - math.pi
        return np.array([xy[0], xy[1], th])

    def to_json(self) -> dict:
        return {"scale": self.scale, "theta": self.theta, "offset": list(self.offset)}


@dataclass(frozen=True, eq=False)
class PerturbedWorld:
    """The world :func:`perturb_plan` built, and what it changed.

    Attributes
    ----------
    world
        Ground truth in the world frame.
    plan
        The plan it came from (plan frame).
    transform
        Plan -> world.
    places
        ``name -> (2,)`` world positions [m] of the places.
    shifted_walls
        One dict per moved wall: ``axis`` (``"x"``: the wall runs along x),
        ``start``/``end`` (plan frame [m]), ``offset`` [m] (perpendicular, signed).
    closed_door
        ``{"x", "y", "width", "leaf": [[x0, y0], [x1, y1]]}`` in the plan frame, or None.
    added
        ``(rows, cols)`` bool in the plan frame: cells of furniture and cubicles added.
    legs
        The shortest path ``(M, 2)`` on the plan of each leg, plan frame.
    """

    world: OccupancyGrid
    plan: OccupancyGrid
    transform: PlanToWorld
    places: dict[str, np.ndarray]
    shifted_walls: list[dict] = field(default_factory=list)
    closed_door: dict | None = None
    added: np.ndarray | None = None
    legs: list[np.ndarray] = field(default_factory=list)
    cubicles: int = 0
    furniture: int = 0

    def summary(self) -> dict:
        """The changes as plain JSON."""
        geo = self.plan.geometry
        area = float(self.added.sum()) * geo.resolution**2 if self.added is not None else 0.0
        return {
            "transform": self.transform.to_json(),
            "shifted_walls": self.shifted_walls,
            "closed_door": self.closed_door,
            "cubicle_clusters": self.cubicles,
            "furniture_items": self.furniture,
            "added_obstacle_area_m2": round(area, 3),
            "plan_free_area_m2": round(float(self.plan.free.sum()) * geo.resolution**2, 3),
        }


# -- helpers -------------------------------------------------------------------------------
def _leg_paths(
    plan: OccupancyGrid, places: Mapping[str, np.ndarray], legs: Sequence[tuple[str, str]], radius: float
) -> list[np.ndarray]:
    cost = inflate(plan, radius)
    geo = plan.geometry
    out = []
    for a, b in legs:
        s = geo.world_to_cell(np.asarray(places[a], dtype=np.float64)[:2])
        g = geo.world_to_cell(np.asarray(places[b], dtype=np.float64)[:2])
        try:
            cells = astar_grid(cost, s, g)
        except NoRoute:
            raise ConfigError(f"no path on the plan for a robot of radius {radius} m from {a} to {b}") from None
        out.append(geo.cell_to_world(cells))
    return out


def _distance_to(mask_shape, geo: GridGeometry, points: np.ndarray) -> np.ndarray:
    """``(rows, cols)`` distance [m] from every cell to the nearest of ``points`` ``(N, 2)``."""
    seed = np.ones(mask_shape, dtype=bool)
    if len(points):
        rc = geo.world_to_cell(points)
        ok = (rc[:, 0] >= 0) & (rc[:, 0] < mask_shape[0]) & (rc[:, 1] >= 0) & (rc[:, 1] < mask_shape[1])
        seed[rc[ok, 0], rc[ok, 1]] = False
    if seed.all():
        return np.full(mask_shape, np.inf)
    return ndimage.distance_transform_edt(seed) * geo.resolution


def _wall_segments(occ: np.ndarray, free: np.ndarray, cfg: PerturbConfig, res: float) -> list[dict]:
    """Straight interior wall runs: ``axis`` 0 (along columns = x) or 1 (along rows = y), cells, bbox."""
    L = max(3, int(round(cfg.wall_length[0] / res)))
    tmax = max(1, int(round(cfg.wall_thickness_max / res)))
    segs = []
    for axis, struct in ((0, np.ones((1, L), bool)), (1, np.ones((L, 1), bool))):
        runs = ndimage.binary_opening(occ, structure=struct)
        lab, n = ndimage.label(runs)
        for k, sl in enumerate(ndimage.find_objects(lab), start=1):
            if sl is None:
                continue
            rs, cs = sl
            thick = (rs.stop - rs.start) if axis == 0 else (cs.stop - cs.start)
            length = ((cs.stop - cs.start) if axis == 0 else (rs.stop - rs.start)) * res
            if thick > tmax or length > cfg.wall_length[1]:
                continue
            mask = lab[sl] == k
            # Interior walls only: free space on both sides along most of the run.
            if axis == 0:
                lo_r, hi_r = rs.start - 1, rs.stop
                if lo_r < 0 or hi_r >= occ.shape[0]:
                    continue
                side_a = free[lo_r, cs].mean()
                side_b = free[hi_r, cs].mean()
            else:
                lo_c, hi_c = cs.start - 1, cs.stop
                if lo_c < 0 or hi_c >= occ.shape[1]:
                    continue
                side_a = free[rs, lo_c].mean()
                side_b = free[rs, hi_c].mean()
            if side_a < 0.5 or side_b < 0.5:
                continue
            segs.append({"axis": axis, "slice": sl, "mask": mask, "length": length})
    return segs


def _shift_wall(occ: np.ndarray, seg: dict, d: int) -> tuple[np.ndarray, np.ndarray]:
    """Occupancy with ``seg`` moved by ``d`` cells across itself; and the cells that became solid."""
    out = occ.copy()
    rs, cs = seg["slice"]
    mask = seg["mask"]
    rows, cols = occ.shape
    r0, r1, c0, c1 = rs.start, rs.stop, cs.start, cs.stop
    out[r0:r1, c0:c1] &= ~mask
    if seg["axis"] == 0:  # runs along x: move in rows
        nr0, nr1 = r0 + d, r1 + d
        if nr0 < 0 or nr1 > rows:
            return occ, np.zeros_like(occ)
        out[nr0:nr1, c0:c1] |= mask
        lo, hi = min(r0, nr0), max(r1, nr1)
        for c in range(c0, c1):
            above = r1 < rows and occ[r1, c]
            below = r0 > 0 and occ[r0 - 1, c]
            if above or below:
                out[lo:hi, c] = True
    else:  # runs along y: move in columns
        nc0, nc1 = c0 + d, c1 + d
        if nc0 < 0 or nc1 > cols:
            return occ, np.zeros_like(occ)
        out[r0:r1, nc0:nc1] |= mask
        lo, hi = min(c0, nc0), max(c1, nc1)
        for r in range(r0, r1):
            right = c1 < cols and occ[r, c1]
            left = c0 > 0 and occ[r, c0 - 1]
            if right or left:
                out[r, lo:hi] = True
    return out, out & ~occ


def _ray_length(solid: np.ndarray, geo: GridGeometry, p: np.ndarray, ang: float, max_len: float) -> float:
    step = geo.resolution * 0.5
    d = np.array([math.cos(ang), math.sin(ang)])
    ts = np.arange(0.0, max_len, step)
    pts = p[None, :] + ts[:, None] * d[None, :]
    rc = geo.world_to_cell(pts)
    inside = (rc[:, 0] >= 0) & (rc[:, 0] < solid.shape[0]) & (rc[:, 1] >= 0) & (rc[:, 1] < solid.shape[1])
    hit = ~inside
    hit[inside] = solid[rc[inside, 0], rc[inside, 1]]
    k = np.flatnonzero(hit)
    return float(ts[k[0]]) if len(k) else max_len


def _door_leaf(
    solid: np.ndarray, geo: GridGeometry, xy: np.ndarray, thickness: float
) -> tuple[np.ndarray, list, float]:
    """Cells ``(rows, cols)`` bool of a leaf across the door gap at ``xy``, its end points, the gap's width [m]."""
    best = None
    for ang in np.linspace(0.0, math.pi, 72, endpoint=False):
        a = _ray_length(solid, geo, xy, ang, 2.5)
        b = _ray_length(solid, geo, xy, ang + math.pi, 2.5)
        if best is None or a + b < best[0]:
            best = (a + b, ang, a, b)
    assert best is not None
    _w, ang, a, b = best
    d = np.array([math.cos(ang), math.sin(ang)])
    p0 = xy - (b + 0.1) * d
    p1 = xy + (a + 0.1) * d
    rr, cc = np.mgrid[0 : solid.shape[0], 0 : solid.shape[1]]
    # Only a window around the door.
    k = int(math.ceil(3.0 / geo.resolution))
    rc = geo.world_to_cell(xy[None, :])[0]
    r0, r1 = max(rc[0] - k, 0), min(rc[0] + k + 1, solid.shape[0])
    c0, c1 = max(rc[1] - k, 0), min(rc[1] + k + 1, solid.shape[1])
    win = np.stack([rr[r0:r1, c0:c1], cc[r0:r1, c0:c1]], axis=-1)
    pts = geo.cell_to_world(win)
    rel = pts - p0
    L = float(np.hypot(*(p1 - p0)))
    along = rel @ d
    across = rel @ np.array([-d[1], d[0]])
    leaf = np.zeros(solid.shape, dtype=bool)
    leaf[r0:r1, c0:c1] = (along >= 0) & (along <= L) & (np.abs(across) <= thickness / 2)
    return leaf, [p0.tolist(), p1.tolist()], a + b


def _box_mask(shape, geo: GridGeometry, x0: float, y0: float, x1: float, y1: float) -> tuple[slice, slice]:
    a = geo.world_to_cell(np.array([[x0, y0]]))[0]
    b = geo.world_to_cell(np.array([[x1, y1]]))[0]
    r0, r1 = sorted((int(a[0]), int(b[0])))
    c0, c1 = sorted((int(a[1]), int(b[1])))
    return slice(max(r0, 0), min(r1 + 1, shape[0])), slice(max(c0, 0), min(c1 + 1, shape[1]))


def _cubicle_cluster(
    shape, geo: GridGeometry, x0: float, y0: float, ncols: int, nrows: int, rng: np.random.Generator, size: float
) -> np.ndarray:
    """Partitions and desks of ``nrows`` (1 or 2) back-to-back rows of ``ncols`` cubicles of side ``size`` [m]."""
    t, opening, depth = 0.1, 0.9, 0.6
    m = np.zeros(shape, dtype=bool)

    def put(xa, ya, xb, yb):
        m[_box_mask(shape, geo, xa, ya, xb, yb)] = True

    x1 = x0 + ncols * size
    ym = y0 + size
    y1 = y0 + nrows * size
    for i in range(ncols + 1):
        put(x0 + i * size - t / 2, y0, x0 + i * size + t / 2, y1)
    put(x0, ym - t / 2, x1, ym + t / 2)
    fronts = [(y0, ym, -1.0)] + ([(y1, ym, 1.0)] if nrows == 2 else [])
    for edge, back, facing in fronts:
        for i in range(ncols):
            a, b = x0 + i * size, x0 + (i + 1) * size
            o0 = a + 0.35 if rng.random() < 0.5 else b - 0.35 - opening
            put(a, edge - t / 2, o0, edge + t / 2)
            put(o0 + opening, edge - t / 2, b, edge + t / 2)
            if facing < 0:
                put(a + t, back - t / 2 - depth, b - t, back - t / 2)
            else:
                put(a + t, back + t / 2, b - t, back + t / 2 + depth)
    return m


def _resample(grid_data: np.ndarray, geo: GridGeometry, tf: PlanToWorld) -> OccupancyGrid:
    """The plan-frame grid data drawn in the world frame, same resolution (nearest cell)."""
    rows, cols = grid_data.shape
    res = geo.resolution
    corners = geo.cell_to_world(np.array([[0, 0], [0, cols - 1], [rows - 1, 0], [rows - 1, cols - 1]]))
    wc = tf.point(corners)
    lo = wc.min(axis=0) - res
    hi = wc.max(axis=0) + res
    wshape = (int(math.ceil((hi[1] - lo[1]) / res)), int(math.ceil((hi[0] - lo[0]) / res)))
    wgeo = GridGeometry(res, (float(lo[0]), float(lo[1]), 0.0), wshape)
    rr, cc = np.mgrid[0 : wshape[0], 0 : wshape[1]]
    pw = wgeo.cell_to_world(np.stack([rr, cc], axis=-1))
    pp = tf.inverse_point(pw)
    src = geo.world_to_cell(pp)
    ok = (src[..., 0] >= 0) & (src[..., 0] < rows) & (src[..., 1] >= 0) & (src[..., 1] < cols)
    data = np.full(wshape, UNKNOWN, dtype=np.int8)
    data[ok] = grid_data[src[ok][:, 0], src[ok][:, 1]]
    return OccupancyGrid(data, wgeo)


# -- the world -----------------------------------------------------------------------------
def perturb_plan(
    plan: OccupancyGrid,
    places: Mapping[str, Sequence[float]],
    routes: Sequence[Sequence[str]],
    rng: np.random.Generator,
    config: PerturbConfig | None = None,
    *,
    clutter: np.ndarray | None = None,
    doors: Sequence[tuple[float, float, float]] | None = None,
) -> PerturbedWorld:
    """Build the world a plan stands for, with real buildings' discrepancies (see the module docstring).

    Parameters
    ----------
    plan
        The plan grid (plan frame): free, walls occupied, outside unknown.
    places
        ``name -> (x, y)`` [m] in the plan frame.
    routes
        Each route a sequence of place names (start first); its consecutive
        pairs are the legs that must stay drivable.
    rng
        Source of every choice.
    config
        What to change and by how much.
    clutter
        ``(rows, cols)`` bool in the plan's geometry: furniture and partitions
        to add instead of generated ones (e.g. a generated building's).
    doors
        ``(x, y, width)`` [m] of the plan's doors; None: detected with the
        topometric map builder.

    Raises
    ------
    ConfigError
        A place unknown or off the plan's free space; a leg with no path on
        the plan, or none left in the world.
    """
    cfg = config or PerturbConfig()
    geo = plan.geometry
    res = geo.resolution
    pl = {n: np.asarray(v, dtype=np.float64)[:2] for n, v in places.items()}
    legs: list[tuple[str, str]] = []
    for route in routes:
        for name in route:
            if name not in pl:
                raise ConfigError(f"route place {name!r} is not one of the places ({', '.join(sorted(pl))})")
        legs.extend(zip(route[:-1], route[1:], strict=True))
    leg_paths = _leg_paths(plan, pl, legs, cfg.robot_radius)
    all_path = np.concatenate(leg_paths) if leg_paths else np.zeros((0, 2))
    d_route = _distance_to(plan.shape, geo, all_path)
    d_place = _distance_to(plan.shape, geo, np.array(list(pl.values())) if pl else np.zeros((0, 2)))
    protected = (d_route < cfg.keep_clear + cfg.robot_radius) | (d_place < cfg.place_clear + cfg.robot_radius)
    path_zone = d_route < cfg.robot_radius + 0.15

    occ = plan.occupied.copy()
    unknown = plan.unknown
    free0 = plan.free

    # 1. walls off
    shifted: list[dict] = []
    segs = _wall_segments(occ, free0, cfg, res)
    order = rng.permutation(len(segs)) if segs else np.zeros(0, dtype=int)
    for i in order:
        if len(shifted) >= cfg.shifted_walls:
            break
        seg = segs[int(i)]
        off = float(rng.uniform(*cfg.wall_shift)) * (1.0 if rng.random() < 0.5 else -1.0)
        d = int(round(off / res))
        if d == 0:
            continue
        new_occ, grown = _shift_wall(occ, seg, d)
        if not grown.any() or (grown & (protected | unknown)).any():
            continue
        occ = new_occ
        rs, cs = seg["slice"]
        a = geo.cell_to_world(np.array([rs.start, cs.start]))
        b = geo.cell_to_world(np.array([rs.stop - 1, cs.stop - 1]))
        shifted.append({
            "axis": "x" if seg["axis"] == 0 else "y",
            "start": [round(float(v), 3) for v in a],
            "end": [round(float(v), 3) for v in b],
            "offset": round(d * res, 3),
        })  # fmt: skip
    free = ~occ & ~unknown

    # 2. a door closed
    closed = None
    if cfg.close_door:
        if doors is None:
            doors = _detect_doors(plan, pl, cfg.robot_radius)
        cands = []
        for x, y, w in doors:
            p = np.array([x, y], dtype=np.float64)
            rc = geo.world_to_cell(p[None, :])[0]
            if not geo.contains(rc):
                continue
            dr = float(d_route[rc[0], rc[1]])
            if cfg.door_off_route <= dr <= cfg.door_near_route and d_place[rc[0], rc[1]] > cfg.place_clear + 1.0:
                cands.append((dr, p, float(w)))
        rng.shuffle(cands)
        for dr, p, _w in cands:
            leaf, ends, width = _door_leaf(occ | unknown, geo, p, 0.12)
            add = leaf & free
            # The leaf must leave every leg's shortest path where it is (no detour needed).
            if not add.any() or (add & path_zone).any() or width > 2.0:
                continue
            occ |= add
            free &= ~add
            closed = {
                "x": round(float(p[0]), 3), "y": round(float(p[1]), 3), "width": round(width, 3),
                "distance_to_route": round(dr, 3), "leaf": [[round(v, 3) for v in e] for e in ends],
                "choice": "off the routes (no leg needs it), within sight of one",
            }  # fmt: skip
            break

    # 3. furniture and cubicles
    added = np.zeros(plan.shape, dtype=bool)
    n_cub = n_furn = 0
    if clutter is not None:
        c = np.asarray(clutter, dtype=bool)
        if c.shape != plan.shape:
            raise ConfigError(f"clutter mask shape {c.shape} != plan shape {plan.shape}")
        added = c & free
    else:
        added, n_cub, n_furn = _furnish(free, occ, geo, protected, cfg, rng)
    occ |= added

    data = np.zeros(plan.shape, dtype=np.int8)
    data[unknown] = UNKNOWN
    data[occ] = OCCUPIED
    sign = 1.0 if rng.random() < 0.5 else -1.0
    tf = PlanToWorld(scale=1.0 + sign * cfg.scale_error)
    world = _resample(data, geo, tf)
    places_w = {n: tf.point(p) for n, p in pl.items()}
    _check_legs(world, places_w, legs, cfg.robot_radius)
    added.setflags(write=False)
    return PerturbedWorld(
        world=world, plan=plan, transform=tf, places=places_w, shifted_walls=shifted, closed_door=closed,
        added=added, legs=leg_paths, cubicles=n_cub, furniture=n_furn,
    )  # fmt: skip


def _detect_doors(plan: OccupancyGrid, places: Mapping[str, np.ndarray], radius: float) -> list:
    from toponav.topology.build_floorplan import FloorPlanGraphConfig, build_floorplan_topomap

    tm = build_floorplan_topomap(plan, dict(places), FloorPlanGraphConfig(robot_radius=radius))
    out = []
    for n in tm.nodes:
        if n.kind == "door":
            out.append((float(n.xy[0]), float(n.xy[1]), 1.0))
    for e in tm.edges:
        for x, y, w in e.attrs.get("doors", []):
            out.append((float(x), float(y), float(w)))
    seen: list = []
    for d in out:
        if all(math.hypot(d[0] - s[0], d[1] - s[1]) > 0.5 for s in seen):
            seen.append(d)
    return seen


def _furnish(
    free: np.ndarray, occ: np.ndarray, geo: GridGeometry, protected: np.ndarray, cfg: PerturbConfig, rng
) -> tuple[np.ndarray, int, int]:
    """Cubicle clusters in wide rooms, furniture boxes against walls and in rooms."""
    res = geo.resolution
    shape = free.shape
    added = np.zeros(shape, dtype=bool)
    clear = ndimage.distance_transform_edt(free) * res
    aisle = 0.6
    n_cub = 0
    # Cubicle clusters: the cluster plus an aisle around it must lie in free, unprotected space.
    ok_space = free & ~protected
    ok_clear = ndimage.distance_transform_edt(ok_space) * res
    wide = np.argwhere(ok_clear >= 1.0 + aisle)
    tries = 0
    while n_cub < cfg.cubicle_clusters and len(wide) and tries < 400:
        tries += 1
        # Big clusters first; smaller ones where they do not fit.
        ncols = int(rng.integers(1, 4 if tries < 100 else 2 if tries > 250 else 3))
        nrows = int(rng.integers(1, 3 if tries < 200 else 2))
        size = 2.5 if rng.random() < 0.5 else 2.0
        centre = geo.cell_to_world(wide[int(rng.integers(len(wide)))])
        w, h = ncols * size, nrows * size
        x0, y0 = centre[0] - w / 2, centre[1] - h / 2
        box = _box_mask(shape, geo, x0 - aisle, y0 - aisle, x0 + w + aisle, y0 + h + aisle)
        if not ok_space[box].all() or added[box].any():
            continue
        added |= _cubicle_cluster(shape, geo, x0, y0, ncols, nrows, rng, size) & free
        n_cub += 1
    # Furniture boxes: against a wall (flush) or free standing in a room.
    n_furn = 0
    room_cells = np.argwhere(free & ~protected & (clear >= 0.6))
    tries = 0
    gap = int(round(0.6 / res))
    while n_furn < cfg.furniture_items and len(room_cells) and tries < 30 * max(cfg.furniture_items, 1):
        tries += 1
        L = float(rng.uniform(0.6, 2.0))
        D = float(rng.uniform(0.4, 0.9))
        if rng.random() < 0.5:
            L, D = D, L
        c = geo.cell_to_world(room_cells[int(rng.integers(len(room_cells)))])
        x0, y0 = c[0] - L / 2, c[1] - D / 2
        if rng.random() < 0.6:
            # Slide to the nearest wall along a random axis direction.
            k = int(rng.integers(4))
            dxy = [(1, 0), (-1, 0), (0, 1), (0, -1)][k]
            for _s in range(int(2.0 / res)):
                nx0, ny0 = x0 + dxy[0] * res, y0 + dxy[1] * res
                sl = _box_mask(shape, geo, nx0, ny0, nx0 + L, ny0 + D)
                if not free[sl].all():
                    break
                x0, y0 = nx0, ny0
        sl = _box_mask(shape, geo, x0, y0, x0 + L, y0 + D)
        if not free[sl].all() or protected[sl].any():
            continue
        r0, r1 = max(sl[0].start - gap, 0), sl[0].stop + gap
        c0, c1 = max(sl[1].start - gap, 0), sl[1].stop + gap
        if added[r0:r1, c0:c1].any():
            continue
        added[sl] = True
        n_furn += 1
    return added, n_cub, n_furn


def _check_legs(world: OccupancyGrid, places: Mapping[str, np.ndarray], legs, radius: float) -> None:
    cost = inflate(world, radius)
    geo = world.geometry
    for a, b in legs:
        s = geo.world_to_cell(places[a])
        g = geo.world_to_cell(places[b])
        for name, rc in ((a, s), (b, g)):
            if not (geo.contains(rc) and np.isfinite(cost[rc[0], rc[1]])):
                raise ConfigError(f"place {name!r} is not where a robot of radius {radius} m fits in the world")
        try:
            astar_grid(cost, s, g)
        except NoRoute:
            raise ConfigError(f"the perturbed world has no path from {a} to {b}") from None


__all__ = ["PerturbConfig", "PerturbedWorld", "PlanToWorld", "perturb_plan"]
