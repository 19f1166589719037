"""Fuzz toponav's parsers: generated and mutated inputs, counting untyped exceptions and hangs.

::

    python benchmarks/fuzz.py --cases 100000                  # every parser, 100 000 cases each
    python benchmarks/fuzz.py --cases 2000 --parser carmen    # one parser
    python benchmarks/fuzz.py --list

Each parser gets cases of two kinds, both drawn by hypothesis (seeded, so a
run is reproducible): documents *generated* from the format's fields with
values of any type and size (numbers at the edges: NaN, inf, -1, 0, 1e308,
huge integers; strings, lists, maps, nulls), and *mutations* of valid files
(bit flips, bytes set to 0x00/0xff, chunks deleted, duplicated or inserted,
truncation; in text, numbers swapped for edge values, lines deleted, swapped
or repeated; two files spliced). A case passes when the parser returns or
raises one of toponav's typed errors (:class:`toponav.core.errors.ToponavError`);
any other exception is *untyped*, and a case that takes more than
``--timeout`` seconds (1 s) of CPU time (or 10 times that of wall time: a
blocked read) is a *hang*; a hang is run once more before it counts. The summary table counts both per
parser; ``--save DIR`` keeps the inputs of the failing cases.

The exit code is 1 when any parser had an untyped exception or a hang.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import gzip
import json
import math
import os
import random
import re
import shutil
import signal
import sys
import tempfile
import time
import traceback
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

os.environ.setdefault("OPENCV_LOG_LEVEL", "OFF")  # the parsers' own errors say what went wrong

try:
    from hypothesis import HealthCheck, Phase, given, settings
    from hypothesis import seed as hyp_seed
    from hypothesis import strategies as st
except ImportError:  # pragma: no cover - told to the user below
    st = None

from toponav.core.errors import ToponavError

Files = dict[str, bytes]
"""One case: file name -> content; the first file is the one handed to the parser."""

EDGE_NUMBERS = ["nan", "-nan", "inf", "-inf", "-1", "0", "-0", "1e308", "1e309", "-1e308", "1e-320",
                "99999999999999999999999", "-99999999999999999999999", "4294967296", "2147483648", "0x10",
                "1_000", "", "[]", "{}", "null", "true", "~", "'", '"', "[1, 2", "{a: b"]  # fmt: skip


# -- valid seed files --------------------------------------------------------------------------


def _grid(rows=40, cols=60, seed=0):
    from toponav.maps.grid import GridGeometry, OccupancyGrid

    occ = np.zeros((rows, cols), dtype=bool)
    occ[0, :] = occ[-1, :] = occ[:, 0] = occ[:, -1] = True
    occ[: rows // 2, cols // 2] = True
    rng = np.random.default_rng(seed)
    occ[rng.integers(1, rows - 1, 8), rng.integers(1, cols - 1, 8)] = True
    data = np.where(occ, 100, 0).astype(np.int8)
    data[-3:, -5:] = -1
    return OccupancyGrid(data, GridGeometry(0.1, (-1.0, -2.0, 0.0), occ.shape))


def _read_dir(d: Path) -> Files:
    return {p.name: p.read_bytes() for p in sorted(d.iterdir()) if p.is_file()}


def _ros_map_seeds(tmp: Path) -> list[Files]:
    from toponav.io.ros_map import save_ros_map

    out = []
    for i, (img, mode) in enumerate([("map.pgm", "trinary"), ("map.png", "trinary"), ("map.png", "scale")]):
        d = tmp / f"rm{i}"
        d.mkdir()
        save_ros_map(_grid(seed=i), d / "map.yaml", img, mode=mode)
        f = _read_dir(d)
        out.append({"map.yaml": f.pop("map.yaml"), **f})
    return out


SCENARIO = """name: fuzz
world: {map: map.yaml}
prior: {kind: grid, map: map.yaml}
places:
  a: {prior: [0.5, 0.5], world: [0.5, 0.5]}
  b: {prior: [4.0, 1.0], world: [4.0, 1.0]}
