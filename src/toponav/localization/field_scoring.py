"""One likelihood table and one scoring kernel for every likelihood-field method.

The likelihood-field laser model (Thrun et al., *Probabilistic Robotics*,
table 6.3) gives each beam end point

    pz = z_hit * exp(-d**2 / (2 sigma_hit**2)) + z_rand / range_max

with ``d`` the distance from the end point's cell to the nearest occupied
cell. ``pz`` depends on the cell only, so every method turns it into a
per-cell table once (:func:`likelihood_table`) and scores a pose by summing
the table over its transformed end points (:func:`score_field`):

============================================  ===========  =========================
method                                        ``form``     matrix ``M``
============================================  ===========  =========================
AMCL's field (:class:`~toponav.localization.   ``"cube"``   identity
sensor_models.LikelihoodFieldModel`)
the tempered product (:class:`~toponav.       ``"log"``    identity
localization.sensor_models.ProductFieldModel`)
the sketch filter (:class:`~toponav.          ``"log"``    ``R diag(a, b) R^T``
localization.scale_mcl.ScaleMCL`)                          per particle
scan matchers (:class:`~toponav.localization.  ``"gain"``   identity
scan_match.ScanMatcher`, global matcher)
============================================  ===========  =========================

**The unknown-cell rule.** What an unknown cell means depends on the map, and
the table is told which (``unknown``):

- ``"distance"`` (the default; AMCL's rule, for maps built from sensor data):
  unknown is space the sensor did not observe. A cell reads its own clipped
  distance to the nearest occupied cell, whatever it is itself (the field's
  obstacles are the occupied cells only,
  :class:`~toponav.maps.distance.LikelihoodField`), so a beam that overshoots
  a wall into the unobserved side behind it still reads as near that wall;
  an end point off the grid reads the value of a cell ``max_dist`` from any
  obstacle.
- ``"random"`` (Thrun et al., section 6.4, for drawings): unknown is outside
  what was drawn (a sketch's surroundings, a solid block), where no beam can
  end, so an end point there, or off the grid, reads the random term alone,
  ``z_rand / range_max``: it explains nothing. Used by
  :class:`~toponav.localization.scale_mcl.ScaleMCL`: on the sketch benchmark
  the ``"distance"`` rule let the scales drift (office-loop sketch A, first
  trial: 300 s against 83 s to the goals, the scale along x held 30 % high).

(The filters' *self-checks* judge a scan's fit with unknown space counted as
explained, a different question, see :mod:`~toponav.localization.confidence`.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from toponav.core.errors import ConfigError
from toponav.localization._field_kernels import score_parallel, score_serial
from toponav.maps.distance import LikelihoodField
from toponav.maps.grid import GridGeometry

#: From this many beam evaluations (poses x end points) on, :func:`score_field` threads over
#: poses; below, thread start-up costs more than it saves.
PARALLEL_MIN_EVALS = 500_000

#: The shared matrix of a rigid transform.
IDENTITY = np.eye(2).reshape(1, 2, 2)

FORMS = ("cube", "log", "gain")
UNKNOWN_RULES = ("distance", "random")


@dataclass(frozen=True)
class FieldTable:
    """A per-cell table of a grid, flattened, with the value of a point off the grid at the end.

    Attributes
    ----------
    flat : numpy.ndarray
        ``(rows * cols + 1,)``: the cells in C order, then the off-grid value.
    geometry : GridGeometry
        The grid the cells belong to.
    """

    flat: np.ndarray
    geometry: GridGeometry

    @property
    def off_grid(self) -> float:
        """The value of an end point off the grid."""
        return float(self.flat[-1])

    def cells(self) -> np.ndarray:
        """``(rows, cols)`` view of the cell values."""
        return self.flat[:-1].reshape(self.geometry.shape)


def likelihood_table(
    field: LikelihoodField,
    *,
    z_hit: float,
    z_rand: float,
    sigma_hit: float,
    range_max: float = 1.0,
    form: str = "log",
    dtype=np.float64,
    unknown: str = "distance",
    unknown_mask: np.ndarray | None = None,
) -> FieldTable:
    """The per-cell table of the likelihood-field model on ``field`` (module docstring).

    Parameters
    ----------
    field
        Clipped obstacle distances of the map; ``field.max_dist`` is the off-grid distance.
    z_hit, z_rand, sigma_hit
        Mixture weights and hit standard deviation [m].
    range_max
        The scan's maximum range [m]: the random term is ``z_rand / range_max``
        (1: the plain ``z_rand`` of the scan matchers).
    form
        ``"cube"``: ``pz**3`` (AMCL's beam sum ``1 + sum pz**3``), computed in
        float32 as AMCL does; ``"log"``: ``log pz`` (float64 arithmetic);
        ``"gain"``: ``log pz - log(z_rand / range_max)``, the log-likelihood
        gained over an unexplained point (0 for a point far from every wall).
    dtype
        Storage type of the table (``"cube"`` is always float32).
    unknown
        ``"distance"`` or ``"random"``: what an unknown cell (and a point off
        the grid) reads (module docstring).
    unknown_mask
        ``(rows, cols)`` the map's unknown cells; needed with ``"random"``.

    Returns
    -------
    FieldTable

    Examples
    --------
    >>> import numpy as np
    >>> from toponav.maps.grid import OccupancyGrid
    >>> occ = np.zeros((4, 6), dtype=bool); occ[:, 0] = True
    >>> field = LikelihoodField(OccupancyGrid.from_masks(occ, 0.5), max_dist=2.0)
    >>> t = likelihood_table(field, z_hit=0.9, z_rand=0.1, sigma_hit=0.5, range_max=10.0)
    >>> t.cells()[0].round(3)  # log pz at 0, 0.5, 1, ... m from the wall
    array([-0.094, -0.587, -2.026, -3.912, -4.575, -4.575])
    >>> round(t.off_grid, 3)  # as a cell max_dist away
    -4.575
    """
    if form not in FORMS:
        raise ConfigError(f"form must be one of {', '.join(FORMS)}, got {form!r}")
    for name, v in (("z_hit", z_hit), ("z_rand", z_rand)):
        if not (v >= 0.0 and math.isfinite(v)):
            raise ConfigError(f"{name} must be a non-negative number, got {v!r}")
    if not (sigma_hit > 0.0 and math.isfinite(sigma_hit)):
        raise ConfigError(f"sigma_hit must be a positive number, got {sigma_hit!r}")
    if not (range_max > 0.0 and math.isfinite(range_max)):
        raise ConfigError(f"scan range_max must be a positive number, got {range_max!r}")
    if form != "cube" and not z_rand > 0.0:
        raise ConfigError(f"a log table needs z_rand > 0, got {z_rand!r}")
    if unknown not in UNKNOWN_RULES:
        raise ConfigError(f"unknown must be one of {', '.join(UNKNOWN_RULES)}, got {unknown!r}")
    if unknown == "random":
        if unknown_mask is None or np.shape(unknown_mask) != field.geometry.shape:
            raise ConfigError(f"the 'random' unknown rule needs the {field.geometry.shape} mask of unknown cells")
        if form != "log":
            raise ConfigError(f"the 'random' unknown rule is implemented for the log form, got {form!r}")
    rand = z_rand / range_max
    max_dist = field.max_dist
    if form == "cube":
        d = field.dist  # float32
        k32 = np.float32(-1.0 / (2.0 * sigma_hit**2))
        pz = np.float32(z_hit) * np.exp(d * d * k32) + np.float32(rand)
        cells = pz * pz * pz
        off = np.float32((z_hit * np.exp(-(max_dist**2) / (2.0 * sigma_hit**2)) + rand) ** 3)
        flat = np.append(cells.ravel(), off).astype(np.float32)
    else:
        k = -1.0 / (2.0 * sigma_hit**2)
        d = field.dist.astype(np.float64)
        cells = np.log(z_hit * np.exp(d * d * k) + rand)
        off = math.log(z_hit * math.exp(max_dist**2 * k) + rand)
        if unknown == "random":
            cells[np.asarray(unknown_mask, dtype=bool)] = math.log(rand)
            off = math.log(rand)
        if form == "gain":
            base = math.log(rand)
            cells = cells - base
            off = off - base
        flat = np.append(cells.astype(dtype).ravel(), np.asarray(off, dtype=dtype))
    return FieldTable(np.ascontiguousarray(flat), field.geometry)


class LikelihoodTables:
    """:func:`likelihood_table` per scan ``range_max``, built on first use and kept.

    Parameters
    ----------
    field
        Clipped obstacle distances of the map.
    z_hit, z_rand, sigma_hit, form, dtype, unknown, unknown_mask
        As in :func:`likelihood_table`.
    """

    def __init__(self, field: LikelihoodField, *, z_hit: float, z_rand: float, sigma_hit: float,
                 form: str = "log", dtype=np.float64, unknown: str = "distance",
                 unknown_mask: np.ndarray | None = None) -> None:  # fmt: skip
        self.field = field
        self._args = {"z_hit": z_hit, "z_rand": z_rand, "sigma_hit": sigma_hit, "form": form, "dtype": dtype,
                      "unknown": unknown, "unknown_mask": unknown_mask}  # fmt: skip
        self._tables: dict[float, FieldTable] = {}

    def get(self, range_max: float) -> FieldTable:
        """The table for scans of this ``range_max`` [m]."""
        key = float(range_max)
        if key not in self._tables:
            self._tables[key] = likelihood_table(self.field, range_max=key, **self._args)
        return self._tables[key]


def grid_metric(metric, geometry: GridGeometry) -> np.ndarray:
    """``(K, 2, 2)`` matrices ``M`` of the map frame expressed on the grid's axes,
    ``rot(-yaw) M rot(yaw)`` (unchanged on a grid of yaw 0)."""
    m = np.asarray(metric, dtype=np.float64).reshape(-1, 2, 2)
    yaw = float(geometry.origin[2])
    if yaw == 0.0:
        return np.ascontiguousarray(m)
    c, s = math.cos(yaw), math.sin(yaw)
    R = np.array([[c, -s], [s, c]])
    return np.ascontiguousarray(R.T @ m @ R)


def score_field(
    poses,
    endpoints_base,
    table: FieldTable,
    *,
    metric: np.ndarray | None = None,
    offset: float = 0.0,
    parallel: bool | None = None,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """``offset + sum_j table[cell of (x, y) + M rot(theta) e_j]`` for every pose.

    Parameters
    ----------
    poses
        ``(N, >= 3)`` poses ``T_map_base`` in the first three columns (more columns are ignored).
    endpoints_base
        ``(B, 2)`` end points ``e_j`` [m] in ``base_link``.
    table
        Per-cell values (:func:`likelihood_table`).
    metric
        ``M`` already on the grid's axes (:func:`grid_metric`): ``(2, 2)``
        shared or ``(N, 2, 2)`` per pose; None is the identity.
    offset
        Added to each sum.
    parallel
        Force the threaded (True) or serial (False) kernel; by default threads
        from :data:`PARALLEL_MIN_EVALS` beam evaluations on. Both agree bit for bit.
    out
        Optional ``(N,)`` float64 output.

    Returns
    -------
    numpy.ndarray
        ``(N,)`` float64.

    Examples
    --------
    >>> import numpy as np
    >>> from toponav.maps.grid import OccupancyGrid
    >>> occ = np.zeros((20, 20), dtype=bool); occ[:, 0] = True
    >>> field = LikelihoodField(OccupancyGrid.from_masks(occ, 0.1), max_dist=1.0)
    >>> t = likelihood_table(field, z_hit=0.9, z_rand=0.1, sigma_hit=0.1, form="gain")
    >>> ends = np.array([[-1.0, 0.0]])  # one point 1 m behind the robot
    >>> score_field(np.array([[1.0, 1.0, 0.0], [1.0, 1.0, np.pi]]), ends, t).round(2)  # facing away, facing it
    array([2.3, 0. ])
    >>> half = np.diag([0.5, 1.0])  # the scan drawn at half scale along x
    >>> score_field(np.array([[0.5, 1.0, 0.0]]), ends, t, metric=half).round(2)
    array([2.3])
    """
    p = np.ascontiguousarray(poses, dtype=np.float64)
    if p.ndim != 2 or p.shape[1] < 3:
        raise ValueError(f"poses must be (N, 3) or wider, got shape {p.shape}")
    e = np.asarray(endpoints_base, dtype=np.float64).reshape(-1, 2)
    ex, ey = np.ascontiguousarray(e[:, 0]), np.ascontiguousarray(e[:, 1])
    m = IDENTITY if metric is None else np.ascontiguousarray(np.asarray(metric, dtype=np.float64).reshape(-1, 2, 2))
    if m.shape[0] not in (1, p.shape[0]):
        raise ValueError(f"metric must be (2, 2) or ({p.shape[0]}, 2, 2), got {m.shape[0]} matrices")
    g = table.geometry
    if table.flat.shape != (g.rows * g.cols + 1,):
        raise ValueError(f"table must hold rows * cols + 1 = {g.rows * g.cols + 1} values, got {table.flat.shape}")
    if out is None:
        out = np.empty(p.shape[0], dtype=np.float64)
    if parallel is None:
        parallel = p.shape[0] * ex.size >= PARALLEL_MIN_EVALS and numba.get_num_threads() > 1
    kernel = score_parallel if parallel else score_serial
    ox, oy, oyaw = g.origin
    return kernel(p, m, ex, ey, table.flat, g.rows, g.cols, ox, oy, oyaw, 1.0 / g.resolution, float(offset), out)
