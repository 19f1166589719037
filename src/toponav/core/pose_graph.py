"""A 2D pose graph: poses and relative-pose constraints with their information matrices (pure data).

``poses`` ``(N, 3)`` are ``T_map_i`` [m, m, rad]; constraint ``k`` says that
node ``j[k]`` seen from node ``i[k]`` is at ``measurements[k]`` (``T_i_j``,
the g2o ``EDGE_SE2`` convention), with the ``(3, 3)`` information matrix
``information[k]`` on the error ``(x, y, theta)``. It lives in ``core`` so
that the g2o reader (``io``), the relaxation (``localization``) and the
maps that use it share one type.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from toponav.core.errors import ConfigError


@dataclass(frozen=True, eq=False)
class PoseGraph:
    """Poses ``(N, 3)``, constraints ``i``, ``j`` ``(M,)``, ``measurements`` ``(M, 3)``, ``information``
    ``(M, 3, 3)``; ``ids`` ``(N,)`` the nodes' own ids (a g2o file's vertex numbers)."""

    poses: np.ndarray
    i: np.ndarray
    j: np.ndarray
    measurements: np.ndarray
    information: np.ndarray
    ids: np.ndarray | None = None

    def __post_init__(self) -> None:
        p = np.asarray(self.poses, dtype=np.float64)
        if p.ndim != 2 or p.shape[1] != 3 or p.shape[0] < 1 or not np.all(np.isfinite(p)):
            raise ConfigError(f"pose graph poses must be (N, 3) finite with N >= 1, got shape {p.shape}")
        i = np.asarray(self.i, dtype=np.int64).reshape(-1)
        j = np.asarray(self.j, dtype=np.int64).reshape(-1)
        z = np.asarray(self.measurements, dtype=np.float64).reshape(-1, 3)
        info = np.asarray(self.information, dtype=np.float64).reshape(-1, 3, 3)
        m = i.size
        if j.size != m or z.shape[0] != m or info.shape[0] != m:
            raise ConfigError(
                f"pose graph constraints disagree in number: i {i.size}, j {j.size}, measurements {z.shape[0]},"
                f" information {info.shape[0]}"
            )
        n = p.shape[0]
        if m and (min(i.min(), j.min()) < 0 or max(i.max(), j.max()) >= n):
            raise ConfigError(f"pose graph constraint refers to a node outside 0..{n - 1}")
        if m and np.any(i == j):
            raise ConfigError("pose graph constraint joins a node to itself")
        if not np.all(np.isfinite(z)) or not np.all(np.isfinite(info)):
            raise ConfigError("pose graph measurements and information must be finite")
        if m:
            sym = np.allclose(info, np.transpose(info, (0, 2, 1)))
            ev = np.linalg.eigvalsh(0.5 * (info + np.transpose(info, (0, 2, 1))))
            if not sym or np.any(ev <= 0):
                bad = int(np.flatnonzero(ev.min(axis=1) <= 0)[0]) if np.any(ev <= 0) else 0
                raise ConfigError(f"pose graph constraint {bad}: information matrix is not symmetric positive definite")
        ids = np.arange(n) if self.ids is None else np.asarray(self.ids, dtype=np.int64).reshape(-1)
        if ids.size != n:
            raise ConfigError(f"pose graph ids must be ({n},), got {ids.size}")
        for name, arr in (("poses", p), ("i", i), ("j", j), ("measurements", z), ("information", info), ("ids", ids)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    def __len__(self) -> int:
        return int(self.poses.shape[0])

    @property
    def n_constraints(self) -> int:
        return int(self.i.size)

    def with_poses(self, poses: np.ndarray) -> PoseGraph:
        """The same constraints on other poses."""
        return PoseGraph(poses, self.i, self.j, self.measurements, self.information, self.ids)


__all__ = ["PoseGraph"]