start: {place: a, theta: 0.0}
tasks: [b, a]
method: metric
robot: {radius: 0.2, max_speed: 0.6, lidar: {beams: 90, fov_deg: 270, max_range: 8.0}}
trials: 2
limits: {time_per_task_s: 60}
success_radius: 0.5
"""


def _scenario_seeds(tmp: Path) -> list[Files]:
    maps = _ros_map_seeds(tmp)[0]
    other = (
        SCENARIO.replace("trials: 2", "seeds: [3, 4]")
        .replace("method: metric", "method: sketch")
        .replace("kind: grid", "kind: sketch")
    )
    return [{"scenario.yaml": SCENARIO.encode(), **maps}, {"scenario.yaml": other.encode(), **maps}]


def _plan_image(w=140, h=90, seed=0) -> np.ndarray:
    g = np.full((h, w), 255, np.uint8)
    t = 2
    g[10 : 10 + t, 10 : w - 10] = g[h - 10 - t : h - 10, 10 : w - 10] = 0
    g[10 : h - 10, 10 : 10 + t] = g[10 : h - 10, w - 10 - t : w - 10] = 0
    g[10 : h // 2 - 6, w // 2 : w // 2 + t] = g[h // 2 + 6 : h - 10, w // 2 : w // 2 + t] = 0
    g[h // 2 : h // 2 + t, 10 : w // 3] = 0
    rng = np.random.default_rng(seed)
    if seed:
        g = np.clip(g.astype(int) + rng.integers(-20, 20, g.shape), 0, 255).astype(np.uint8)
    return g


def _png(a: np.ndarray) -> bytes:
    import cv2

    ok, buf = cv2.imencode(".png", a)
    assert ok
    return buf.tobytes()


def _topomap(tmp: Path):
    from toponav.maps.floorplan import import_floorplan
    from toponav.topology.build_floorplan import build_floorplan_topomap

    plan = import_floorplan(_plan_image(), 0.1)
    return build_floorplan_topomap(plan.grid, {"hall": np.array([3.0, 3.0]), "room": np.array([11.0, 6.0])})


def _topomap_seeds(tmp: Path) -> list[Files]:
    return [{"map.json": (_topomap(tmp).to_json_str(indent=1) + "\n").encode()}]


def _geojson_seeds(tmp: Path) -> list[Files]:
    from toponav.io.route_geojson import save_route_geojson

    save_route_geojson(_topomap(tmp), tmp / "route.geojson")
    return [{"route.geojson": (tmp / "route.geojson").read_bytes()}]


def _carmen_lines(n=30, seed=0) -> list[str]:
    rng = np.random.default_rng(seed)
    lines = ["# CARMEN Logfile", "PARAM robot_front_laser_max 50.0 nohost 0.0"]
    for i in range(n):
        r = " ".join(f"{v:.2f}" for v in rng.uniform(0.3, 12.0, 90))
        p = f"{0.1 * i:.4f} 0.0000 {0.01 * i:.4f}"
        lines.append(f"ODOM {p} 0.1 0.0 0.0 {i:.3f} nohost {i:.3f}")
        if i % 2:
            lines.append(f"FLASER 90 {r} {p} {p} {i + 0.05:.3f} nohost {i + 0.05:.3f}")
        else:
            lines.append(
                f"ROBOTLASER1 0 -1.5708 3.1416 0.0353 50.0 0.01 0 90 {r} 0 {p} {p} 0.1 0.0 0.0 0.2 0.3"
                f" {i + 0.05:.3f} nohost {i + 0.05:.3f}"
            )
    return lines


def _carmen_seeds(tmp: Path) -> list[Files]:
    text = ("\n".join(_carmen_lines()) + "\n").encode()
    old = ("\n".join(x for x in _carmen_lines(seed=1) if not x.startswith("ROBOTLASER")) + "\n").encode()
    return [{"run.log": text}, {"run.log": gzip.compress(text, mtime=0)}, {"old.clf": old}]


def _g2o_seeds(tmp: Path) -> list[Files]:
    lines = [f"VERTEX_SE2 {k} {0.5 * k} {0.1 * k} {0.05 * k}" for k in range(8)]
    lines += [f"EDGE_SE2 {k} {k + 1} 0.5 0.1 0.05 100 0 0 100 0 400" for k in range(7)]
    lines += ["EDGE_SE2 7 0 -3.5 -0.7 -0.35 10 1 0 10 0 40"]
    return [{"graph.g2o": ("\n".join(lines) + "\n").encode()}]


def _cmu_seeds(tmp: Path) -> list[Files]:
    rng = np.random.default_rng(3)
    lines = []
    for i in range(30):
        x, y, th = 400 + 5 * i, 300.0, 0.01 * i
        lines.append(f"O {x:.2f} {y:.2f} {th:.4f} {0.1 * i:.3f}")
        r = " ".join(str(int(v)) for v in rng.uniform(30, 900, 180))
        lines.append(f"L {x:.2f} {y:.2f} {th:.4f} {x + 25:.2f} {y:.2f} {th:.4f} {r} {0.1 * i + 0.05:.3f}")
    text = ("\n".join(lines) + "\n").encode()
    rows = ["robot_specifications->global_mapsize_x 400", "robot_specifications->global_mapsize_y 300",
            "robot_specifications->resolution 10", "robot_specifications->autoshifted_x 0",
            "robot_specifications->autoshifted_y 0", "", "global_map[0]: 40 30"]  # fmt: skip
    m = np.ones((40, 30))
    m[0, :] = m[-1, :] = m[:, 0] = m[:, -1] = 0.0
    m[5:8, 5:8] = -1
    rows += [" ".join(f"{v:g}" for v in row) for row in m]
    wean = ("\n".join(rows) + "\n").encode()
    return [{"robotdata.log": text}, {"robotdata.log.gz": gzip.compress(text, mtime=0)}, {"wean.dat": wean}]


def _bag_seeds(tmp: Path) -> list[Files]:
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    ts = get_typestore(Stores.ROS1_NOETIC)
    T = ts.types
    Time, Header = T["builtin_interfaces/msg/Time"], T["std_msgs/msg/Header"]
    Point, Quat, Vec = T["geometry_msgs/msg/Point"], T["geometry_msgs/msg/Quaternion"], T["geometry_msgs/msg/Vector3"]

    def header(stamp, frame):
        sec = int(stamp)
        return Header(seq=0, stamp=Time(sec=sec, nanosec=int((stamp - sec) * 1e9)), frame_id=frame)

    def pose(x, y, th):
        q = Quat(x=0.0, y=0.0, z=math.sin(th / 2), w=math.cos(th / 2))
        return T["geometry_msgs/msg/Pose"](position=Point(x=x, y=y, z=0.0), orientation=q)

    path = tmp / "drive.bag"
    rng = np.random.default_rng(4)
    zero = Vec(x=0.0, y=0.0, z=0.0)
    with Writer(path) as w:
        c_scan = w.add_connection("/scan", "sensor_msgs/msg/LaserScan", typestore=ts)
        c_odom = w.add_connection("/odom", "nav_msgs/msg/Odometry", typestore=ts)
        for i in range(12):
            t = 100.0 + 0.1 * i
            od = T["nav_msgs/msg/Odometry"](
                header=header(t, "odom"), child_frame_id="base_link",
                pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=pose(0.1 * i, 0.0, 0.0), covariance=np.zeros(36)),
                twist=T["geometry_msgs/msg/TwistWithCovariance"](
                    twist=T["geometry_msgs/msg/Twist"](linear=zero, angular=zero),
                    covariance=np.zeros(36)),
            )  # fmt: skip
            w.write(c_odom, int(t * 1e9), ts.serialize_ros1(od, "nav_msgs/msg/Odometry"))
            sc = T["sensor_msgs/msg/LaserScan"](
                header=header(t + 0.05, "laser"), angle_min=-1.57, angle_max=1.57, angle_increment=3.14 / 60,
                time_increment=0.0, scan_time=0.1, range_min=0.05, range_max=8.0,
                ranges=rng.uniform(0.5, 7.0, 61).astype(np.float32), intensities=np.zeros(0, dtype=np.float32),
            )  # fmt: skip
            w.write(c_scan, int((t + 0.05) * 1e9), ts.serialize_ros1(sc, "sensor_msgs/msg/LaserScan"))
    return [{"drive.bag": path.read_bytes()}]


def _sketch_image(seed=0) -> np.ndarray:
    import cv2

    g = np.full((100, 150), 255, np.uint8)
    rng = np.random.default_rng(seed)
    pts = [(10, 10), (140, 12), (138, 90), (12, 88)]
    for a, b in zip(pts, pts[1:] + pts[:1], strict=True):
        cv2.line(g, a, b, 0, 2)
    cv2.line(g, (75, 12), (76, 45), 0, 2)
    cv2.line(g, (76, 60), (75, 88), 0, 2)
    if seed:
        g = np.clip(g.astype(int) + rng.integers(-30, 30, g.shape), 0, 255).astype(np.uint8)
    return g


def _sketch_seeds(tmp: Path) -> list[Files]:
    return [{"sketch.png": _png(_sketch_image())}, {"sketch.png": _png(_sketch_image(1))}]


def _floorplan_seeds(tmp: Path) -> list[Files]:
    return [{"plan.png": _png(_plan_image())}, {"plan.png": _png(_plan_image(seed=1))}]


# -- parsers -----------------------------------------------------------------------------------


def _parse_ros_map(path: Path, knob: float) -> None:
    from toponav.io.ros_map import load_ros_map

    load_ros_map(path)


def _parse_scenario(path: Path, knob: float) -> None:
    from toponav.eval.scenario import load_scenario

    sc = load_scenario(path, max_trials=1000)
    sc.with_overrides(trials=int(knob * 5) + 1 if knob < 0.9 else None, max_trials=1000)


def _parse_topomap(path: Path, knob: float) -> None:
    from toponav.topology.graph import TopoMap

    TopoMap.load(path)


def _parse_geojson(path: Path, knob: float) -> None:
    from toponav.io.route_geojson import load_route_geojson

    load_route_geojson(path)


def _parse_g2o(path: Path, knob: float) -> None:
    from toponav.io.g2o import read_g2o

    g = read_g2o(path)
    if knob < 0.3 and len(g) <= 50:
        from toponav.localization.relaxation import RelaxConfig, relax

        relax(g, RelaxConfig(backend="scipy", max_iterations=5))


def _parse_carmen(path: Path, knob: float) -> None:
    from toponav.io.carmen import read_carmen
    from toponav.io.logs import read_log

    if knob < 0.5:
        read_carmen(path, poses="auto" if knob < 0.25 else "raw", laser="front" if knob < 0.4 else "rear")
    else:
        read_log(path, allow_partial=knob < 0.75, max_scans=None if knob < 0.9 else 5)


def _parse_cmu(path: Path, knob: float) -> None:
    from toponav.io.cmu import read_cmu_log, read_wean_map

    if path.name.startswith("wean"):
        read_wean_map(path)
    else:
        read_cmu_log(path, max_scans=None if knob < 0.8 else 3)


def _parse_bag(path: Path, knob: float) -> None:
    from toponav.io.logs import read_log
    from toponav.io.rosbag import bag_topics

    if knob < 0.3:
        bag_topics(path)
    else:
        read_log(path, allow_partial=knob < 0.6)


def _resolution(knob: float) -> float:
    return [0.05, 0.1, 0.02, 0.5, 0.0, -1.0, float("nan"), float("inf"), 1e-9, 1e6][int(knob * 10) % 10]


def _parse_sketch(path: Path, knob: float) -> None:
    from toponav.maps.sketch import import_sketch

    import_sketch(path, _resolution(knob) if knob > 0.8 else 0.05)


def _parse_floorplan(path: Path, knob: float) -> None:
    from toponav.maps.floorplan import import_floorplan

    import_floorplan(path, _resolution(knob) if knob > 0.8 else 0.1, force=knob < 0.2)


# -- generated documents -----------------------------------------------------------------------


@functools.cache
def _any_value():
    leaf = st.one_of(
        st.none(),
        st.booleans(),
        st.integers(min_value=-(2**70), max_value=2**70),
        st.floats(allow_nan=True, allow_infinity=True),
        st.text(max_size=12),
        st.sampled_from([0, -1, 1, 0.5, 1e308, -1e308, 1e-320, 2**63, "nan", "inf", "", "a", "map.pgm", "a/../b"]),
    )
    return st.recursive(leaf, lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=6), c, max_size=4),
                        max_leaves=8)  # fmt: skip


def _tree_edit(doc, draw) -> object:
    """Replace, delete or add values at 1-3 random places of a parsed YAML/JSON document (edited in place).

    The place is a random walk down from the root (hypothesis draws the walk's seed and the values).
    """
    rng = random.Random(draw(st.integers(0, 2**63)))
    for _ in range(rng.randint(1, 3)):
        parent, key, cur = None, None, doc
        while isinstance(cur, dict | list) and cur and rng.random() < 0.85:
            k = rng.choice(list(cur)) if isinstance(cur, dict) else rng.randrange(len(cur))
            parent, key, cur = cur, k, cur[k]
        op = rng.choice(["set", "set", "delete", "add"])
        if op == "set" or parent is None and op == "delete":
            if parent is None:
                doc = draw(_any_value())
                continue
            parent[key] = draw(_any_value())
        elif op == "delete":
            del parent[key]
        elif isinstance(cur, dict):
            cur[draw(st.text(max_size=8))] = draw(_any_value())
        elif isinstance(cur, list):
            cur.insert(rng.randint(0, len(cur)), draw(_any_value()))
        elif parent is not None:
            parent[key] = draw(_any_value())
    return doc


def _dump_yaml(doc) -> bytes:
    import yaml

    try:
        return yaml.safe_dump(doc, allow_unicode=True).encode("utf-8", "surrogatepass")
    except (yaml.YAMLError, ValueError, TypeError, UnicodeEncodeError):
        return b"{}"


def _dump_json(doc) -> bytes:
    try:
        return json.dumps(doc, allow_nan=True).encode("utf-8", "surrogatepass")
    except (ValueError, TypeError, UnicodeEncodeError):
        return b"{}"


def _hostile_text(kind: str, draw) -> bytes:
    """Documents that are small on disk and huge in memory or depth: deep nesting, an alias bomb."""
    depth = draw(st.sampled_from([150, 250, 1000, 5000, 100000]))
    what = draw(st.sampled_from(["flow", "block", "bomb", "long"] if kind == "yaml" else ["flow", "long"]))
    if what == "flow":
        return (
            ("[" * depth + "]" * depth).encode()
            if draw(st.booleans())
            else ('{"a":' * depth + "1" + "}" * depth).encode()
        )
    if what == "block":
        return "".join(" " * i + f"k{i}:\n" for i in range(min(depth, 3000))).encode()
    if what == "bomb":
        levels = draw(st.integers(3, 10))
        lines = ["l0: &l0 [x, x, x, x, x, x, x, x, x]"]
        lines += [f"l{i}: &l{i} [{', '.join([f'*l{i - 1}'] * 9)}]" for i in range(1, levels)]
        key = draw(st.sampled_from(["places", "tasks", "image", "origin", "robot", "resolution"]))
        return ("\n".join(lines) + f"\n{key}: *l{levels - 1}\n").encode()
    return ("[" + ", ".join(["1e308"] * min(depth, 20000)) + "]").encode()


def _doc_case(kind: str):
    """Cases generated from a valid document's fields (YAML or JSON) by hypothesis."""

    def build(seeds: list[Files]):
        @st.composite
        def case(draw):
            files = dict(draw(st.sampled_from(seeds)))
            name = next(iter(files))
            if draw(st.integers(0, 19)) == 0:  # 1 in 20: a hostile document
                files[name] = _hostile_text(kind, draw)
                return files
            if kind == "yaml":
                import yaml

                doc = yaml.safe_load(files[name].decode())
                files[name] = _dump_yaml(_tree_edit(doc, draw))
            else:
                doc = json.loads(files[name].decode())
                files[name] = _dump_json(_tree_edit(doc, draw))
            return files

        return case()

    return build


def _png_claiming(w: int, h: int) -> bytes:
    """A well-formed PNG (right CRCs) whose header says ``w`` x ``h`` grey pixels, with one row of data."""
    import struct
    import zlib

    def chunk(tag: bytes, data: bytes) -> bytes:
        return struct.pack(">I", len(data)) + tag + data + struct.pack(">I", zlib.crc32(tag + data) & 0xFFFFFFFF)

    ihdr = struct.pack(">IIBBBBB", w, h, 8, 0, 0, 0, 0)
    row = zlib.compress(b"\x00" + b"\xff" * min(w, 1 << 16))
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", row) + chunk(b"IEND", b"")


def _pixel_edit(seeds: list[Files], draw) -> bytes:
    """A seed drawing with strokes, blocks, noise, a crop, a rescale or an inversion, re-encoded as PNG."""
    import cv2

    g = cv2.imdecode(np.frombuffer(next(iter(draw(st.sampled_from(seeds)).values())), np.uint8), cv2.IMREAD_GRAYSCALE)
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    h, w = g.shape
    for _ in range(int(rng.integers(1, 3))):
        op = int(rng.choice(8, p=[0.3, 0.15, 0.15, 0.05, 0.05, 0.05, 0.02, 0.23]))
        if op == 0:  # a stroke of ink or paper
            p = rng.integers(0, [w, h, w, h])
            cv2.line(
                g, (int(p[0]), int(p[1])), (int(p[2]), int(p[3])), int(rng.choice([0, 255])), int(rng.integers(1, 6))
            )
        elif op == 1:  # a filled block
            x, y = int(rng.integers(w)), int(rng.integers(h))
            g[y : y + int(rng.integers(1, h)), x : x + int(rng.integers(1, w))] = int(rng.choice([0, 128, 255]))
        elif op == 2:  # noise
            g = np.clip(g.astype(int) + rng.integers(-60, 60, g.shape), 0, 255).astype(np.uint8)
        elif op == 3:  # a crop
            y0, x0 = int(rng.integers(h // 2)), int(rng.integers(w // 2))
            g = g[y0 : y0 + max(2, int(rng.integers(2, h))), x0 : x0 + max(2, int(rng.integers(2, w)))].copy()
        elif op == 4:  # rescaled
            f = float(rng.choice([0.1, 0.3, 0.5, 2.0, 3.0]))
            g = cv2.resize(
                g, (max(2, int(g.shape[1] * f)), max(2, int(g.shape[0] * f))), interpolation=cv2.INTER_NEAREST
            )
        elif op == 5:  # inverted
            g = 255 - g
        elif op == 6:  # all one level
            g[:] = int(rng.choice([0, 255]))
        else:  # speckles
            m = rng.random(g.shape) < float(rng.choice([0.001, 0.01, 0.1]))
            g[m] = 0
        h, w = g.shape
    return _png(np.ascontiguousarray(g))


def _image_case(fmt: str):
    """Images generated by hypothesis: any small shape, dtype, channel count, encoded as PNG/PGM/TIFF."""

    def build(seeds: list[Files]):
        from hypothesis.extra.numpy import arrays

        @st.composite
        def case(draw):
            import cv2

            name = next(iter(seeds[0]))
            shape = draw(st.sampled_from([(1, 1), (2, 3), (7, 5), (30, 40), (60, 90), (3, 50, 3), (40, 30, 4),
                                          (20, 20, 1), (50, 70, 3)]))  # fmt: skip
            dtype = draw(st.sampled_from([np.uint8, np.uint16]))
            a = draw(arrays(dtype, shape, elements=st.integers(0, int(np.iinfo(dtype).max))))
            if draw(st.booleans()):  # mostly paper, some ink: closer to what the parsers expect
                a = np.where(a > np.iinfo(dtype).max // 8, np.iinfo(dtype).max, 0).astype(dtype)
            if draw(st.booleans()):  # half: a valid drawing edited at the pixel level, so decoding succeeds
                return {name: _pixel_edit(seeds, draw)}
            if draw(st.integers(0, 19)) == 0:  # 1 in 20: a header claiming a huge image (a "bomb")
                w, h = draw(st.sampled_from([(60000, 60000), (2**31 - 1, 2), (100000, 1), (20000, 20000)]))
                return {name.rsplit(".", 1)[0] + ".png": _png_claiming(w, h)}
            ext = draw(st.sampled_from([".png", ".pgm", ".tiff", ".bmp"]))
            if ext in (".pgm",) and a.ndim == 3:
                a = a[..., 0]
            try:
                ok, buf = cv2.imencode(ext, a)
            except cv2.error:
                ok, buf = False, None
            data = buf.tobytes() if ok else b"\x89PNG\r\n\x1a\n"
            stem = name.rsplit(".", 1)[0]
            return {stem + ext: data}

        return case()

    return build


def _log_lines_case(kind: str):
    """Log lines generated by hypothesis: known message types with tokens of any kind."""

    types = {"carmen": ["FLASER", "RLASER", "ODOM", "ROBOTLASER1", "ROBOTLASER2", "PARAM", "TRUEPOS", "#", "SYNC"],
             "cmu": ["L", "O", "#", "X"], "g2o": ["VERTEX_SE2", "EDGE_SE2", "#", "FIX"]}[kind]  # fmt: skip

    def build(seeds: list[Files]):
        token = st.one_of(
            st.floats(allow_nan=True, allow_infinity=True).map(repr),
            st.integers(-(2**40), 2**40).map(str),
            st.sampled_from(EDGE_NUMBERS + ["nohost", "90", "180", "361"]),
            st.text(alphabet=st.characters(codec="utf-8"), max_size=6),
        )

        @st.composite
        def case(draw):
            seed_files = draw(st.sampled_from(seeds))
            name = next(iter(seed_files))
            base = seed_files[name].decode("utf-8", "replace")
            base_lines = [x for x in base.splitlines() if x] if not name.startswith("wean") else []
            lines = list(base_lines[: draw(st.integers(0, len(base_lines)))])
            for _ in range(draw(st.integers(1, 8))):
                t = draw(st.sampled_from(types))
                n = draw(st.integers(0, 200))
                toks = [draw(token) for _ in range(min(n, 12))] + ["1.0"] * max(0, n - 12)
                lines.insert(draw(st.integers(0, len(lines))), " ".join([t, *toks]))
            text = "\n".join(lines).encode("utf-8", "surrogatepass")
            if name.endswith(".gz"):
                text = gzip.compress(text, mtime=0)
            return {name if not name.startswith("wean") else "robotdata.log": text}

        return case()

    return build


# -- mutations ---------------------------------------------------------------------------------

_NUMBER = re.compile(rb"-?\d+(?:\.\d+)?(?:[eE][-+]?\d+)?")


def mutate(data: bytes, rng: random.Random, other: bytes | None = None) -> bytes:
    """1-4 random byte- or text-level edits of ``data`` (``other``: a file to splice from)."""
    b = bytearray(data)
    for _ in range(rng.randint(1, 4)):
        op = rng.randrange(11)
        n = len(b)
        if op == 0 and n:  # bit flips
            for _ in range(rng.randint(1, 8)):
                i = rng.randrange(n)
                b[i] ^= 1 << rng.randrange(8)
        elif op == 1 and n:  # interesting bytes
            i = rng.randrange(n)
            b[i : i + rng.randint(1, 4)] = bytes([rng.choice([0, 0xFF, 0x7F, 0x80, 0x0A, 0x20])] * rng.randint(1, 4))
        elif op == 2 and n:  # delete a chunk
            i = rng.randrange(n)
            del b[i : i + rng.randint(1, max(1, n // 8))]
        elif op == 3 and n:  # duplicate a chunk
            i = rng.randrange(n)
            j = min(n, i + rng.randint(1, max(1, n // 8)))
            b[i:i] = b[i:j] * rng.randint(1, 3)
        elif op == 4:  # insert random bytes
            i = rng.randrange(n + 1)
            b[i:i] = bytes(rng.randrange(256) for _ in range(rng.randint(1, 16)))
        elif op == 5 and n:  # truncate
            del b[rng.randrange(n) :]
        elif op in (6, 7):  # a number swapped for an edge value
            nums = list(_NUMBER.finditer(bytes(b)))
            if nums:
                m = rng.choice(nums)
                b[m.start() : m.end()] = rng.choice(EDGE_NUMBERS).encode()
        elif op == 8:  # lines deleted, swapped or repeated
            lines = bytes(b).split(b"\n")
            if len(lines) > 1:
                i, j = rng.randrange(len(lines)), rng.randrange(len(lines))
                what = rng.randrange(3)
                if what == 0:
                    del lines[i]
                elif what == 1:
                    lines[i], lines[j] = lines[j], lines[i]
                else:
                    lines[i:i] = [lines[j]] * rng.randint(1, 50)
                b = bytearray(b"\n".join(lines))
        elif op == 9 and other:  # splice with another file
            i, j = rng.randrange(len(b) + 1), rng.randrange(len(other) + 1)
            b = b[:i] + bytearray(other[j:])
        elif op == 10 and n:  # a big number where a small one was
            nums = list(_NUMBER.finditer(bytes(b)))
            if nums:
                m = rng.choice(nums)
                b[m.start() : m.end()] = str(rng.choice([10**6, 10**9, 2**31, 2**64, 10**30])).encode()
    return bytes(b)


def _gz_aware(name: str, data: bytes, rng: random.Random, other: bytes | None) -> bytes:
    """Mutate the text inside a gzip file half of the time (else its compressed bytes)."""
    if name.endswith(".gz") and rng.random() < 0.5:
        try:
            inner = gzip.decompress(data)
        except (OSError, EOFError, ValueError):
            return mutate(data, rng, other)
        return gzip.compress(mutate(inner, rng), mtime=0)
    return mutate(data, rng, other)


def _mutation_case(seeds: list[Files]):
    @st.composite
    def case(draw):
        files = dict(draw(st.sampled_from(seeds)))
        rng = random.Random(draw(st.integers(0, 2**63)))
        names = list(files)
        # Mostly the file handed to the parser; sometimes a file it refers to (a map's image).
        target = names[0] if len(names) == 1 or rng.random() < 0.7 else rng.choice(names[1:])
        other = rng.choice(seeds)
        other_b = other.get(target) or next(iter(other.values()))
        files[target] = _gz_aware(target, files[target], rng, other_b)
        return files

    return case()


# -- the harness -------------------------------------------------------------------------------


@dataclass(frozen=True)
class Target:
    name: str
    what: str
    seeds: Callable[[Path], list[Files]]
    parse: Callable[[Path, float], None]
    generated: Callable[[list[Files]], object]


TARGETS: dict[str, Target] = {
    t.name: t
    for t in [
        Target("ros-map", "ROS map YAML + PGM/PNG (load_ros_map)", _ros_map_seeds, _parse_ros_map, _doc_case("yaml")),
        Target(
            "scenario",
            "scenario YAML with its maps (load_scenario)",
            _scenario_seeds,
            _parse_scenario,
            _doc_case("yaml"),
        ),  # fmt: skip
        Target("topomap", "TopoMap JSON (TopoMap.load)", _topomap_seeds, _parse_topomap, _doc_case("json")),
        Target(
            "geojson",
            "Nav2 route graph GeoJSON (load_route_geojson)",
            _geojson_seeds,
            _parse_geojson,
            _doc_case("json"),
        ),  # fmt: skip
        Target(
            "carmen",
            "CARMEN logs, plain and gzip (read_carmen, read_log)",
            _carmen_seeds,
            _parse_carmen,
            _log_lines_case("carmen"),
        ),  # fmt: skip
        Target("g2o", "2D g2o pose graphs (read_g2o, relax)", _g2o_seeds, _parse_g2o, _log_lines_case("g2o")),
        Target(
            "cmu",
            "CMU Wean Hall logs and wean.dat (read_cmu_log, read_wean_map)",
            _cmu_seeds,
            _parse_cmu,
            _log_lines_case("cmu"),
        ),  # fmt: skip
        Target("bag", "ROS 1 bags (bag_topics, read_log)", _bag_seeds, _parse_bag, lambda s: _mutation_case(s)),
        Target("sketch", "sketch images (import_sketch)", _sketch_seeds, _parse_sketch, _image_case("sketch")),
        Target(
            "floorplan", "floor-plan images (import_floorplan)", _floorplan_seeds, _parse_floorplan, _image_case("plan")
        ),  # fmt: skip
    ]
}


class Hang(BaseException):
    """A case ran past its time limit (raised from SIGALRM; a BaseException so parsers do not catch it)."""


@dataclass
class Tally:
    parser: str
    cases: int = 0
    ok: int = 0
    typed: int = 0
    untyped: int = 0
    hangs: int = 0
    retried: int = 0
    slowest_s: float = 0.0
    wall_s: float = 0.0
    untyped_kinds: Counter = field(default_factory=Counter)
    typed_kinds: Counter = field(default_factory=Counter)
    examples: list[dict] = field(default_factory=list)

    def row(self) -> dict:
        return {
            "parser": self.parser, "cases": self.cases, "ok": self.ok, "typed_errors": self.typed,
            "untyped": self.untyped, "hangs": self.hangs, "retried": self.retried,
            "slowest_ms": round(1000 * self.slowest_s, 1),
            "cases_per_s": round(self.cases / self.wall_s, 1) if self.wall_s else None,
            "untyped_kinds": dict(self.untyped_kinds), "typed_kinds": dict(self.typed_kinds.most_common(8)),
            "examples": self.examples,
        }  # fmt: skip


def _write_case(folder: Path, files: Files) -> Path:
    for p in folder.iterdir():
        if p.is_dir():
            shutil.rmtree(p)
        else:
            p.unlink()
    for name, data in files.items():
        (folder / name).write_bytes(data)
    return folder / next(iter(files))


@contextlib.contextmanager
def _quiet_stderr():
    """Silence what C libraries (libpng) print on fd 2 while a case runs; the outcome says it all."""
    try:
        saved = os.dup(2)
    except OSError:
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 2)
        yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(devnull)


def _on_alarm(signum, frame):
    raise Hang()


def run_target(
    target: Target,
    cases: int,
    *,
    seed: int = 0,
    timeout: float = 1.0,
    save: Path | None = None,
    progress: Callable[[Tally], None] | None = None,
) -> Tally:
    """Run ``cases`` hypothesis-drawn cases (generated and mutated, half each) through ``target``."""
    if st is None:
        raise SystemExit("benchmarks/fuzz.py needs hypothesis: pip install hypothesis (or '.[test]')")
    tally = Tally(target.name)
    work = Path(
        tempfile.mkdtemp(prefix=f"toponav-fuzz-{target.name}-", dir="/dev/shm" if os.path.isdir("/dev/shm") else None)
    )
    seed_dir = work / "seeds"
    seed_dir.mkdir()
    case_dir = work / "case"
    case_dir.mkdir()
    seeds = target.seeds(seed_dir)
    for files in seeds:  # warm-up, untimed: imports, numba compilation, caches
        for knob in (0.1, 0.3, 0.6, 0.95):
            try:
                target.parse(_write_case(case_dir, files), knob)
            except ToponavError:
                pass
    strategy = st.tuples(st.one_of(target.generated(seeds), _mutation_case(seeds)), st.floats(0.0, 1.0))
    alarm = hasattr(signal, "setitimer")
    if alarm:
        old = signal.signal(signal.SIGALRM, _on_alarm)
        old_prof = signal.signal(signal.SIGPROF, _on_alarm)
    t_start = time.perf_counter()

    def attempt(path: Path, knob: float) -> tuple[str, str, float]:
        # A hang is CPU time: on a shared, loaded machine the wall clock says more about the others.
        t0 = time.process_time()
        outcome, detail = "ok", ""
        try:
            with _quiet_stderr():
                if alarm:
                    signal.setitimer(signal.ITIMER_PROF, timeout)  # CPU time of this process
                    signal.setitimer(signal.ITIMER_REAL, 10 * timeout)  # a blocked read, a sleep
                try:
                    target.parse(path, knob)
                finally:
                    if alarm:
                        signal.setitimer(signal.ITIMER_PROF, 0)
                        signal.setitimer(signal.ITIMER_REAL, 0)
        except Hang:
            outcome = "hang"
        except ToponavError as err:
            outcome, detail = "typed", type(err).__name__
        except (KeyboardInterrupt, SystemExit):
            raise
        except BaseException as err:  # noqa: BLE001 - counting them is the point
            outcome = "untyped"
            tb = traceback.extract_tb(err.__traceback__)
            where = next((f"{Path(f.filename).name}:{f.lineno}" for f in reversed(tb) if "toponav" in f.filename), "?")
            detail = f"{type(err).__name__} at {where}: {str(err)[:160]}"
        dt = time.process_time() - t0
        if outcome in ("ok", "typed") and dt > timeout:
            outcome = "hang"
        return outcome, detail, dt

    def one(case) -> None:
        files, knob = case
        path = _write_case(case_dir, files)
        outcome, detail, dt = attempt(path, knob)
        if outcome == "hang":  # once more: on a loaded machine a stall is not a hang
            tally.retried += 1
            outcome, detail, dt = attempt(_write_case(case_dir, files), knob)
        tally.cases += 1
        tally.slowest_s = max(tally.slowest_s, dt)
        if outcome == "ok":
            tally.ok += 1
        elif outcome == "typed":
            tally.typed += 1
            tally.typed_kinds[detail] += 1
        else:
            if outcome == "hang":
                tally.hangs += 1
                detail = f"hang: {dt:.2f} s"
            else:
                tally.untyped += 1
                tally.untyped_kinds[detail.split(":")[0] + ":" + detail.split(":")[1] if ":" in detail else detail] += 1
            if len(tally.examples) < 20:
                tally.examples.append({"case": tally.cases, "what": detail, "files": sorted(files)})
            if save is not None:
                dest = save / target.name / f"case{tally.cases:07d}"
                dest.mkdir(parents=True, exist_ok=True)
                for name, data in files.items():
                    (dest / name).write_bytes(data)
                (dest / "what.txt").write_text(detail + "\n")
        if progress is not None and tally.cases % 500 == 0:
            tally.wall_s = time.perf_counter() - t_start
            progress(tally)

    @hyp_seed(seed)
    @settings(
        max_examples=cases,
        database=None,
        deadline=None,
        phases=[Phase.generate],
        suppress_health_check=list(HealthCheck),
        derandomize=False,
        print_blob=False,
    )
    @given(strategy)
    def drive(case) -> None:
        one(case)

    try:
        drive()
    finally:
        if alarm:
            signal.setitimer(signal.ITIMER_REAL, 0)
            signal.setitimer(signal.ITIMER_PROF, 0)
            signal.signal(signal.SIGALRM, old)
            signal.signal(signal.SIGPROF, old_prof)
        tally.wall_s = time.perf_counter() - t_start
        shutil.rmtree(work, ignore_errors=True)
    return tally


def summary_markdown(rows: list[dict]) -> str:
    head = "| parser | cases | parsed | typed errors | untyped exceptions | hangs (> 1 s CPU) |"
    head += " slowest case (CPU) | cases/s |\n"
    head += "|---|---:|---:|---:|---:|---:|---:|---:|\n"
    return head + "".join(
        f"| {r['parser']} | {r['cases']} | {r['ok']} | {r['typed_errors']} | {r['untyped']} | {r['hangs']} |"
        f" {r['slowest_ms']:.0f} ms | {r['cases_per_s']} |\n"
        for r in rows
    )


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="benchmarks/fuzz.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", type=int, default=1000, metavar="N", help="cases per parser (default 1000)")
    ap.add_argument("--parser", action="append", metavar="P", choices=list(TARGETS),
                    help=f"parser to fuzz (repeatable; default all): {', '.join(TARGETS)}")  # fmt: skip
    ap.add_argument("--seed", type=int, default=0, help="hypothesis seed (default 0)")
    ap.add_argument("--timeout", type=float, default=1.0, metavar="S", help="a case longer than this is a hang [s]")
    ap.add_argument("--json", type=Path, metavar="OUT", help="write the tallies as JSON here")
    ap.add_argument("--save", type=Path, metavar="DIR", help="keep the inputs of failing cases here")
    ap.add_argument("--list", action="store_true", help="list the parsers and exit")
    args = ap.parse_args(argv)
    if args.list:
        for t in TARGETS.values():
            print(f"{t.name:10s} {t.what}")
        return 0
    if args.cases < 1:
        ap.error("--cases: expected >= 1")
    import warnings

    warnings.simplefilter("ignore")
    rows = []
    for name in args.parser or list(TARGETS):

        def progress(t: Tally) -> None:
            print(f"  {t.parser}: {t.cases} cases, {t.untyped} untyped, {t.hangs} hangs, {t.wall_s:.0f} s",
                  file=sys.stderr, flush=True)  # fmt: skip

        tally = run_target(TARGETS[name], args.cases, seed=args.seed, timeout=args.timeout, save=args.save,
                           progress=progress)  # fmt: skip
        rows.append(tally.row())
        print(f"{name}: {tally.cases} cases in {tally.wall_s:.0f} s, {tally.untyped} untyped, {tally.hangs} hangs",
              file=sys.stderr, flush=True)  # fmt: skip
        for kind, n in tally.untyped_kinds.most_common():
            print(f"    {n:6d} x {kind}", file=sys.stderr)
    print(summary_markdown(rows), end="")
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps({"cases_per_parser": args.cases, "seed": args.seed, "rows": rows}, indent=1))
    return 1 if any(r["untyped"] or r["hangs"] for r in rows) else 0


if __name__ == "__main__":
    sys.exit(main())
