"""Graph relaxation: the poses of a 2D pose graph that best agree with its constraints (sparse nonlinear
least squares).

The error of constraint ``k`` from node ``i`` to ``j`` is gtsam's
``BetweenFactor<Pose2>`` error, the SE(2) logarithm ``e = Log(z^-1 (x_i^-1
x_j))``: with ``u = R_z^T (R_i^T (t_j - t_i) - t_z)`` and ``w =
wrap(theta_j - theta_i - theta_z)``, ``e = (V(w)^-1 u, w)``, ``V^-1 = (w/2)
[[cot(w/2), 1], [-1, cot(w/2)]]``. (g2o's ``EDGE_SE2`` error is ``(u, w)``;
the two agree to first order, but on the real graphs, whose information
matrices are nearly singular in the plane, the costs differ by a factor of
three, so the figures compare against gtsam on its own error.) The cost is
``0.5 sum_k e_k^T Omega_k e_k`` (gtsam's ``graph.error``). Node 0 is held
fixed (the gauge).

Two back ends:

- ``"scipy"`` (always available): Levenberg-Marquardt on the analytic,
  sparse Jacobian; each step solves the damped normal equations with
  SuperLU (``scipy.sparse.linalg.splu``) in a fill-reducing order;
- ``"gtsam"`` (the ``pose-graph`` extra): gtsam's Levenberg-Marquardt on
  ``BetweenFactorPose2`` factors with a tight prior on node 0.

``"auto"`` picks gtsam when it is installed, else scipy. On the INTEL and
MIT-B graphs both reach the same cost (docs/qualitative.md gives the figures).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from toponav.core.errors import ConfigError
from toponav.core.pose_graph import PoseGraph

BACKENDS = ("auto", "scipy", "gtsam")
INITIALS = ("lago", "given")


@dataclass(frozen=True)
class RelaxConfig:
    """Solver settings: ``max_iterations``, relative cost decrease ``tolerance`` to stop, initial damping
    ``lambda0``, the ``backend`` (``auto``, ``scipy``, ``gtsam``) and the ``initial`` guess: ``"lago"``
    (:func:`lago_initial`, the default) or ``"given"`` (the graph's own poses, e.g. dead reckoning)."""

    max_iterations: int = 100
    tolerance: float = 1e-9
    lambda0: float = 1e-5
    backend: str = "auto"
    initial: str = "lago"

    def __post_init__(self) -> None:
        if int(self.max_iterations) < 1:
            raise ConfigError(f"relaxation max_iterations must be >= 1, got {self.max_iterations!r}")
        if not self.tolerance > 0 or not self.lambda0 > 0:
            raise ConfigError("relaxation tolerance and lambda0 must be positive")
        if self.backend not in BACKENDS:
            raise ConfigError(f"relaxation backend must be one of {', '.join(BACKENDS)}, got {self.backend!r}")
        if self.initial not in INITIALS:
            raise ConfigError(f"relaxation initial must be one of {', '.join(INITIALS)}, got {self.initial!r}")


@dataclass(frozen=True)
class RelaxResult:
    """Relaxed ``poses`` ``(N, 3)``; ``initial_cost`` and ``cost`` (0.5 chi-square); iterations; ``seconds``
    of wall time; the ``backend`` that ran."""

    poses: np.ndarray
    initial_cost: float
    cost: float
    iterations: int
    seconds: float
    backend: str


def gtsam_available() -> bool:
    try:
        import gtsam  # noqa: F401
    except ImportError:
        return False
    return True


def _wrap(a):
    return (a + np.pi) % (2 * np.pi) - np.pi


def _sqrt_information(info: np.ndarray) -> np.ndarray:
    """``(M, 3, 3)`` upper-triangular ``W`` with ``W^T W = Omega``."""
    return np.transpose(np.linalg.cholesky(info), (0, 2, 1))


def _half_cot(w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``a(w) = (w/2) cot(w/2)`` and its derivative (series near 0)."""
    small = np.abs(w) < 1e-4
    ws = np.where(small, 1.0, w)
    h = 0.5 * ws
    a = np.where(small, 1.0 - w**2 / 12.0, h / np.tan(h))
    da = np.where(small, -w / 6.0, 0.5 / np.tan(h) - 0.25 * ws / np.sin(h) ** 2)
    return a, da


def _between(graph: PoseGraph, p: np.ndarray):
    xi, xj, z = p[graph.i], p[graph.j], graph.measurements
    ci, si = np.cos(xi[:, 2]), np.sin(xi[:, 2])
    dx, dy = xj[:, 0] - xi[:, 0], xj[:, 1] - xi[:, 1]
    d0 = ci * dx + si * dy - z[:, 0]
    d1 = -si * dx + ci * dy - z[:, 1]
    cz, sz = np.cos(z[:, 2]), np.sin(z[:, 2])
    u = np.column_stack([cz * d0 + sz * d1, -sz * d0 + cz * d1])
    w = _wrap(xj[:, 2] - xi[:, 2] - z[:, 2])
    return u, w


def residuals(graph: PoseGraph, poses: np.ndarray) -> np.ndarray:
    """``(M, 3)`` errors ``e_k`` (unwhitened, the SE(2) log) of ``graph``'s constraints at ``poses``."""
    u, w = _between(graph, np.asarray(poses, dtype=np.float64))
    a, _ = _half_cot(w)
    h = 0.5 * w
    return np.column_stack([a * u[:, 0] + h * u[:, 1], -h * u[:, 0] + a * u[:, 1], w])


def cost(graph: PoseGraph, poses: np.ndarray) -> float:
    """``0.5 sum e^T Omega e`` at ``poses``."""
    if graph.n_constraints == 0:
        return 0.0
    e = residuals(graph, poses)
    return float(0.5 * np.einsum("ki,kij,kj->", e, graph.information, e))


def _jacobian(graph: PoseGraph, poses: np.ndarray, w: np.ndarray, n_free: int) -> sp.csc_matrix:
    """Whitened Jacobian ``(3M, 3(N-1))`` (node 0 fixed) of the errors at ``poses``."""
    p = poses
    m = graph.n_constraints
    xi, xj, z = p[graph.i], p[graph.j], graph.measurements
    ci, si = np.cos(xi[:, 2]), np.sin(xi[:, 2])
    cz, sz = np.cos(z[:, 2]), np.sin(z[:, 2])
    dx, dy = xj[:, 0] - xi[:, 0], xj[:, 1] - xi[:, 1]
    # d = R_i^T (t_j - t_i); e_xy = R_z^T (d - t_z)
    rzt = np.stack([np.stack([cz, sz], -1), np.stack([-sz, cz], -1)], -2)  # (M, 2, 2)
    rit = np.stack([np.stack([ci, si], -1), np.stack([-si, ci], -1)], -2)
    dd_dth = np.stack([-si * dx + ci * dy, -ci * dx - si * dy], -1)  # (M, 2)
    ji = np.zeros((m, 3, 3))
    jj = np.zeros((m, 3, 3))
    a = rzt @ rit
    ji[:, :2, :2] = -a
    ji[:, :2, 2] = np.einsum("kab,kb->ka", rzt, dd_dth)
    ji[:, 2, 2] = -1.0
    jj[:, :2, :2] = a
    jj[:, 2, 2] = 1.0
    # The log map: e_xy = Vinv(w) u, so J_xy = Vinv J_u + (dVinv/dw u) J_w.
    u, wr = _between(graph, p)
    av, dav = _half_cot(wr)
    hv = 0.5 * wr
    vinv = np.stack([np.stack([av, hv], -1), np.stack([-hv, av], -1)], -2)
    dv_u = np.column_stack([dav * u[:, 0] + 0.5 * u[:, 1], -0.5 * u[:, 0] + dav * u[:, 1]])
    for blk in (ji, jj):
        jw = blk[:, 2, :].copy()
        blk[:, :2, :] = vinv @ blk[:, :2, :] + dv_u[:, :, None] * jw[:, None, :]
    ji = w @ ji
    jj = w @ jj
    rows = np.repeat(np.arange(3 * m).reshape(m, 3, 1), 3, axis=2)
    data, rr, cc = [], [], []
    for blk, node in ((ji, graph.i), (jj, graph.j)):
        cols = (3 * (node - 1))[:, None, None] + np.arange(3)[None, None, :]
        cols = np.broadcast_to(cols, (m, 3, 3))
        keep = np.broadcast_to((node > 0)[:, None, None], (m, 3, 3))
        data.append(blk[keep])
        rr.append(rows[keep])
        cc.append(cols[keep])
    return sp.csc_matrix((np.concatenate(data), (np.concatenate(rr), np.concatenate(cc))), shape=(3 * m, 3 * n_free))


def lago_initial(graph: PoseGraph) -> np.ndarray:
    """An initial guess in the manner of LAGO (Carlone et al.): orientations first, then positions.

    Orientations: a breadth-first spanning tree from node 0 fixes each
    constraint's multiple of 2 pi, then the angles are the weighted linear
    least-squares fit of every constraint's rotation (weight: its angular
    information). Positions: with the orientations fixed the translation
    errors are linear; their weighted least-squares fit. Both are sparse
    solves. Nodes that no constraint reaches keep their given poses.
    """
    n, m = len(graph), graph.n_constraints
    p = np.array(graph.poses, dtype=np.float64)
    if n < 2 or m == 0:
        return p
    i, j, z = graph.i, graph.j, graph.measurements
    adj = sp.coo_matrix((np.ones(2 * m), (np.r_[i, j], np.r_[j, i])), shape=(n, n)).tocsr()
    from scipy.sparse.csgraph import breadth_first_order

    order, pred = breadth_first_order(adj, 0, directed=False, return_predecessors=True)
    reached = np.zeros(n, dtype=bool)
    reached[order] = True
    # tree angles: for each node, the first constraint to its predecessor
    key = {}
    for k in range(m):
        key.setdefault((int(i[k]), int(j[k])), k)
    th = np.zeros(n)
    th[0] = p[0, 2]
    for v in order[1:]:
        u = int(pred[v])
        k = key.get((u, int(v)))
        th[v] = th[u] + z[k, 2] if k is not None else th[u] - z[key[(int(v), u)], 2]
    ok = reached[i] & reached[j]
    delta = z[:, 2] + 2 * np.pi * np.round((th[j] - th[i] - z[:, 2]) / (2 * np.pi))
    wt = graph.information[:, 2, 2]
    free = np.flatnonzero(reached)[1:]
    col = -np.ones(n, dtype=np.int64)
    col[free] = np.arange(free.size)
    ks = np.flatnonzero(ok)
    cols = np.r_[col[i[ks]], col[j[ks]]]
    vals = np.r_[-np.ones(ks.size), np.ones(ks.size)]
    keep = cols >= 0
    sw = np.sqrt(wt[ks])
    a = sp.csr_matrix(
        (vals[keep] * np.r_[sw, sw][keep], (np.r_[np.arange(ks.size), np.arange(ks.size)][keep], cols[keep])),
        shape=(ks.size, free.size),
    )
    b = sw * (delta[ks] + np.where(col[i[ks]] < 0, th[i[ks]], 0.0) - np.where(col[j[ks]] < 0, th[j[ks]], 0.0))
    ata = (a.T @ a).tocsc()
    th_free = splu(ata, permc_spec="COLAMD").solve(a.T @ b)
    th[free] = th_free
    # positions: t_j - t_i = R_i t_z, weighted by R_i Omega_xy R_i^T
    ci, si = np.cos(th[i[ks]]), np.sin(th[i[ks]])
    r = np.stack([np.stack([ci, -si], -1), np.stack([si, ci], -1)], -2)
    tz = np.einsum("kab,kb->ka", r, z[ks, :2])
    om = r @ graph.information[ks, :2, :2] @ np.transpose(r, (0, 2, 1))
    wxy = np.transpose(np.linalg.cholesky(om), (0, 2, 1))  # W^T W = om
    mk = ks.size
    rr, cc, vv = [], [], []
    rhs = np.einsum("kab,kb->ka", wxy, tz).reshape(-1)
    for node, sign in ((i[ks], -1.0), (j[ks], 1.0)):
        cn = col[node]
        for a_ in range(2):
            for b_ in range(2):
                m_ = cn >= 0
                rr.append(2 * np.arange(mk)[m_] + a_)
                cc.append(2 * cn[m_] + b_)
                vv.append(sign * wxy[m_, a_, b_])
        fixed = cn < 0
        if fixed.any():
            rhs2 = rhs.reshape(-1, 2)
            rhs2[fixed] -= sign * np.einsum("kab,kb->ka", wxy[fixed], p[node[fixed], :2])
            rhs = rhs2.reshape(-1)
    a2 = sp.csr_matrix((np.concatenate(vv), (np.concatenate(rr), np.concatenate(cc))), shape=(2 * mk, 2 * free.size))
    xy = splu((a2.T @ a2).tocsc(), permc_spec="COLAMD").solve(a2.T @ rhs).reshape(-1, 2)
    p[free, :2] = xy
    p[:, 2] = _wrap(th)
    return p


def _relax_scipy(graph: PoseGraph, config: RelaxConfig) -> tuple[np.ndarray, int]:
    n = len(graph)
    p = np.array(graph.poses, dtype=np.float64)
    if n < 2 or graph.n_constraints == 0:
        return p, 0
    w = _sqrt_information(graph.information)
    lam = float(config.lambda0)
    c = cost(graph, p)
    it = 0
    for _ in range(int(config.max_iterations)):
        it += 1
        r = np.einsum("kij,kj->ki", w, residuals(graph, p)).reshape(-1)
        jac = _jacobian(graph, p, w, n - 1)
        h = (jac.T @ jac).tocsc()
        g = jac.T @ r
        diag = h.diagonal()
        improved = False
        for _ in range(12):
            a = h + sp.diags(lam * np.maximum(diag, 1e-9), format="csc")
            try:
                dx = -splu(a, permc_spec="COLAMD").solve(g)
            except RuntimeError:  # singular: damp more
                lam *= 10.0
                continue
            q = p.copy()
            q[1:] += dx.reshape(-1, 3)
            q[:, 2] = _wrap(q[:, 2])
            c2 = cost(graph, q)
            if c2 < c:
                improved = True
                rel = (c - c2) / max(c, 1e-300)
                p, c = q, c2
                lam = max(lam / 10.0, 1e-12)
                break
            lam *= 10.0
        if not improved or rel < config.tolerance:
            break
    return p, it


def _relax_gtsam(graph: PoseGraph, config: RelaxConfig) -> tuple[np.ndarray, int]:
    import gtsam

    g = gtsam.NonlinearFactorGraph()
    values = gtsam.Values()
    for k, pose in enumerate(graph.poses):
        values.insert(k, gtsam.Pose2(float(pose[0]), float(pose[1]), float(pose[2])))
    g.add(
        gtsam.PriorFactorPose2(0, gtsam.Pose2(*map(float, graph.poses[0])), gtsam.noiseModel.Isotropic.Sigma(3, 1e-6))
    )
    for a, b, z, om in zip(graph.i, graph.j, graph.measurements, graph.information):
        g.add(
            gtsam.BetweenFactorPose2(
                int(a), int(b), gtsam.Pose2(*map(float, z)), gtsam.noiseModel.Gaussian.Information(np.asarray(om))
            )
        )
    params = gtsam.LevenbergMarquardtParams()
    params.setMaxIterations(int(config.max_iterations))
    params.setRelativeErrorTol(float(config.tolerance))
    params.setAbsoluteErrorTol(0.0)
    params.setDiagonalDamping(True)  # the real graphs are near-singular in the plane; plain damping stalls
    opt = gtsam.LevenbergMarquardtOptimizer(g, values, params)
    res = opt.optimize()
    out = np.array([[res.atPose2(k).x(), res.atPose2(k).y(), res.atPose2(k).theta()] for k in range(len(graph))])
    out[:, 2] = _wrap(out[:, 2])
    return out, int(opt.iterations())


def gtsam_cost(graph: PoseGraph, poses: np.ndarray) -> float:
    """gtsam's own error (``0.5 sum`` of whitened ``Pose2`` log-map errors) of ``graph`` at ``poses``
    (the prior on node 0 left out); needs gtsam."""
    import gtsam

    g = gtsam.NonlinearFactorGraph()
    values = gtsam.Values()
    for k, pose in enumerate(np.asarray(poses)):
        values.insert(k, gtsam.Pose2(float(pose[0]), float(pose[1]), float(pose[2])))
    for a, b, z, om in zip(graph.i, graph.j, graph.measurements, graph.information):
        g.add(
            gtsam.BetweenFactorPose2(
                int(a), int(b), gtsam.Pose2(*map(float, z)), gtsam.noiseModel.Gaussian.Information(np.asarray(om))
            )
        )
    return float(g.error(values))


def relax(graph: PoseGraph, config: RelaxConfig | None = None) -> RelaxResult:
    """Relax ``graph``: the poses of least cost, node 0 fixed.

    Raises
    ------
    ConfigError
        ``backend="gtsam"`` without gtsam installed (``pip install 'toponav[pose-graph]'``).
    """
    c = config or RelaxConfig()
    backend = c.backend
    if backend == "auto":
        backend = "gtsam" if gtsam_available() else "scipy"
    if backend == "gtsam" and not gtsam_available():
        raise ConfigError("relaxation backend 'gtsam' needs gtsam: pip install 'toponav[pose-graph]'")
    c0 = cost(graph, graph.poses)
    t0 = time.perf_counter()
    if c.initial == "lago":
        graph = graph.with_poses(lago_initial(graph))
    if backend == "gtsam" and len(graph) > 1 and graph.n_constraints:
        poses, it = _relax_gtsam(graph, c)
    else:
        poses, it = _relax_scipy(graph, c)
    dt = time.perf_counter() - t0
    return RelaxResult(poses, c0, cost(graph, poses), it, dt, backend)


__all__ = [
    "BACKENDS",
    "INITIALS",
    "RelaxConfig",
    "RelaxResult",
    "cost",
    "gtsam_available",
    "gtsam_cost",
    "lago_initial",
    "relax",
    "residuals",
]
