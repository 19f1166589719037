"""The teach-and-repeat experiment's building: 7 rooms off one corridor, 15 named places.

Like the visual path-control paper's test floor (7 rooms, 6 corridor
segments, 15 place names): a 24 m x 13 m floor with a 2 m corridor along its
middle, four rooms south of it and three north, doors 1.2 m wide, furniture
in the rooms. Names: the seven rooms, two spots in the large north room
(``lab-desk``, ``lab-bench``), and six corridor spots in front of the doors
and at the ends (``hall-*``), which cut the corridor into 6 segments.
:data:`TOUR` is a teach tour over every edge of the place graph.
"""

from __future__ import annotations

import numpy as np

from toponav.sim.worlds._builder import Building
from toponav.sim.worlds.generators import RESOLUTION, GeneratedWorld, _finish, _furnish_all

DOOR = 1.2
CORRIDOR = (5.5, 7.5)

TOUR = [
    "hall-west",
    "hall-3",
    "office-1",
    "hall-3",
    "office-2",
    "hall-3",
    "hall-9",
    "kitchen",
    "hall-9",
    "hall-12",
    "lab-desk",
    "lab-bench",
    "lab-desk",
    "hall-12",
    "hall-15",
    "office-3",
    "hall-15",
    "hall-21",
    "store",
    "hall-21",
    "meeting",
    "hall-21",
    "hall-east",
]
"""A teach tour that drives every edge once each way or more, naming every place it passes."""


def teach_floor(seed: int = 0) -> GeneratedWorld:
    """The 24 m x 13 m floor (furniture drawn with ``seed``)."""
    rng = np.random.default_rng(seed)
    W, H = 24.0, 13.0
    b = Building(W, H, RESOLUTION)
    y0, y1 = CORRIDOR
    b.wall_h(y0, 0.0, W)
    b.wall_h(y1, 0.0, W)
    south = [
        ("office-1", 0.0, 6.0, 3.0),
        ("kitchen", 6.0, 12.0, 9.0),
        ("office-3", 12.0, 18.0, 15.0),
        ("store", 18.0, 24.0, 21.0),
    ]
    north = [("office-2", 0.0, 8.0, 3.0), ("lab", 8.0, 16.0, 12.0), ("meeting", 16.0, 24.0, 21.0)]
    rooms = {}
    for name, xa, xb, door in south:
        if xa > 0:
            b.wall_v(xa, 0.0, y0)
        rm = b.room(name, "office", (xa, 0.0, xb, y0))
        b.door(rm, "N", door, DOOR)
        rooms[name] = rm
    for name, xa, xb, door in north:
        if xa > 0:
            b.wall_v(xa, y1, H)
        rm = b.room(name, "lab" if name == "lab" else "office", (xa, y1, xb, H))
        b.door(rm, "S", door, DOOR)
        rooms[name] = rm
    for name, rm in rooms.items():
        if name == "lab":
            continue
        x, _y, _nx, _ny, _w = rm.doors[0]
        inward = 2.2 if rm.box[1] >= y1 else -2.2
        b.prepare(rm, (x, (y1 if inward > 0 else y0) + inward))
    lab = rooms["lab"]
    b.prepare(lab, (12.0, y1 + 2.0))
    for p in ((14.5, y1 + 3.5),):
        b.reserve_capsule((12.0, y1 + 2.0), p, 0.7)
    _furnish_all(b, rng)
    yc = (y0 + y1) / 2
    places = {
        "hall-west": (1.0, yc),
        "hall-3": (3.0, yc),
        "hall-9": (9.0, yc),
        "hall-12": (12.0, yc),
        "hall-15": (15.0, yc),
        "hall-21": (21.0, yc),
        "hall-east": (23.0, yc),
        "lab-desk": (12.0, y1 + 2.0),
        "lab-bench": (14.5, y1 + 3.5),
    }
    gw = _finish(b, "teach-floor", "24 x 13 m floor: 7 rooms off one corridor, 15 named places", seed, places)
    gw.places.pop("lab", None)
    return gw


__all__ = ["TOUR", "teach_floor"]
