"""g2o pose-graph files (2D): ``VERTEX_SE2 id x y theta`` and ``EDGE_SE2 i j dx dy dtheta I11 I12 I13 I22 I23 I33``.

The information matrix is given by its upper triangle, row by row. Vertex
ids may be any integers; they are mapped to indices ``0 .. N-1`` in file
order (``PoseGraph.ids`` keeps them). Other lines (``FIX``, 3D types) are
refused with the line number, so a file is never half read.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from toponav.core.errors import ConfigError, MapFormatError
from toponav.core.fileio import atomic_write_text
from toponav.core.pose_graph import PoseGraph

_MAX_BYTES = 512 * 1024 * 1024


def read_g2o(path: str | Path) -> PoseGraph:
    """Read a 2D g2o file into a :class:`~toponav.core.pose_graph.PoseGraph`.

    Raises
    ------
    MapFormatError
        Unreadable file, a line of another type or the wrong number of fields,
        an edge naming an unknown vertex, no vertices.
    """
    path = Path(path)
    try:
        if path.stat().st_size > _MAX_BYTES:
            raise MapFormatError(f"{path}: larger than {_MAX_BYTES // 2**20} MiB; not read")
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise MapFormatError(f"{path}: cannot read a g2o file ({err})") from None
    ids: dict[int, int] = {}
    poses: list[list[float]] = []
    edges: list[tuple[int, int]] = []
    zs: list[list[float]] = []
    infos: list[np.ndarray] = []
    for ln, line in enumerate(text.splitlines(), 1):
        f = line.split()
        if not f or f[0].startswith("#"):
            continue
        try:
            if f[0] == "VERTEX_SE2":
                if len(f) != 5:
                    raise ValueError("expected VERTEX_SE2 id x y theta")
                vid = int(f[1])
                if vid in ids:
                    raise ValueError(f"vertex {vid} defined twice")
                ids[vid] = len(poses)
                poses.append([float(v) for v in f[2:5]])
            elif f[0] == "EDGE_SE2":
                if len(f) != 12:
                    raise ValueError("expected EDGE_SE2 i j dx dy dtheta I11 I12 I13 I22 I23 I33")
                edges.append((int(f[1]), int(f[2])))
                zs.append([float(v) for v in f[3:6]])
                a = [float(v) for v in f[6:12]]
                infos.append(np.array([[a[0], a[1], a[2]], [a[1], a[3], a[4]], [a[2], a[4], a[5]]]))
            else:
                raise ValueError(f"unsupported line type {f[0]!r} (2D files: VERTEX_SE2, EDGE_SE2)")
        except ValueError as err:
            raise MapFormatError(f"{path}:{ln}: {err}") from None
    if not poses:
        raise MapFormatError(f"{path}: no VERTEX_SE2 lines")
    try:
        ij = np.array([(ids[a], ids[b]) for a, b in edges], dtype=np.int64).reshape(-1, 2)
    except KeyError as err:
        raise MapFormatError(f"{path}: an edge names vertex {err.args[0]}, which the file does not define") from None
    try:
        return PoseGraph(
            np.array(poses),
            ij[:, 0],
            ij[:, 1],
            np.array(zs).reshape(-1, 3),
            np.array(infos).reshape(-1, 3, 3),
            np.array(list(ids), dtype=np.int64),
        )
    except ConfigError as err:
        raise MapFormatError(f"{path}: {err}") from None


def write_g2o(graph: PoseGraph, path: str | Path) -> None:
    """Write ``graph`` as a 2D g2o file (atomically); :func:`read_g2o` reads it back exactly."""
    ids = graph.ids if graph.ids is not None else np.arange(len(graph))
    lines = [f"VERTEX_SE2 {int(ids[k])} {p[0]!r} {p[1]!r} {p[2]!r}" for k, p in enumerate(graph.poses.tolist())]
    for a, b, z, om in zip(graph.i, graph.j, graph.measurements.tolist(), graph.information):
        u = [om[0, 0], om[0, 1], om[0, 2], om[1, 1], om[1, 2], om[2, 2]]
        lines.append(
            f"EDGE_SE2 {int(ids[a])} {int(ids[b])} {z[0]!r} {z[1]!r} {z[2]!r} " + " ".join(repr(float(v)) for v in u)
        )
    atomic_write_text(path, "\n".join(lines) + "\n")


__all__ = ["read_g2o", "write_g2o"]
