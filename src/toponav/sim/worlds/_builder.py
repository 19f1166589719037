"""Raster building blocks of the office-world generators.

A :class:`Building` draws walls, doors, furniture and cubicle partitions into
boolean masks at a fixed resolution. Coordinates are metres in the world
frame; the building's lower-left outer corner is ``(0, 0)`` and the grid
extends ``margin`` beyond it on every side (unknown space). A wall drawn at
coordinate ``y`` with thickness ``t`` cells covers rows
``k - t // 2 .. k - t // 2 + t - 1`` where ``k`` is the cell holding ``y``;
room interiors start two cells past a wall line, so every interior is
rectangular and free of wall cells.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

INNER_WALL = 3  # cells (0.15 m at 0.05 m/cell)
OUTER_WALL = 4  # cells (0.20 m)
PARTITION = 2  # cells (0.10 m cubicle partitions)

# Furniture recipes: (length [m] range along the wall, depth [m] range, mode, count range).
# "wall" items stand against a wall; "free" items stand in the room, 0.9 m from walls and each other.
RECIPES: dict[str, list[tuple[tuple[float, float], tuple[float, float], str, tuple[int, int]]]] = {
    "office": [
        ((1.4, 1.8), (0.7, 0.8), "wall", (1, 2)),
        ((0.8, 1.6), (0.4, 0.5), "wall", (1, 2)),
        ((0.8, 0.9), (0.8, 0.9), "free", (0, 1)),
    ],
    "meeting": [((1.8, 2.6), (1.0, 1.2), "free", (1, 1)), ((1.0, 1.6), (0.4, 0.5), "wall", (0, 1))],
    "conference": [((3.0, 4.0), (1.2, 1.4), "free", (1, 1)), ((1.2, 2.0), (0.45, 0.5), "wall", (1, 2))],
    "kitchen": [
        ((2.4, 3.6), (0.6, 0.65), "wall", (1, 1)),
        ((0.7, 0.75), (0.7, 0.75), "wall", (1, 1)),
        ((1.2, 1.6), (0.8, 0.9), "free", (1, 2)),
    ],
    "lobby": [
        ((1.8, 2.4), (0.7, 0.8), "free", (1, 1)),
        ((1.6, 2.0), (0.8, 0.9), "wall", (1, 3)),
        ((0.4, 0.5), (0.4, 0.5), "wall", (1, 3)),
    ],
    "restroom": [((1.2, 1.8), (0.5, 0.6), "wall", (1, 1)), ((0.9, 1.0), (1.4, 1.5), "wall", (1, 2))],
    "storage": [((1.2, 2.4), (0.4, 0.5), "wall", (2, 4))],
    "server": [((1.8, 2.4), (0.6, 0.7), "free", (1, 2)), ((0.6, 0.8), (0.6, 0.6), "wall", (1, 2))],
    "print": [((0.8, 1.0), (0.6, 0.7), "wall", (1, 2)), ((1.0, 1.6), (0.4, 0.5), "wall", (1, 1))],
    "lab": [
        ((2.0, 3.0), (0.8, 0.9), "free", (1, 2)),
        ((1.6, 2.4), (0.7, 0.8), "wall", (2, 3)),
        ((0.8, 1.2), (0.5, 0.5), "wall", (1, 2)),
    ],
    "breakout": [((1.6, 2.0), (0.8, 0.9), "free", (2, 3)), ((0.7, 0.9), (0.6, 0.7), "free", (1, 2))],
}

_FREE_GAP = 0.9  # [m] free-standing furniture keeps this from walls and other furniture
_WALL_GAP = 0.15  # [m] between two wall-standing items
_TRIES = 40


@dataclass
class Room:
    """A room (or a wall-less zone) of a building.

    ``box`` holds the wall centre lines ``(x0, y0, x1, y1)`` [m]; ``doors``
    holds each door's centre on its wall line and the unit normal pointing
    into the room.
    """

    name: str
    kind: str
    box: tuple[float, float, float, float]
    walled: bool = True
    doors: list[tuple[float, float, float, float, float]] = field(default_factory=list)
    place: tuple[float, float] | None = None


class Building:
    """Masks of one building under construction.

    Parameters
    ----------
    width, height
        Outer size [m] of the building.
    resolution
        Cell side [m].
    margin
        Unknown space [m] around the building.
    """

    def __init__(self, width: float, height: float, resolution: float = 0.05, margin: float = 0.5) -> None:
        self.width, self.height = float(width), float(height)
        self.res = float(resolution)
        self.margin = float(margin)
        self.origin = (-self.margin, -self.margin, 0.0)
        cols = self.k(self.width + self.margin) + 1
        rows = self.k(self.height + self.margin) + 1
        shape = (rows, cols)
        self.inside = np.zeros(shape, dtype=bool)
        self.walls = np.zeros(shape, dtype=bool)
        self.partitions = np.zeros(shape, dtype=bool)
        self.furniture = np.zeros(shape, dtype=bool)
        self.reserved = np.zeros(shape, dtype=bool)
        self.rooms: list[Room] = []
        self.places: dict[str, tuple[float, float]] = {}
        self._doors: list[tuple[int, int, int, int]] = []
        k0, kx, ky = self.k(0.0), self.k(self.width), self.k(self.height)
        self.inside[k0:ky, k0:kx] = True
        self.wall_h(0.0, 0.0, self.width, OUTER_WALL)
        self.wall_h(self.height, 0.0, self.width, OUTER_WALL)
        self.wall_v(0.0, 0.0, self.height, OUTER_WALL)
        self.wall_v(self.width, 0.0, self.height, OUTER_WALL)

    # -- coordinates -------------------------------------------------------------------------
    def k(self, v: float) -> int:
        """Index of the cell holding coordinate ``v`` [m] (rows for y, columns for x)."""
        return int(math.floor((v + self.margin) / self.res + 1e-6))

    def centre(self, r: float, c: float) -> tuple[float, float]:
        """World point [m] of continuous cell coordinates ``(r, c)``."""
        return (c * self.res - self.margin, r * self.res - self.margin)

    # -- walls and doors ---------------------------------------------------------------------
    def wall_h(self, y: float, x0: float, x1: float, t: int = INNER_WALL) -> None:
        """A wall along x at ``y`` from ``x0`` to ``x1`` [m], ``t`` cells thick."""
        r = self.k(y) - t // 2
        c0, c1 = self.k(x0) - t // 2, self.k(x1) - t // 2 + t
        self.walls[r : r + t, c0:c1] = True

    def wall_v(self, x: float, y0: float, y1: float, t: int = INNER_WALL) -> None:
        """A wall along y at ``x`` from ``y0`` to ``y1`` [m], ``t`` cells thick."""
        c = self.k(x) - t // 2
        r0, r1 = self.k(y0) - t // 2, self.k(y1) - t // 2 + t
        self.walls[r0:r1, c : c + t] = True

    def box_walls(self, box: tuple[float, float, float, float], t: int = INNER_WALL) -> None:
        """The four walls of ``box = (x0, y0, x1, y1)`` [m]."""
        x0, y0, x1, y1 = box
        self.wall_h(y0, x0, x1, t)
        self.wall_h(y1, x0, x1, t)
        self.wall_v(x0, y0, y1, t)
        self.wall_v(x1, y0, y1, t)

    def opening(self, x: float, y: float, horizontal: bool, width: float) -> None:
        """An opening of ``width`` [m] centred at ``(x, y)`` in a wall along x (``horizontal``) or y."""
        half = 3
        if horizontal:
            c0, c1 = self.k(x - width / 2), self.k(x + width / 2)
            r = self.k(y)
            self._doors.append((r - half, r + half, c0, c1))
        else:
            r0, r1 = self.k(y - width / 2), self.k(y + width / 2)
            c = self.k(x)
            self._doors.append((r0, r1, c - half, c + half))

    # -- rooms -------------------------------------------------------------------------------
    def room(self, name: str, kind: str, box, walled: bool = True) -> Room:
        """Register a room (its walls are drawn separately) and return it."""
        rm = Room(name, kind, tuple(float(v) for v in box), walled)
        self.rooms.append(rm)
        return rm

    def door(self, room: Room, side: str, pos: float, width: float) -> None:
        """A door in ``room``'s wall ``side`` (``"S"``, ``"N"``, ``"W"``, ``"E"``) centred at ``pos`` [m]."""
        x0, y0, x1, y1 = room.box
        if side == "S":
            x, y, nx, ny, horiz = pos, y0, 0.0, 1.0, True
        elif side == "N":
            x, y, nx, ny, horiz = pos, y1, 0.0, -1.0, True
        elif side == "W":
            x, y, nx, ny, horiz = x0, pos, 1.0, 0.0, False
        elif side == "E":
            x, y, nx, ny, horiz = x1, pos, -1.0, 0.0, False
        else:
            raise ValueError(f"side must be one of S, N, W, E, got {side!r}")
        self.opening(x, y, horiz, width)
        room.doors.append((x, y, nx, ny, width))

    def interior(self, room: Room) -> tuple[int, int, int, int]:
        """Cell bounds ``(r0, r1, c0, c1)`` (end exclusive) of a room's wall-free interior."""
        x0, y0, x1, y1 = room.box
        pad = 2 if room.walled else 0
        return self.k(y0) + pad, self.k(y1) - pad, self.k(x0) + pad, self.k(x1) - pad

    def room_centre(self, room: Room) -> tuple[float, float]:
        r0, r1, c0, c1 = self.interior(room)
        return self.centre((r0 + r1) / 2.0, (c0 + c1) / 2.0)

    # -- keep-clear zones --------------------------------------------------------------------
    def _window(self, x0: float, y0: float, x1: float, y1: float):
        r0, r1 = max(self.k(y0), 0), min(self.k(y1) + 1, self.walls.shape[0])
        c0, c1 = max(self.k(x0), 0), min(self.k(x1) + 1, self.walls.shape[1])
        rr, cc = np.mgrid[r0:r1, c0:c1]
        px, py = self.centre(rr + 0.5, cc + 0.5)
        return (slice(r0, r1), slice(c0, c1)), px, py

    def reserve_capsule(self, a, b, radius: float) -> None:
        """Keep clear every cell within ``radius`` [m] of the segment ``a``-``b``."""
        (ax, ay), (bx, by) = a, b
        win, px, py = self._window(
            min(ax, bx) - radius, min(ay, by) - radius, max(ax, bx) + radius, max(ay, by) + radius
        )
        dx, dy = bx - ax, by - ay
        L2 = dx * dx + dy * dy
        if L2 > 0:
            u = np.clip(((px - ax) * dx + (py - ay) * dy) / L2, 0.0, 1.0)
        else:
            u = np.zeros_like(px)
        d = np.hypot(px - (ax + u * dx), py - (ay + u * dy))
        self.reserved[win] |= d <= radius

    def reserve_rect(self, x0: float, y0: float, x1: float, y1: float) -> None:
        """Keep clear a rectangle [m]."""
        self.reserved[self.k(y0) : self.k(y1), self.k(x0) : self.k(x1)] = True

    # -- furniture ---------------------------------------------------------------------------
    def box(self, x0: float, y0: float, x1: float, y1: float, partition: bool = False) -> None:
        """A solid box [m] in the world only: furniture, or a cubicle partition."""
        target = self.partitions if partition else self.furniture
        target[self.k(y0) : self.k(y1), self.k(x0) : self.k(x1)] = True

    def partition_h(self, y: float, x0: float, x1: float) -> None:
        """A cubicle partition along x at ``y`` from ``x0`` to ``x1`` [m]."""
        r = self.k(y) - PARTITION // 2
        self.partitions[r : r + PARTITION, self.k(x0) : self.k(x1)] = True

    def partition_v(self, x: float, y0: float, y1: float) -> None:
        """A cubicle partition along y at ``x`` from ``y0`` to ``y1`` [m]."""
        c = self.k(x) - PARTITION // 2
        self.partitions[self.k(y0) : self.k(y1), c : c + PARTITION] = True

    def prepare(self, room: Room, place: tuple[float, float] | None = None) -> tuple[float, float]:
        """Set the room's named-place point and keep clear its doors' approaches to it."""
        clear = 1.0
        if place is not None:
            p = place
        elif room.kind == "meeting" and room.doors:
            # The table takes the middle of a meeting room: its place is just inside the door.
            x, y, nx, ny, _w = room.doors[0]
            p = (x + nx * 1.4, y + ny * 1.4)
            clear = 0.8
        else:
            p = self.room_centre(room)
        room.place = p
        self.reserve_capsule(p, p, clear)
        for x, y, nx, ny, w in room.doors:
            inner = (x + nx * 0.6, y + ny * 0.6)
            self.reserve_capsule((x + nx * 0.1, y + ny * 0.1), inner, w / 2 + 0.25)
            self.reserve_capsule(inner, p, 0.65)
        return p

    def furnish(self, room: Room, rng: np.random.Generator, recipe: str | None = None) -> int:
        """Put the recipe's furniture into ``room`` where it fits; return the number of items placed.

        Items never touch the room's reserved zones (see :meth:`prepare`).
        """
        r0, r1, c0, c1 = self.interior(room)
        items = 0
        gap_wall = max(1, round(_WALL_GAP / self.res))
        gap_free = round(_FREE_GAP / self.res)
        for (l_lo, l_hi), (d_lo, d_hi), mode, (n_lo, n_hi) in RECIPES[recipe or room.kind]:
            for _ in range(int(rng.integers(n_lo, n_hi + 1))):
                L = round(rng.uniform(l_lo, l_hi) / self.res)
                D = round(rng.uniform(d_lo, d_hi) / self.res)
                if mode == "wall" and not room.walled:
                    continue
                for _try in range(_TRIES):
                    if mode == "wall":
                        side = int(rng.integers(4))
                        if side in (0, 1):  # south / north wall: length along x
                            h, w = D, L
                            if w > c1 - c0 or h > r1 - r0:
                                continue
                            cc = int(rng.integers(c0, c1 - w + 1))
                            rr = r0 if side == 0 else r1 - h
                        else:  # west / east wall: length along y
                            h, w = L, D
                            if w > c1 - c0 or h > r1 - r0:
                                continue
                            rr = int(rng.integers(r0, r1 - h + 1))
                            cc = c0 if side == 2 else c1 - w
                        gap = gap_wall
                    else:
                        h, w = (D, L) if rng.random() < 0.5 else (L, D)
                        lo_r, hi_r = r0 + gap_free, r1 - gap_free - h
                        lo_c, hi_c = c0 + gap_free, c1 - gap_free - w
                        if hi_r < lo_r or hi_c < lo_c:
                            break
                        rr = int(rng.integers(lo_r, hi_r + 1))
                        cc = int(rng.integers(lo_c, hi_c + 1))
                        gap = gap_free
                    if self.reserved[rr : rr + h, cc : cc + w].any():
                        continue
                    g0r, g0c = max(rr - gap, 0), max(cc - gap, 0)
                    if self.furniture[g0r : rr + h + gap, g0c : cc + w + gap].any():
                        continue
                    self.furniture[rr : rr + h, cc : cc + w] = True
                    items += 1
                    break
        return items

    # -- cubicles ----------------------------------------------------------------------------
    def cubicle_cluster(
        self,
        x0: float,
        y0: float,
        ncols: int,
        rng: np.random.Generator,
        size: float = 2.5,
        opening: float = 1.0,
    ) -> None:
        """Two back-to-back rows of ``ncols`` cubicles of side ``size`` [m] from ``(x0, y0)``.

        The lower row opens south, the upper row north; each cubicle has an
        L-shaped or straight desk against its back partition.
        """
        x1, ym, y1 = x0 + ncols * size, y0 + size, y0 + 2 * size
        self.partition_h(ym, x0, x1)
        for i in range(ncols + 1):
            self.partition_v(x0 + i * size, y0, y1)
        t = PARTITION * self.res
        for edge, back, facing in ((y0, ym, -1.0), (y1, ym, 1.0)):
            for i in range(ncols):
                a, b = x0 + i * size, x0 + (i + 1) * size
                left = rng.random() < 0.5
                if left:
                    o0 = a + 0.35
                else:
                    o0 = b - 0.35 - opening
                o1 = o0 + opening
                self.partition_h(edge, a, o0)
                self.partition_h(edge, o1, b)
                # The desk: along the back partition, plus a return on the side away from the opening.
                depth = 0.7
                if facing < 0:
                    self.box(a + t, back - t / 2 - depth, b - t, back - t / 2)
                else:
                    self.box(a + t, back + t / 2, b - t, back + t / 2 + depth)
                if rng.random() < 0.7:
                    ret = 1.0
                    if left:
                        xs = (b - t - 0.6, b - t)
                    else:
                        xs = (a + t, a + t + 0.6)
                    if facing < 0:
                        self.box(xs[0], back - t / 2 - depth - ret, xs[1], back - t / 2 - depth)
                    else:
                        self.box(xs[0], back + t / 2 + depth, xs[1], back + t / 2 + depth + ret)

    # -- output ------------------------------------------------------------------------------
    def carve_doors(self) -> None:
        """Open every door and opening in the walls (partitions and furniture stay)."""
        for r0, r1, c0, c1 in self._doors:
            self.walls[r0:r1, c0:c1] = False
