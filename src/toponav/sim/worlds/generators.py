"""Procedural office buildings: a ground-truth world and its architectural plan.

Every generator returns a :class:`GeneratedWorld` at 0.05 m/cell: the
``world`` holds walls, furniture and cubicle partitions; the ``plan`` (same
frame, same geometry) holds only walls with their door openings, as an
architect's floor plan would. Outside the building both are unknown. Named
places lie on free cells with at least :data:`PLACE_CLEARANCE` of clearance
and are mutually reachable for a robot of radius :data:`ROBOT_RADIUS`; each
generator checks this and raises :class:`WorldGenerationError` otherwise.
The same seed gives the same building.

Layouts (see :data:`GENERATORS`):

``office-loop``
    A rectangular corridor loop with rooms on the outside and a core of
    kitchen, conference room and service rooms inside.
``office-comb``
    A main corridor with four dead-end side corridors (wings) lined with rooms.
``office-open``
    A large open-plan area with cubicle clusters and a breakout zone, rooms
    along two corridors and a row of service rooms.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from scipy import ndimage

from toponav.core.errors import ToponavError
from toponav.core.registry import Registry
from toponav.maps.grid import OCCUPIED, UNKNOWN, GridGeometry, OccupancyGrid
from toponav.sim.world import World
from toponav.sim.worlds._builder import Building, Room

RESOLUTION = 0.05
"""Cell side [m] of every generated world."""
PLACE_CLEARANCE = 0.5
"""Least clearance [m] from any obstacle of every named place."""
ROBOT_RADIUS = 0.25
"""Robot radius [m] for which every pair of places is checked to be connected."""
DOOR_WIDTHS = (0.9, 0.95, 1.0)


class WorldGenerationError(ToponavError):
    """A generated building breaks one of its guarantees (a bug in a generator)."""


@dataclass(frozen=True, eq=False)
class GeneratedWorld:
    """A generated building.

    Parameters
    ----------
    name
        Layout name (``"office-loop"``, ...).
    world
        Ground truth: walls, furniture, cubicle partitions (world frame).
    plan
        The architectural plan, same frame and geometry: walls and doors only.
    places
        Named places ``name -> (x, y)`` [m] in the world frame; the first is
        the natural start (the lobby).
    description
        One line for catalogues.
    seed
        The seed it was generated with.
    """

    name: str
    world: OccupancyGrid
    plan: OccupancyGrid
    places: dict[str, tuple[float, float]]
    description: str
    seed: int = 0
    rooms: dict[str, str] = field(default_factory=dict)


GENERATORS: Registry[Callable[[int], GeneratedWorld]] = Registry("world generator")


def generate(name: str, seed: int = 0) -> GeneratedWorld:
    """Generate the layout registered as ``name`` with ``seed``.

    Raises
    ------
    UnknownName
        With the known layouts, when ``name`` is not one.
    """
    return GENERATORS.get(name)(seed)


# -- helpers ----------------------------------------------------------------------------------
def _split(lo: float, hi: float, wmin: float, wmax: float, rng: np.random.Generator) -> list[float]:
    """Cut ``[lo, hi]`` into pieces of length in ``[wmin, wmax]`` [m]; return the boundaries."""
    length = hi - lo
    nmin = max(1, math.ceil(length / wmax - 1e-9))
    nmax = max(nmin, math.floor(length / wmin + 1e-9))
    n = int(rng.integers(nmin, nmax + 1))
    w = np.full(n, length / n)
    for _ in range(100):
        cand = rng.uniform(wmin, wmax, n)
        cand *= length / cand.sum()
        if cand.min() >= wmin and cand.max() <= wmax:
            w = cand
            break
    cuts = np.round((lo + np.cumsum(w)[:-1]) * 10.0) / 10.0
    return [lo, *(float(c) for c in cuts), hi]


def _door_width(rng: np.random.Generator) -> float:
    return float(DOOR_WIDTHS[int(rng.integers(len(DOOR_WIDTHS)))])


def _door_pos(a: float, b: float, width: float, rng: np.random.Generator, allowed=None) -> float:
    """A door centre [m] on a wall from ``a`` to ``b``, 0.5 m from its ends, inside ``allowed``."""
    lo, hi = a + 0.5 + width / 2, b - 0.5 - width / 2
    if allowed is not None:
        lo, hi = max(lo, allowed[0] + 0.3 + width / 2), min(hi, allowed[1] - 0.3 - width / 2)
    if hi < lo:
        raise WorldGenerationError(f"no room for a {width} m door between {a} and {b} (allowed {allowed})")
    return float(np.round(rng.uniform(lo, hi) * 20.0) / 20.0)


class _Namer:
    """Room names: numbered offices, lettered meeting rooms, numbered labs."""

    def __init__(self) -> None:
        self.n = {"office": 100, "meeting": 0, "lab": 0, "storage": 0}

    def __call__(self, kind: str) -> str:
        self.n[kind] = self.n.get(kind, 0) + 1
        i = self.n[kind]
        if kind == "office":
            return f"office-{i}"
        if kind == "meeting":
            return f"meeting-{'abcdefghijklmnopqrstuvwxyz'[i - 1]}"
        return f"{kind}-{i}"


def _band_kind(rng: np.random.Generator) -> str:
    u = rng.random()
    return "office" if u < 0.7 else "meeting" if u < 0.85 else "lab" if u < 0.93 else "storage"


def _band(
    b: Building,
    rng: np.random.Generator,
    namer: _Namer,
    cuts: list[float],
    cross: tuple[float, float],
    along_x: bool,
    door_side: str,
    allowed: tuple[float, float] | None = None,
    kinds: list[tuple[str, str]] | None = None,
) -> list[Room]:
    """A row of rooms between consecutive ``cuts`` [m], spanning ``cross`` across.

    ``along_x``: the cuts run along x (rooms side by side in x), else along y.
    Separating walls are drawn; each room gets one door on ``door_side``
    within ``allowed`` (a range along the row). ``kinds`` gives
    ``(kind, name)`` for the first rooms; the rest are drawn at random.
    """
    rooms = []
    kinds = list(kinds or [])
    for i, (a, c) in enumerate(zip(cuts[:-1], cuts[1:])):
        if i > 0:
            if along_x:
                b.wall_v(a, cross[0], cross[1])
            else:
                b.wall_h(a, cross[0], cross[1])
        if kinds:
            kind, name = kinds.pop(0)
        else:
            kind = _band_kind(rng)
            name = namer(kind)
        box = (a, cross[0], c, cross[1]) if along_x else (cross[0], a, cross[1], c)
        rm = b.room(name, kind, box)
        w = _door_width(rng)
        b.door(rm, door_side, _door_pos(a, c, w, rng, allowed), w)
        rooms.append(rm)
    return rooms


def _furnish_all(b: Building, rng: np.random.Generator) -> None:
    for rm in b.rooms:
        if rm.place is None:
            b.prepare(rm)
    for rm in b.rooms:
        b.furnish(rm, rng)


def _finish(b: Building, name: str, description: str, seed: int, places: dict) -> GeneratedWorld:
    """Rasterise the building, attach room places, check every guarantee."""
    b.carve_doors()
    all_places: dict[str, tuple[float, float]] = {}
    for key, xy in places.items():
        all_places[key] = (round(float(xy[0]), 3), round(float(xy[1]), 3))
    for rm in b.rooms:
        if rm.place is not None and rm.name not in all_places:
            all_places[rm.name] = (round(rm.place[0], 3), round(rm.place[1], 3))
    geom = GridGeometry(b.res, b.origin, b.walls.shape)
    world = np.full(b.walls.shape, UNKNOWN, dtype=np.int8)
    world[b.inside] = 0
    plan = world.copy()
    world[b.walls | b.partitions | b.furniture] = OCCUPIED
    plan[b.walls] = OCCUPIED
    meta = {"generator": name, "seed": int(seed)}
    world_grid = OccupancyGrid(world, geom, meta=dict(meta, layer="world"))
    plan_grid = OccupancyGrid(plan, geom, meta=dict(meta, layer="plan"))
    check_world(world_grid, plan_grid, all_places)
    rooms = {rm.name: rm.kind for rm in b.rooms}
    return GeneratedWorld(name, world_grid, plan_grid, all_places, description, int(seed), rooms)


def check_world(
    world: OccupancyGrid,
    plan: OccupancyGrid,
    places: dict[str, tuple[float, float]],
    radius: float = ROBOT_RADIUS,
    clearance: float = PLACE_CLEARANCE,
) -> None:
    """Check the guarantees of a generated building.

    Every place has at least ``clearance`` [m] of clearance in the world, all
    places are connected for a disc of ``radius`` [m] (4-connected flood fill
    on the cells whose centre the disc may occupy, see
    :meth:`toponav.sim.world.World.free_space`), and every occupied plan cell
    is occupied in the world.

    Raises
    ------
    WorldGenerationError
        Naming the first guarantee broken.
    """
    if world.geometry != plan.geometry:
        raise WorldGenerationError("world and plan geometries differ")
    if np.any(plan.occupied & ~world.occupied):
        raise WorldGenerationError("the plan has occupied cells that are free in the world")
    if not places:
        raise WorldGenerationError("no named places")
    w = World(world)
    labels, _ = ndimage.label(w.free_space(radius))
    names = list(places)
    xy = np.array([places[n] for n in names], dtype=np.float64)
    clear = w.clearance(xy)
    cells = world.geometry.world_to_cell(xy)
    comp = labels[cells[:, 0], cells[:, 1]]
    for n, c, lab in zip(names, clear, comp):
        if c < clearance:
            raise WorldGenerationError(f"place {n!r} has clearance {c:.2f} m < {clearance} m")
        if lab == 0 or lab != comp[0]:
            raise WorldGenerationError(
                f"place {n!r} is not reachable from {names[0]!r} for radius {radius} m"
            )


# -- layouts ----------------------------------------------------------------------------------
@GENERATORS.register("office-loop")
def office_loop(seed: int = 0) -> GeneratedWorld:
    """A 44 m x 26 m office: a corridor loop, rooms around it, a service core inside."""
    rng = np.random.default_rng(seed)
    W, H = 44.0, 26.0
    b = Building(W, H, RESOLUTION)
    namer = _Namer()
    # Corridor loop between the outer ring of rooms (lines x=6/38, y=6/20) and the core (8..36 x 8..18).
    b.wall_h(6.0, 6.0, 38.0)
    b.wall_h(20.0, 6.0, 38.0)
    b.wall_v(6.0, 0.0, H)
    b.wall_v(38.0, 0.0, H)
    b.box_walls((8.0, 8.0, 36.0, 18.0))

    # South band: offices, the lobby in the middle with a wide opening.
    lx0, lx1 = 18.0 + float(rng.integers(-2, 3)), 26.0 + float(rng.integers(-2, 3))
    b.wall_v(lx0, 0.0, 6.0)
    b.wall_v(lx1, 0.0, 6.0)
    lobby = b.room("lobby", "lobby", (lx0, 0.0, lx1, 6.0))
    b.door(lobby, "N", (lx0 + lx1) / 2, 3.0)
    _band(b, rng, namer, _split(6.0, lx0, 3.8, 6.0, rng), (0.0, 6.0), True, "N")
    _band(b, rng, namer, _split(lx1, 38.0, 3.8, 6.0, rng), (0.0, 6.0), True, "N")
    # North band.
    _band(b, rng, namer, _split(6.0, 38.0, 3.8, 6.5, rng), (20.0, 26.0), True, "S")
    # West and east bands: the corner rooms reach past the loop's corners so their doors open onto it.
    for x0, x1, side in ((0.0, 6.0, "E"), (38.0, 44.0, "W")):
        a = float(rng.uniform(8.6, 10.0))
        c = float(rng.uniform(16.0, 17.4))
        cuts = [0.0, round(a, 1), *_split(round(a, 1), round(c, 1), 3.0, 4.5, rng)[1:-1], round(c, 1), H]
        _band(b, rng, namer, cuts, (x0, x1), False, side, allowed=(6.0, 20.0))

    # The core: kitchen (west), conference (east), service rooms in two rows between them.
    kx, cx = 14.0 + float(rng.integers(0, 3)), 29.0 + float(rng.integers(-1, 2))
    b.wall_v(kx, 8.0, 18.0)
    b.wall_v(cx, 8.0, 18.0)
    kitchen = b.room("kitchen", "kitchen", (8.0, 8.0, kx, 18.0))
    w = _door_width(rng)
    b.door(kitchen, "S", _door_pos(8.0, kx, w, rng), w)
    w = _door_width(rng)
    b.door(kitchen, "N", _door_pos(8.0, kx, w, rng), w)
    conf = b.room("conference", "conference", (cx, 8.0, 36.0, 18.0))
    w = _door_width(rng)
    b.door(conf, "N", _door_pos(cx, 36.0, w, rng), w)
    b.wall_h(13.0, kx, cx)
    south = [("restroom", "restroom-women"), ("restroom", "restroom-men"), ("print", "print-room")]
    north = [("server", "server-room"), ("storage", namer("storage")), ("meeting", namer("meeting"))]
    _band(b, rng, namer, _split(kx, cx, 3.5, 5.0, rng), (8.0, 13.0), True, "S", kinds=south)
    _band(b, rng, namer, _split(kx, cx, 3.5, 5.0, rng), (13.0, 18.0), True, "N", kinds=north)

    b.prepare(lobby)
    _furnish_all(b, rng)
    places = {
        "lobby": lobby.place,
        "corridor-southwest": (7.0, 7.0),
        "corridor-southeast": (37.0, 7.0),
        "corridor-northeast": (37.0, 19.0),
        "corridor-northwest": (7.0, 19.0),
    }
    return _finish(
        b,
        "office-loop",
        "44 x 26 m office: corridor loop with rooms outside and a service core inside",
        seed,
        places,
    )


@GENERATORS.register("office-comb")
def office_comb(seed: int = 0) -> GeneratedWorld:
    """A 48 m x 28 m office: a main corridor with four dead-end wings lined with rooms."""
    rng = np.random.default_rng(seed)
    W, H = 48.0, 28.0
    b = Building(W, H, RESOLUTION)
    namer = _Namer()
    yc0, yc1 = 5.0, 7.4  # main corridor
    teeth = [6.0, 18.0, 30.0, 42.0]
    half = 0.9  # half the width of a wing corridor
    b.wall_h(yc0, 0.0, W)
    edges = [0.0, *[v for c in teeth for v in (c - half, c + half)], W]
    for x0, x1 in zip(edges[0::2], edges[1::2]):
        b.wall_h(yc1, x0, x1)
    for c in teeth:
        b.wall_v(c - half, yc1, H)
        b.wall_v(c + half, yc1, H)

    # One block between two wings holds a lab reaching both; the rest are columns of rooms.
    lab_block = int(rng.integers(0, len(teeth) - 1))
    for j, c in enumerate(teeth[:-1]):
        x0, x1, m = c + half, teeth[j + 1] - half, (c + teeth[j + 1]) / 2
        y_start = yc1
        if j == lab_block:
            y_start = round(yc1 + float(rng.uniform(5.0, 6.5)), 1)
            b.wall_h(y_start, x0, x1)
            lab = b.room(namer("lab"), "lab", (x0, yc1, x1, y_start))
            for side in ("W", "E"):
                w = _door_width(rng)
                b.door(lab, side, _door_pos(yc1, y_start, w, rng), w)
        b.wall_v(m, y_start, H)
        _band(b, rng, namer, _split(y_start, H, 4.0, 6.5, rng), (x0, m), False, "W")
        _band(b, rng, namer, _split(y_start, H, 4.0, 6.5, rng), (m, x1), False, "E")
    _band(b, rng, namer, _split(yc1, H, 4.0, 6.5, rng), (0.0, teeth[0] - half), False, "E")
    _band(b, rng, namer, _split(yc1, H, 4.0, 6.5, rng), (teeth[-1] + half, W), False, "W")

    # South band: lobby, kitchen and services on the main corridor.
    lx0 = 20.0 + float(rng.integers(-2, 3))
    lx1 = lx0 + 8.0
    b.wall_v(lx0, 0.0, yc0)
    b.wall_v(lx1, 0.0, yc0)
    lobby = b.room("lobby", "lobby", (lx0, 0.0, lx1, yc0))
    b.door(lobby, "N", (lx0 + lx1) / 2, 3.0)
    west = [("kitchen", "kitchen"), ("print", "print-room")]
    east = [("restroom", "restroom-women"), ("restroom", "restroom-men"), ("storage", namer("storage"))]
    rng_order = rng.random() < 0.5
    if rng_order:
        west, east = east, west
    _band(b, rng, namer, _split(0.0, lx0, 3.6, 6.0, rng), (0.0, yc0), True, "N", kinds=west)
    _band(b, rng, namer, _split(lx1, W, 3.6, 6.0, rng), (0.0, yc0), True, "N", kinds=east)

    b.prepare(lobby)
    _furnish_all(b, rng)
    ym = (yc0 + yc1) / 2
    places: dict[str, tuple[float, float]] = {
        "lobby": lobby.place,
        "corridor-west-end": (1.0, ym),
        "corridor-east-end": (W - 1.0, ym),
    }
    for c, wing in zip(teeth, "abcd"):
        places[f"wing-{wing}-entrance"] = (c, ym)
        places[f"wing-{wing}-end"] = (c, H - 1.0)
    return _finish(
        b,
        "office-comb",
        "48 x 28 m office: main corridor with four dead-end wings of rooms",
        seed,
        places,
    )


@GENERATORS.register("office-open")
def office_open(seed: int = 0) -> GeneratedWorld:
    """A 46 m x 30 m office: open-plan cubicles, a breakout zone, rooms along two corridors."""
    rng = np.random.default_rng(seed)
    W, H = 46.0, 30.0
    b = Building(W, H, RESOLUTION)
    namer = _Namer()
    yb = 5.0  # top of the south service band
    yn0, yn1 = 22.5, 24.5  # north corridor (open towards the open plan)
    xe0, xe1 = 36.0, 38.0  # east corridor
    b.wall_h(yb, 0.0, xe0)
    b.wall_h(yn1, 0.0, xe0)
    b.wall_v(xe0, yn1, H)
    # The open plan opens onto the east corridor through two wide gaps.
    g1 = 8.0 + float(rng.integers(0, 3))
    g2 = 15.0 + float(rng.integers(0, 3))
    for y0, y1 in ((0.0, g1), (g1 + 2.0, g2), (g2 + 2.0, yn0)):
        b.wall_v(xe0, y0, y1)
    b.wall_v(xe1, 0.0, H)

    # North rooms, east rooms, south service band with the lobby.
    _band(b, rng, namer, _split(0.0, xe0, 3.8, 6.5, rng), (yn1, H), True, "S")
    _band(b, rng, namer, _split(0.0, H, 4.0, 6.5, rng), (xe1, W), False, "W")
    lx1 = 8.0 + float(rng.integers(0, 2))
    b.wall_v(lx1, 0.0, yb)
    lobby = b.room("lobby", "lobby", (0.0, 0.0, lx1, yb))
    b.door(lobby, "N", lx1 / 2, 3.0)
    services = [
        ("kitchen", "kitchen"),
        ("restroom", "restroom-women"),
        ("restroom", "restroom-men"),
        ("print", "copy-room"),
        ("storage", namer("storage")),
    ]
    order = rng.permutation(len(services))
    services = [services[i] for i in order]
    cuts = _split(lx1, xe0, 4.5, 6.5, rng)
    _band(b, rng, namer, cuts, (0.0, yb), True, "N", kinds=services)

    # Open plan: 3 x 2 clusters of cubicles, a breakout zone east of them.
    xs = [2.0, 11.5, 21.0]
    ys = [7.0, 14.0]
    for x0 in xs:
        for y0 in ys:
            b.cubicle_cluster(x0, y0, 3, rng)
    # A loose line of cabinets and planters between the open plan and the north corridor.
    x = 1.5 + float(rng.uniform(0.0, 1.0))
    while x < 33.0:
        length = float(rng.uniform(0.6, 1.4))
        b.box(x, 21.0, x + length, 21.5)
        x += length + float(rng.uniform(2.5, 5.0))
    breakout = b.room("breakout", "breakout", (29.8, 6.6, 34.8, 19.4), walled=False)
    b.prepare(breakout, (32.3, 13.0))
    b.prepare(lobby)
    _furnish_all(b, rng)
    places = {
        "lobby": lobby.place,
        "open-plan-west": (1.05, 13.0),
        "open-plan-centre": (10.5, 13.0),
        "open-plan-east": (20.0, 13.0),
        "open-plan-south": (15.0, 6.0),
        "open-plan-north": (15.0, 20.0),
        "corridor-north": (18.0, 23.5),
        "corridor-east-north-end": (37.0, H - 1.0),
        "corridor-east-south-end": (37.0, 1.0),
    }
    return _finish(
        b,
        "office-open",
        "46 x 30 m office: open-plan cubicles and a breakout zone, rooms along two corridors",
        seed,
        places,
    )
